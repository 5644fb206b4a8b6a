"""The extraction cache checks what it hands out (issue 20, "Trust"): a damaged entry is found
before use and made again with a one-line warning; the cache is bounded by size; archives
that would unpack to too much (zip bombs) or outside their folder are refused; ``validate``
and ``run`` say in one line what is wrong with an FMU that is no zip or carries a bad binary.

Every CLI run here is a subprocess (a damaged binary could crash the process that loads it)
with its own cache folder; the FMUs are copies of the session's builds.
"""
from __future__ import annotations

import os
import shutil
import zipfile
from pathlib import Path

import pytest

from conftest import ROOT

LINE = ROOT / "scenarios" / "line.toml"
PLANT_BINARY = "binaries/linux64/CkcPlant_pythonfmu.so"


@pytest.fixture
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("CKC_FMU_CACHE_DIR", str(folder))
    for name in ("CKC_FMU_CACHE_MAX_MB", "CKC_FMU_MAX_UNZIPPED_MB", "CKC_FMU_MAX_MEMBERS", "CKC_FMU_MAX_RATIO"):
        monkeypatch.delenv(name, raising=False)
    return folder


@pytest.fixture
def fmus(built_fmus, tmp_path):
    """Copies of the three built FMUs of the line study (name -> path in tmp)."""
    where = tmp_path / "fmus"
    where.mkdir()
    return {n: Path(shutil.copy(built_fmus[n], where / f"{n}.fmu"))
            for n in ("PathGenerator", "CartesianPD", "CkcPlant")}


def _scenario(tmp_path: Path, fmus: dict, name: str = "line.toml") -> Path:
    text = LINE.read_text()
    for n, p in fmus.items():
        text = text.replace(f'fmu = "{n}"', f'fmu = "{p}"')
    out = tmp_path / name
    out.write_text(text)
    return out


def _run(cli, scenario: Path, out: Path):
    return cli("run", str(scenario), "--out", str(out), "--no-plots", "--quiet", "--stop", "0.5")


def _entry(cache: Path, fmu: Path) -> Path:
    from ckc_fmu.cosim.fmucache import content_hash

    return cache / "extract" / content_hash(fmu)[:32]


def _warnings(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.startswith("ckc-fmu: warning:") and "damaged" in line]


@pytest.fixture
def baseline(cli, cache, fmus, tmp_path):
    """(scenario, results.csv bytes of an undamaged run, the plant's cache entry)."""
    sc = _scenario(tmp_path, fmus)
    r = _run(cli, sc, tmp_path / "base")
    assert r.returncode == 0, r.stderr
    entry = _entry(cache, fmus["CkcPlant"])
    assert (entry / PLANT_BINARY).is_file()
    return sc, (tmp_path / "base" / "results.csv").read_bytes(), entry


def _assert_repaired(cli, sc, tmp_path, expected: bytes, entry: Path, what: str):
    r = _run(cli, sc, tmp_path / "again")
    assert r.returncode == 0, (r.returncode, r.stderr[-2000:])
    warned = _warnings(r.stderr)
    assert len(warned) == 1 and "re-extracted" in warned[0] and "CkcPlant.fmu" in warned[0], r.stderr
    assert what in warned[0], warned
    assert (tmp_path / "again" / "results.csv").read_bytes() == expected
    # the new entry is whole: the next run neither warns nor differs
    r = _run(cli, sc, tmp_path / "third")
    assert r.returncode == 0 and not _warnings(r.stderr), r.stderr
    assert (tmp_path / "third" / "results.csv").read_bytes() == expected


# ---------------------------------------------------------------------------------------------
# damaged entries

def test_a_truncated_cached_binary_is_re_extracted(cli, baseline, tmp_path):
    """Loading a truncated shared library crashes the process (SIGBUS) before the fix."""
    sc, expected, entry = baseline
    binary = entry / PLANT_BINARY
    os.truncate(binary, binary.stat().st_size // 2)
    _assert_repaired(cli, sc, tmp_path, expected, entry, PLANT_BINARY)


def test_a_deleted_resources_folder_is_re_extracted(cli, baseline, tmp_path):
    sc, expected, entry = baseline
    shutil.rmtree(entry / "resources")
    _assert_repaired(cli, sc, tmp_path, expected, entry, "resources/")


def test_an_empty_model_record_is_re_extracted(cli, baseline, tmp_path):
    sc, expected, entry = baseline
    (entry / ".ckc_model.json").write_text("")
    _assert_repaired(cli, sc, tmp_path, expected, entry, ".ckc_model.json")


def test_an_entry_without_its_manifest_is_re_extracted(cli, baseline, tmp_path):
    """Interrupted before its manifest was written, or made by an older ckc-fmu."""
    sc, expected, entry = baseline
    (entry / ".ckc_manifest.json").unlink()
    _assert_repaired(cli, sc, tmp_path, expected, entry, ".ckc_manifest.json: missing")


def _edit_gravity(entry: Path, keep_mtime: bool) -> Path:
    """g = 9.81 -> 9.71 in the plant's vendored core, same size (the results would change)."""
    (params,) = (entry / "resources").glob("ckc_core_*/core/params.py")
    st = params.stat()
    text = params.read_text()
    assert "g: float = 9.81" in text
    params.write_text(text.replace("g: float = 9.81", "g: float = 9.71"))
    assert params.stat().st_size == st.st_size
    if keep_mtime:
        os.utime(params, ns=(st.st_atime_ns, st.st_mtime_ns))
    return params


def test_a_same_size_edit_of_a_cached_source_is_re_extracted(cli, baseline, tmp_path):
    """Before the fix the edited constant ran (other results, exit 0)."""
    sc, expected, entry = baseline
    params = _edit_gravity(entry, keep_mtime=False)
    _assert_repaired(cli, sc, tmp_path, expected, entry, params.relative_to(entry).as_posix())


def test_a_same_size_same_mtime_edit_is_found_too(cli, baseline, tmp_path):
    """Size and mtime as extracted: only the contents tell (Python would run its old bytecode,
    or, without it, the edited source)."""
    sc, expected, entry = baseline
    params = _edit_gravity(entry, keep_mtime=True)
    _assert_repaired(cli, sc, tmp_path, expected, entry, params.relative_to(entry).as_posix())


def test_the_edit_would_change_the_results(cli, baseline, tmp_path, fmus):
    """The reference for the two tests above: the same edit made in the FMU itself changes the run."""
    sc, expected, entry = baseline
    edited = tmp_path / "edited" / "CkcPlant.fmu"
    edited.parent.mkdir()
    with zipfile.ZipFile(fmus["CkcPlant"]) as zin, zipfile.ZipFile(edited, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename.endswith("core/params.py"):
                data = data.replace(b"g: float = 9.81", b"g: float = 9.71")
            zout.writestr(info.filename, data)
    r = _run(cli, _scenario(tmp_path, {**fmus, "CkcPlant": edited}, "edited.toml"), tmp_path / "e")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "e" / "results.csv").read_bytes() != expected


def test_a_whole_entry_never_looks_damaged(cli, baseline, tmp_path):
    """Its bytecode (written when it was extracted, or later by another interpreter) is no damage."""
    sc, expected, entry = baseline
    (pycache,) = (entry / "resources").glob("ckc_core_*/__pycache__")
    (pycache / "fmu_table.cpython-399.pyc").write_bytes(b"another interpreter's")
    for k in range(2):
        r = _run(cli, sc, tmp_path / f"r{k}")
        assert r.returncode == 0 and not _warnings(r.stderr), r.stderr
        assert (tmp_path / f"r{k}" / "results.csv").read_bytes() == expected
    # python -O imports (and writes) opt-1 bytecode beside the verified sources
    import subprocess
    import sys

    writing = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    for k in range(2):
        r = subprocess.run([sys.executable, "-O", "-m", "ckc_fmu", "run", str(sc), "--out", str(tmp_path / f"o{k}"),
                            "--no-plots", "--quiet", "--stop", "0.5"], capture_output=True, text=True, timeout=600,
                           env=writing)
        assert r.returncode == 0 and not _warnings(r.stderr), r.stderr
    assert list(entry.rglob("*.opt-1.pyc"))


def test_an_extra_module_in_an_entry_is_damage(cli, baseline, tmp_path):
    """A file the FMU did not carry (here a module that would shadow the vendored one)."""
    sc, expected, entry = baseline
    (entry / "resources" / "numpy.py").write_text("raise ImportError('shadowed')\n")
    _assert_repaired(cli, sc, tmp_path, expected, entry, "resources/numpy.py")


def test_a_damaged_description_is_read_again(cli, baseline, tmp_path, cache, fmus):
    """A stored model description edited into other valid JSON (a value reference) is not used."""
    import json

    from ckc_fmu.cosim.fmucache import content_hash

    sc, expected, entry = baseline
    path = cache / "describe" / f"{content_hash(fmus['CkcPlant'])}.json"
    text = path.read_text()
    data = json.loads(text)
    assert "variables" in json.dumps(data)
    edited = text.replace('"F1", 0,', '"F1", 9,') if '"F1", 0,' in text else text.replace('"F1", ', '"F2", ', 1)
    assert edited != text
    path.write_text(edited)
    r = _run(cli, sc, tmp_path / "d")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "d" / "results.csv").read_bytes() == expected
    warned = _warnings(r.stderr)
    assert len(warned) == 1 and "description" in warned[0] and "CkcPlant.fmu" in warned[0], r.stderr


_RACER = """import sys, time
from pathlib import Path
from ckc_fmu.cosim import fmucache
go = Path(sys.argv[2])
deadline = time.monotonic() + 60
while not go.exists() and time.monotonic() < deadline:
    time.sleep(0.001)
x = fmucache.extraction(Path(sys.argv[1]))
assert fmucache.verify(x.folder) is None
print(x.folder)
"""


def test_concurrent_runs_repair_a_damaged_entry_once(baseline, fmus, tmp_path):
    """Four processes find the same damaged entry at once: one moves it away and says so, all
    get a whole extraction at the same place."""
    import subprocess
    import sys

    sc, expected, entry = baseline
    os.truncate(entry / PLANT_BINARY, 1000)
    go = tmp_path / "go"
    racers = [subprocess.Popen([sys.executable, "-c", _RACER, str(fmus["CkcPlant"]), str(go)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(4)]
    go.touch()
    done = [r.communicate(timeout=120) for r in racers]
    assert all(r.returncode == 0 for r in racers), done
    assert {out.strip() for out, _err in done} == {str(entry)}
    assert sum(len(_warnings(err)) for _out, err in done) == 1, done
    from ckc_fmu.cosim import fmucache

    assert fmucache.verify(entry) is None
    assert not [p for p in entry.parent.iterdir() if p.name.startswith(".new-")]
    # the damaged copy went, or goes with the next extraction (once nobody held it)
    fmucache.extraction(_variant(fmus["PathGenerator"], tmp_path, 0)).release()
    assert not [p for p in entry.parent.iterdir() if p.name.startswith(".bad-")]


# ---------------------------------------------------------------------------------------------
# size bound

def _variant(fmu: Path, where: Path, k: int) -> Path:
    """``fmu`` with another zip comment: another content hash, the same extraction."""
    out = where / f"{fmu.stem}_{k}.fmu"
    shutil.copy(fmu, out)
    with zipfile.ZipFile(out, "a") as z:
        z.comment = f"variant {k}".encode()
    return out


def _size(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())


def test_the_cache_is_bounded_by_size(cache, fmus, tmp_path, monkeypatch):
    from ckc_fmu.cosim import fmucache

    first = fmucache.extraction(_variant(fmus["PathGenerator"], tmp_path, 0))
    one = _size(first.folder)
    first.release()
    limit = 3.5 * one
    monkeypatch.setenv("CKC_FMU_CACHE_MAX_MB", str(limit / 2**20))
    held = []
    for k in range(1, 6):
        x = fmucache.extraction(_variant(fmus["PathGenerator"], tmp_path, k))
        held.append(x.folder)
        x.release()
        assert _size(cache / "extract") <= limit
    left = sorted(p for p in (cache / "extract").iterdir() if not p.name.startswith("."))
    assert left == sorted(held[-3:])   # the least recently used went first


def test_an_entry_in_use_is_not_evicted(cache, fmus, tmp_path, monkeypatch):
    from ckc_fmu.cosim import fmucache

    monkeypatch.setenv("CKC_FMU_CACHE_MAX_MB", "0.001")
    keep = fmucache.extraction(_variant(fmus["PathGenerator"], tmp_path, 0))
    other = fmucache.extraction(_variant(fmus["PathGenerator"], tmp_path, 1))
    assert (keep.folder / "modelDescription.xml").is_file() and (other.folder / "modelDescription.xml").is_file()
    keep.release()
    other.release()


# ---------------------------------------------------------------------------------------------
# archives refused before extraction

def _refused(cli, tmp_path, fmus, bad: Path, *words: str, named: str = ""):
    r = _run(cli, _scenario(tmp_path, {**fmus, "CkcPlant": bad}, "bad.toml"), tmp_path / "bad")
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr and (named or str(bad)) in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    for w in words:
        assert w in r.stderr, r.stderr
    return r


def test_a_zip_bomb_is_refused_before_extraction(cli, cache, fmus, tmp_path):
    """1 GiB of zeros in 1 MiB of archive (compression ratio about 1000)."""
    bomb = tmp_path / "Bomb.fmu"
    shutil.copy(fmus["CkcPlant"], bomb)
    with zipfile.ZipFile(bomb, "a", compression=zipfile.ZIP_DEFLATED) as z:
        info = zipfile.ZipInfo("resources/zeros.bin")
        info.compress_type = zipfile.ZIP_DEFLATED
        with z.open(info, "w", force_zip64=True) as f:
            zeros = bytes(1 << 24)
            for _ in range(64):
                f.write(zeros)
    assert bomb.stat().st_size < 4 * 2**20
    _refused(cli, tmp_path, fmus, bomb, "compression ratio", "resources/zeros.bin")
    assert _size(cache) < 50 * 2**20   # nothing of it was unpacked


def test_too_much_in_total_is_refused(cli, cache, fmus, tmp_path, monkeypatch):
    big = tmp_path / "Big.fmu"
    shutil.copy(fmus["CkcPlant"], big)
    with zipfile.ZipFile(big, "a") as z:
        z.writestr("resources/noise.bin", os.urandom(3 * 2**20))   # stored: ratio 1
    monkeypatch.setenv("CKC_FMU_MAX_UNZIPPED_MB", "2")
    _refused(cli, tmp_path, fmus, big, "2 MB", "CKC_FMU_MAX_UNZIPPED_MB")


def test_too_many_members_are_refused(cli, cache, fmus, tmp_path, monkeypatch):
    monkeypatch.setenv("CKC_FMU_MAX_MEMBERS", "10")
    _refused(cli, tmp_path, fmus, fmus["CkcPlant"], "members", "limit of 10", "CKC_FMU_MAX_MEMBERS",
             named=f"{tmp_path / 'fmus'}/")


@pytest.mark.parametrize("member", ["../outside.txt", "/tmp/absolute.txt", "resources/../../up.txt"])
def test_a_member_outside_the_folder_is_refused(cli, cache, fmus, tmp_path, member):
    bad = tmp_path / "Slip.fmu"
    shutil.copy(fmus["CkcPlant"], bad)
    with zipfile.ZipFile(bad, "a") as z:
        z.writestr(zipfile.ZipInfo(member), b"escaped")
    _refused(cli, tmp_path, fmus, bad, member)
    assert not list(tmp_path.rglob("outside.txt")) and not list(tmp_path.rglob("up.txt"))


# ---------------------------------------------------------------------------------------------
# bad FMUs: validate and run say what is wrong in one line

def _garbage_binary(fmu: Path, out: Path, binary: str) -> Path:
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            data = zin.read(info)
            zout.writestr(info, b"this is no shared library\n" * 100 if info.filename == binary else data)
    return out


def _without(fmu: Path, out: Path, prefix: str) -> Path:
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            if not info.filename.startswith(prefix):
                zout.writestr(info, zin.read(info))
    return out


def _validate(cli, folder: Path):
    r = cli("validate", str(folder))
    assert "Traceback" not in r.stderr + r.stdout, r.stderr
    return r


def test_validate_reports_a_non_zip_fmu_as_its_problem(cli, cache, fmus, tmp_path):
    folder = tmp_path / "v"
    folder.mkdir()
    shutil.copy(fmus["PathGenerator"], folder)
    (folder / "Broken.fmu").write_bytes(b"no zip at all\n" * 10)
    r = _validate(cli, folder)
    assert r.returncode == 1, r.stdout + r.stderr
    lines = r.stdout.splitlines()
    assert "PathGenerator.fmu: ok" in lines, r.stdout
    bad = [line for line in lines if "Broken.fmu" in line]
    assert bad and bad[0].startswith("Broken.fmu: 1 problem"), r.stdout
    assert "not a zip" in r.stdout, r.stdout


@pytest.mark.parametrize("binary", ["binaries/linux64/CkcPlant_pythonfmu.so", "binaries/linux64/CkcPlant.so"])
def test_validate_reports_a_garbage_binary(cli, cache, fmus, tmp_path, binary):
    folder = tmp_path / "v"
    folder.mkdir()
    _garbage_binary(fmus["CkcPlant"], folder / "CkcPlant.fmu", binary)
    r = _validate(cli, folder)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "CkcPlant.fmu: 1 problem" in r.stdout and "cannot load" in r.stdout, r.stdout


def test_validate_reports_a_truncated_binary_without_crashing(cli, cache, fmus, tmp_path):
    """Loading it would crash (SIGBUS): validate loads the binaries in a child process."""
    folder = tmp_path / "v"
    folder.mkdir()
    with zipfile.ZipFile(fmus["CkcPlant"]) as zin, zipfile.ZipFile(folder / "CkcPlant.fmu", "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            zout.writestr(info, data[:len(data) // 2] if info.filename == PLANT_BINARY else data)
    r = _validate(cli, folder)
    assert r.returncode == 1 and "CkcPlant.fmu: 1 problem" in r.stdout and "CkcPlant_pythonfmu.so" in r.stdout, r.stdout


def test_validate_reports_a_missing_binary(cli, cache, fmus, tmp_path):
    folder = tmp_path / "v"
    folder.mkdir()
    _without(fmus["CkcPlant"], folder / "CkcPlant.fmu", "binaries/linux64/")
    r = _validate(cli, folder)
    assert r.returncode == 1 and "linux64" in r.stdout and "CkcPlant.fmu: 1 problem" in r.stdout, r.stdout


def _fails_to_load(cli, tmp_path, fmus, bad: Path):
    r = _run(cli, _scenario(tmp_path, {**fmus, "CkcPlant": bad}, "bad.toml"), tmp_path / "bad")
    assert r.returncode in (1, 2), (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr, r.stderr
    lines = [line for line in r.stderr.splitlines() if "load" in line]
    assert lines and str(bad) in lines[0], r.stderr
    return r


def test_run_with_a_garbage_binary_is_a_failed_load(cli, cache, fmus, tmp_path):
    bad = _garbage_binary(fmus["CkcPlant"], tmp_path / "Garbage.fmu", "binaries/linux64/CkcPlant.so")
    _fails_to_load(cli, tmp_path, fmus, bad)


def test_run_with_a_truncated_binary_in_the_fmu_is_a_failed_load(cli, cache, fmus, tmp_path):
    """The cache holds what the FMU holds, so the manifest passes; loading it would crash (SIGBUS)."""
    bad = tmp_path / "Truncated.fmu"
    with zipfile.ZipFile(fmus["CkcPlant"]) as zin, zipfile.ZipFile(bad, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            zout.writestr(info, data[:len(data) // 2] if info.filename == PLANT_BINARY else data)
    r = _fails_to_load(cli, tmp_path, fmus, bad)
    assert r.returncode == 1 and "CkcPlant_pythonfmu.so: truncated" in r.stderr, r.stderr


def test_truncated_library_reads_the_elf_headers(tmp_path, fmus):
    """Against the file's own size: whole -> None; any cut -> the size its headers need."""
    from ckc_fmu.cosim.fmi.base import truncated_library

    with zipfile.ZipFile(fmus["CkcPlant"]) as z:
        data = z.read(PLANT_BINARY)
    lib = tmp_path / "lib.so"
    lib.write_bytes(data)
    assert truncated_library(lib) is None
    for cut in (len(data) - 1, len(data) // 2, 100):
        lib.write_bytes(data[:cut])
        assert truncated_library(lib) == f"truncated: {cut} bytes, its headers need {len(data)}"
    lib.write_bytes(b"no ELF file" * 10)
    assert truncated_library(lib) is None


def test_run_with_a_missing_binary_is_a_failed_load(cli, cache, fmus, tmp_path):
    bad = _without(fmus["CkcPlant"], tmp_path / "NoBinary.fmu", "binaries/linux64/")
    _fails_to_load(cli, tmp_path, fmus, bad)


def test_fmi3_run_with_a_garbage_binary_is_a_failed_load(cli, cache, fmus, tmp_path, built_fmus3):
    fmu3 = built_fmus3["CkcPlant"]
    with zipfile.ZipFile(fmu3) as z:
        (binary,) = [n for n in z.namelist() if n.startswith("binaries/x86_64-linux/") and n.endswith("CkcPlant.so")]
    bad = _garbage_binary(fmu3, tmp_path / "Garbage3.fmu", binary)
    _fails_to_load(cli, tmp_path, fmus, bad)


def test_run_with_a_non_zip_fmu_is_bad_input(cli, cache, fmus, tmp_path):
    bad = tmp_path / "NoZip.fmu"
    bad.write_bytes(b"no zip\n" * 10)
    r = _run(cli, _scenario(tmp_path, {**fmus, "CkcPlant": bad}, "bad.toml"), tmp_path / "bad")
    assert r.returncode == 2 and "Traceback" not in r.stderr and str(bad) in r.stderr, r.stderr
