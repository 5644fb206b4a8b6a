"""The master runs FMI 3.0 co-simulation FMUs, alone and mixed with FMI 2.0 ones (CLI, as a user runs it)."""
import zipfile
from pathlib import Path

import pytest

from conftest import ROOT

pytest.importorskip("pythonfmu3")

LINE = ROOT / "scenarios" / "line.toml"


@pytest.fixture(scope="module")
def build_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("build")


@pytest.fixture
def env(build_dir, monkeypatch):
    monkeypatch.setenv("CKC_FMU_BUILD_DIR", str(build_dir))
    return build_dir


def _run(cli, out, *extra):
    r = cli("run", str(LINE), "--out", str(out), "--no-plots", "--quiet", *extra)
    assert r.returncode == 0, r.stderr
    return (out / "results.csv").read_bytes()


def test_line_study_on_fmi3_builds_is_bit_identical_to_fmi2(cli, env, tmp_path):
    """Same adapters, same core, same master arithmetic: the FMI 3.0 run's results.csv is the
    FMI 2.0 run's, byte for byte (so within 1e-12 m)."""
    fmi2 = _run(cli, tmp_path / "r2")
    fmi3 = _run(cli, tmp_path / "r3", "--fmi", "3")
    assert fmi3 == fmi2
    assert (env / "fmi3" / "CkcPlant.fmu").is_file()
    import json

    ran = json.loads((tmp_path / "r3" / "metrics.json").read_text())["components"]
    assert all("/fmi3/" in c["fmu"] for c in ran.values())


def test_fmi3_runs_load_from_the_shared_extraction_cache(cli, env, tmp_path, monkeypatch):
    """An FMI 3.0 run extracts each FMU once into the cache (byte-compiled) and a second run
    reuses it: same folders, same results."""
    import importlib.util

    cache = tmp_path / "cache"
    monkeypatch.setenv("CKC_FMU_CACHE_DIR", str(cache))
    first = _run(cli, tmp_path / "a", "--fmi", "3", "--stop", "0.05")
    folders = sorted(p.name for p in (cache / "extract").iterdir())
    assert len(folders) == 3
    for name in folders:
        folder = cache / "extract" / name
        assert b'fmiVersion="3.0"' in (folder / "modelDescription.xml").read_bytes()
        scripts = list((folder / "resources").glob("ckc_*.py"))
        assert scripts and all(Path(importlib.util.cache_from_source(str(p))).is_file() for p in scripts)
    assert _run(cli, tmp_path / "b", "--fmi", "3", "--stop", "0.05") == first
    assert sorted(p.name for p in (cache / "extract").iterdir()) == folders


def test_mixed_versions_fmi3_controller_with_fmi2_plant(cli, env, tmp_path):
    fmi2 = _run(cli, tmp_path / "r2")  # builds (or keeps) the FMI 2 FMUs in env
    _run(cli, tmp_path / "r3", "--fmi", "3", "--stop", "0.01")  # builds the FMI 3 FMUs
    text = LINE.read_text().replace('fmu = "CartesianPD"', f'fmu = "{env / "fmi3" / "CartesianPD.fmu"}"')
    text = text.replace('fmu = "CkcPlant"', f'fmu = "{env / "CkcPlant.fmu"}"')
    mixed = tmp_path / "mixed.toml"
    mixed.write_text(text)
    r = cli("run", str(mixed), "--out", str(tmp_path / "rm"), "--no-plots", "--quiet")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "rm" / "results.csv").read_bytes() == fmi2


def test_bad_fmi_versions_exit_2_with_one_line(cli, env, tmp_path):
    for args in (("build", "--fmi", "4", "--out", str(tmp_path)), ("run", str(LINE), "--fmi", "4"),
                 ("run", str(LINE), "--fmi", "2,3")):
        r = cli(*args)
        assert r.returncode == 2, (args, r.stderr)
        assert "--fmi" in r.stderr and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def test_scenario_naming_an_unsupported_fmu_exits_2(cli, env, tmp_path, built_fmus3):
    me = LINE.read_text().replace('fmu = "CkcPlant"', f'fmu = "{built_fmus3["CkcPlantME"]}"')
    (tmp_path / "me.toml").write_text(me)
    r = cli("run", str(tmp_path / "me.toml"), "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "does not support FMI 3.0 co-simulation" in r.stderr, r.stderr
    # an FMU whose model description says FMI 1.0
    old = tmp_path / "Old.fmu"
    with zipfile.ZipFile(built_fmus3["CkcPlant"]) as zin, zipfile.ZipFile(old, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'fmiVersion="3.0"', b'fmiVersion="1.0"')
            zout.writestr(item, data)
    (tmp_path / "old.toml").write_text(LINE.read_text().replace('fmu = "CkcPlant"', f'fmu = "{old}"'))
    r = cli("run", str(tmp_path / "old.toml"), "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "Traceback" not in r.stderr and "components.plant.fmu" in r.stderr, r.stderr


def test_fmi3_without_pythonfmu3_exits_2_with_the_install_hint(cli, tmp_path, monkeypatch):
    blocker = tmp_path / "block"
    (blocker / "pythonfmu3").mkdir(parents=True)
    (blocker / "pythonfmu3" / "__init__.py").write_text("raise ImportError('pythonfmu3 blocked by the test')\n")
    monkeypatch.setenv("PYTHONPATH", str(blocker))
    monkeypatch.setenv("CKC_FMU_BUILD_DIR", str(tmp_path / "build"))
    r = cli("build", "--fmi", "3", "--out", str(tmp_path / "b3"))
    assert r.returncode == 2 and "pip install 'ckc-fmu[fmi3]'" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    r = cli("run", str(LINE), "--fmi", "3", "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "pip install 'ckc-fmu[fmi3]'" in r.stderr, r.stderr
    r = cli("build", "--only", "PathGenerator", "--out", str(tmp_path / "b2"))  # FMI 2 keeps working
    assert r.returncode == 0 and (tmp_path / "b2" / "PathGenerator.fmu").is_file(), r.stderr
