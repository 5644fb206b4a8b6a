"""``ckc-fmu sweep`` rows that say what they ran, a ``--resume`` that keeps only those rows
(and refuses another sweep's folder), damaged tables, and the sizes a sweep file may set.

One real sweep (3 runs of 0.2 s on one worker) is run once; the other tests copy its folder
and resume it with the RunTable the command uses, or through the CLI."""
from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import time
import tomllib
import tracemalloc
import zipfile
from pathlib import Path

import pytest

from conftest import ROOT, run_cli

from ckc_fmu.core.errors import InputError
from ckc_fmu.export.build.versions import resolve_model
from ckc_fmu.sweep import spec, table as T
from ckc_fmu.sweep.table import RunTable

LINE = ROOT / "scenarios" / "line.toml"
KP1 = "[2400.0, 2500.0, 2600.0]"
SWEEP = """
scenario = "{scenario}"
name = "resume"
[experiment]
{experiment}
[sweep]
mode = "grid"
[sweep.parameters]
"controller.kp1" = {kp1}
"""


def make(folder: Path, experiment: str = "stop = 0.2", kp1: str = KP1, scenario_edit=None, fmu_edit=None) -> Path:
    """In ``folder``: the line scenario with its plant FMU a copy beside it (by path), and a
    sweep file over it; returns the sweep file."""
    folder.mkdir(parents=True, exist_ok=True)
    fmu = folder / "plant.fmu"
    shutil.copy(resolve_model("CkcPlant", "test"), fmu)
    if fmu_edit:
        fmu_edit(fmu)
    text = LINE.read_text().replace('fmu = "CkcPlant"', f'fmu = "{fmu}"')
    assert str(fmu) in text
    (folder / "line.toml").write_text(scenario_edit(text) if scenario_edit else text)
    f = folder / "s.toml"
    f.write_text(SWEEP.format(scenario=folder / "line.toml", experiment=experiment, kp1=kp1))
    return f


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """(sweep file, output folder) of the 3-run sweep, run through the CLI."""
    tmp = tmp_path_factory.mktemp("resume")
    f = make(tmp)
    r = run_cli("sweep", str(f), "--workers", "1", "--out", str(tmp / "out"), "--quiet", "--no-plots", timeout=300)
    assert r.returncode == 0, r.stderr
    return f, tmp / "out"


def clone(base, tmp: Path, **edits) -> tuple[Path, Path]:
    """A copy of the base sweep's output folder and a sweep file of the same content (or edited) elsewhere."""
    _, out = base
    shutil.copytree(out, tmp / "out")
    return make(tmp / "src", **edits), tmp / "out"


def resumed(f: Path, out: Path) -> RunTable:
    return RunTable(out, spec.load(f, resolve_model), resume=True)


def csv_lines(out: Path) -> list[bytes]:
    return (out / "runs.csv").read_bytes().splitlines(keepends=True)


# ------------------------------------------------------------------------------------------
# what a row carries

def test_rows_carry_their_experiment_and_a_digest(base):
    _, out = base
    line = tomllib.loads(LINE.read_text())["experiment"]
    with zipfile.ZipFile(resolve_model("CkcPlant", "test")) as z:
        fmi = "2.0" if 'fmiVersion="2.0"' in z.read("modelDescription.xml").decode() else "?"
    rows = T.read(out / "runs.csv")
    assert [r["run"] for r in rows] == [0, 1, 2]
    for r in rows:
        assert (r["stop"], r["step"], r["algorithm"], r["fmi"]) == (0.2, line["step"], line["algorithm"], fmi), r
        assert len(r["digest"]) == 16 and int(r["digest"], 16) >= 0
        assert r["status"] in ("ok", "diverged", "failed")
    assert len({r["digest"] for r in rows}) == 3
    import json
    import pyarrow.parquet as pq

    recorded = json.loads((out / "sweep.json").read_text())
    assert recorded["experiment"] == {"stop": 0.2, "step": line["step"], "algorithm": line["algorithm"], "fmi": fmi}
    assert recorded["axes"] == [{"key": "controller.kp1", "values": [2400.0, 2500.0, 2600.0]}]
    assert [(p["run"], p["digest"], p["stop"]) for p in pq.read_table(out / "runs.parquet").to_pylist()] == \
        [(r["run"], r["digest"], r["stop"]) for r in rows]


def test_the_same_content_elsewhere_keeps_every_row(base, tmp_path):
    """Another sweep file and scenario file, the same content: every row is kept, runs.csv unchanged."""
    f, out = clone(base, tmp_path)
    before = csv_lines(out)
    t = resumed(f, out)
    assert t.done == {0, 1, 2} and t.notes == []
    assert csv_lines(out) == before


# ------------------------------------------------------------------------------------------
# another definition: refused, naming what differs

@pytest.mark.parametrize("experiment, kp1, says", [
    ("stop = 0.1", KP1, "stop 0.1 here, 0.2 in"),
    ('stop = 0.2\nalgorithm = "jacobi"', KP1, "algorithm 'jacobi' here, 'gauss-seidel' in"),
    ("stop = 0.2\nstep = 0.0005", KP1, "step 0.0005 here, 0.001 in"),
    ("stop = 0.2", "[2400.0, 2500.0, 2700.0]", "controller.kp1 [2400.0, 2500.0, 2700.0] here, [2400.0, 2500.0, 2600.0]"),
])
def test_resume_with_another_experiment_is_refused(base, tmp_path, experiment, kp1, says):
    f, out = clone(base, tmp_path, experiment=experiment, kp1=kp1)
    before = csv_lines(out)
    r = run_cli("sweep", str(f), "--workers", "1", "--out", str(out), "--resume", "--no-plots")
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and says in r.stderr, r.stderr
    assert "another --out" in r.stderr and "without --resume" in r.stderr, r.stderr
    assert csv_lines(out) == before


def test_a_folder_without_its_definition_is_refused(base, tmp_path):
    f, out = clone(base, tmp_path)
    (out / "sweep.json").unlink()
    with pytest.raises(InputError, match="sweep.json"):
        resumed(f, out)


# ------------------------------------------------------------------------------------------
# other content, same definition: those rows run again

def test_a_changed_base_scenario_parameter_invalidates_the_rows(base, tmp_path):
    f, out = clone(base, tmp_path, scenario_edit=lambda t: t.replace("kd1 = 20.0", "kd1 = 21.0"))
    t = resumed(f, out)
    assert t.done == set()
    assert len(t.notes) == 1 and "3 row(s)" in t.notes[0] and "line.toml" in t.notes[0], t.notes
    assert len(csv_lines(out)) == 1  # the header: no row of the other content is left


def test_a_changed_fmu_invalidates_the_rows(base, tmp_path):
    """The same model description, other FMU bytes (one more file in the archive)."""
    def edit(fmu: Path) -> None:
        with zipfile.ZipFile(fmu, "a") as z:
            z.writestr("documentation/note.txt", "rebuilt")

    f, out = clone(base, tmp_path, fmu_edit=edit)
    t = resumed(f, out)
    assert t.done == set() and "the FMU of plant changed" in t.notes[0], t.notes


def test_another_ckc_fmu_version_invalidates_the_rows(base, tmp_path, monkeypatch):
    import ckc_fmu

    f, out = clone(base, tmp_path)
    monkeypatch.setattr(ckc_fmu, "__version__", ckc_fmu.__version__ + ".post1")
    t = resumed(f, out)
    assert t.done == set() and f"ckc-fmu {ckc_fmu.__version__} here" in t.notes[0], t.notes


def test_resume_reruns_exactly_the_deleted_rows(base, tmp_path):
    f, out = clone(base, tmp_path)
    full = {r["run"]: r for r in T.read(out / "runs.csv")}
    lines = csv_lines(out)
    kept = [ln for ln in lines if not ln.startswith((b"0,", b"2,"))]
    assert len(kept) == 2
    (out / "runs.csv").write_bytes(b"".join(kept))
    r = run_cli("sweep", str(f), "--workers", "1", "--out", str(out), "--resume", "--no-plots", timeout=300)
    assert r.returncode == 0, r.stderr
    assert "2 to run" in r.stdout, r.stdout
    after = csv_lines(out)
    assert after[:2] == kept  # the kept row untouched
    rows = {r["run"]: r for r in T.read(out / "runs.csv")}
    assert sorted(rows) == [0, 1, 2] and len(after) == 4
    for k in (0, 2):  # run again: the same co-simulation, the same numbers
        for c in ("digest", "status", "steps", "max_path_deviation_mm", "peak_F1_N"):
            assert rows[k][c] == full[k][c], (k, c)
    import pyarrow.parquet as pq

    assert [p["run"] for p in pq.read_table(out / "runs.parquet").to_pylist()] == [0, 1, 2]


# ------------------------------------------------------------------------------------------
# damaged tables

def test_a_torn_last_row_is_dropped_and_runs_again(base, tmp_path):
    f, out = clone(base, tmp_path)
    data = (out / "runs.csv").read_bytes()
    last_run = int(csv_lines(out)[-1].split(b",")[0])
    (out / "runs.csv").write_bytes(data[:-9])  # killed mid-write: the row's end is missing
    t = resumed(f, out)
    assert t.done == {0, 1, 2} - {last_run}
    assert "line 4" in t.notes[0] and "no line end" in t.notes[0], t.notes
    assert len(T.read(out / "runs.csv")) == 2 and (out / "runs.csv").read_bytes().endswith(b"\r\n")


@pytest.mark.parametrize("garbage", [b"\xff\xfe\x00\x01 garbage \x9c\r\n", b"0,garbage\r\n", b"x" * 200_000 + b"\r\n",
                                     b'"an unclosed quote\r\n'])
def test_a_garbage_last_row_is_dropped(base, tmp_path, garbage):
    f, out = clone(base, tmp_path)
    with open(out / "runs.csv", "ab") as fh:
        fh.write(garbage)
    t = resumed(f, out)
    assert t.done == {0, 1, 2} and len(t.notes) == 1 and "line 5" in t.notes[0], t.notes
    assert len(T.read(out / "runs.csv")) == 3


@pytest.mark.parametrize("garbage", [b"\xff\xfe\x00\x01 garbage \x9c\r\n", b"0,garbage\r\n", b"x" * 200_000 + b"\r\n"])
def test_a_garbage_row_in_the_middle_is_named(base, tmp_path, garbage):
    f, out = clone(base, tmp_path)
    lines = csv_lines(out)
    (out / "runs.csv").write_bytes(b"".join(lines[:2] + [garbage] + lines[2:]))
    with pytest.raises(InputError) as e:
        resumed(f, out)
    assert f"{out / 'runs.csv'}: line 3" in str(e.value), str(e.value)


def test_cli_garbage_in_the_middle_exits_2_naming_the_line(base, tmp_path):
    f, out = clone(base, tmp_path)
    lines = csv_lines(out)
    (out / "runs.csv").write_bytes(b"".join(lines[:2] + [b"\x00\xff\xfe\r\n"] + lines[2:]))
    r = run_cli("sweep", str(f), "--workers", "1", "--out", str(out), "--resume", "--no-plots")
    assert r.returncode == 2 and "Traceback" not in r.stderr and "runs.csv: line 3" in r.stderr, r.stderr


_WRITER = """
import sys
from pathlib import Path
from ckc_fmu.export.build.versions import resolve_model
from ckc_fmu.sweep import spec
from ckc_fmu.sweep.table import RunTable
out = Path(sys.argv[2])
out.mkdir(parents=True, exist_ok=True)
s = spec.load(sys.argv[1], resolve_model)
t = RunTable(out, s, resume=False)
nan = float("nan")
for i in range(len(s.runs)):
    t.rows[i] = {**dict(s.runs[i]), "run": i, "status": "ok", "error": "", "steps": 200, "wall_time_s": 0.5,
                 "worker": "0", **dict(s.experiment), "digest": s.digest(i),
                 **{k: 1.0 + i for k in ("max_path_deviation_mm", "rms_path_deviation_mm", "max_tracking_error_mm",
                                          "velocity_ratio", "peak_F1_N", "peak_F2_N")}}
t.write_parquet()
print("ready", flush=True)
while True:
    t.write_parquet()
"""


def test_a_kill_while_writing_runs_parquet_leaves_a_whole_file(tmp_path):
    """A process that writes runs.parquet (20 000 rows) over and over, killed at several moments:
    the file left is always a whole table."""
    import pyarrow.parquet as pq

    f = make(tmp_path, kp1="[" + ", ".join(str(1000.0 + i) for i in range(200)) + "]\n"
             '"controller.kd1" = [' + ", ".join(str(10.0 + i) for i in range(100)) + "]")
    for delay in (0.0, 0.07, 0.19, 0.43):
        out = tmp_path / f"out{delay}"
        p = subprocess.Popen([sys.executable, "-c", _WRITER, str(f), str(out)], stdout=subprocess.PIPE, text=True)
        try:
            assert p.stdout.readline().strip() == "ready"
            time.sleep(delay)  # any moment will do: the assertion holds whenever the kill lands
            p.send_signal(signal.SIGKILL)
            p.wait(timeout=60)
        finally:
            if p.poll() is None:
                p.kill()
        assert pq.read_table(out / "runs.parquet").num_rows == 20_000


# ------------------------------------------------------------------------------------------
# sizes, names and numbers a sweep file sets

def test_a_grid_of_1e12_runs_is_refused_before_it_is_built(tmp_path):
    params = "\n".join(f'"controller.{k}" = [' + ", ".join(str(1.0 + i) for i in range(1000)) + "]"
                       for k in ("kp1", "kp2", "kd1", "kd2"))
    f = tmp_path / "huge.toml"
    f.write_text(f'scenario = "{LINE}"\n[experiment]\nstop = 0.2\n[sweep]\nmode = "grid"\n[sweep.parameters]\n{params}\n')
    t0 = time.monotonic()
    tracemalloc.start()
    try:
        with pytest.raises(InputError) as e:
            spec.load(f, resolve_model)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    msg = str(e.value)
    assert "1000000000000 runs" in msg and f"at most {spec.MAX_RUNS}" in msg and "sweep.parameters" in msg, msg
    assert time.monotonic() - t0 < 30 and peak < 200e6
    r = run_cli("sweep", str(f), "--out", str(tmp_path / "o"), timeout=120)
    assert r.returncode == 2 and "1000000000000 runs" in r.stderr and "Traceback" not in r.stderr, r.stderr


@pytest.mark.parametrize("name", ["..", ".", "/abs", "../x", "a/b", "a\\\\b"])
def test_a_name_that_is_not_one_folder_is_refused(tmp_path, name):
    f = tmp_path / "s.toml"
    f.write_text(f'scenario = "{LINE}"\nname = "{name}"\n[sweep]\n[sweep.parameters]\n"controller.kp1" = [1.0]\n')
    with pytest.raises(InputError) as e:
        spec.load(f, resolve_model)
    assert f"{f}: name" in str(e.value) and "--out" in str(e.value), str(e.value)


HUGE = {
    "stop 1e308": ("[experiment]\nstop = 1e308\n", "mode = \"grid\"", '"controller.kp1" = [1.0]', "experiment"),
    "stop 10**400": (f"[experiment]\nstop = {10 ** 400}\n", "mode = \"grid\"", '"controller.kp1" = [1.0]',
                     "experiment.stop"),
    "step 5e-324": ("[experiment]\nstep = 5e-324\n", "mode = \"grid\"", '"controller.kp1" = [1.0]', "experiment"),
    "value 10**400": ("", "mode = \"grid\"", f'"controller.kp1" = [{10 ** 400}]', 'sweep.parameters."controller.kp1"'),
    "5000 digits": ("", "mode = \"grid\"", f'"controller.kp1" = [{"9" * 5000}]', "not a valid TOML file"),
    "uniform width": ("", "mode = \"random\"\nsamples = 3", '"controller.kp1" = { uniform = [-1.7e308, 1.7e308] }',
                      'sweep.parameters."controller.kp1".uniform'),
    "uniform 10**400": ("", "mode = \"random\"\nsamples = 3", f'"controller.kp1" = {{ uniform = [0, {10 ** 400}] }}',
                        'sweep.parameters."controller.kp1".uniform'),
    "integer 2**32": ("", "mode = \"grid\"", '"path.direction" = [1, 4294967296]', 'sweep.parameters."path.direction"'),
    "choice 2**31": ("", "mode = \"random\"\nsamples = 2", '"path.direction" = { choice = [-1, 2147483648] }',
                     'sweep.parameters."path.direction"'),
    "samples 1e12": ("", "mode = \"lhs\"\nsamples = 1000000000000", '"controller.kp1" = { uniform = [1.0, 2.0] }',
                     "sweep.samples"),
    "seed 10**30": ("", f"mode = \"random\"\nsamples = 2\nseed = {10 ** 30}", '"controller.kp1" = { uniform = [1.0, 2.0] }',
                    "sweep.seed"),
}


@pytest.mark.parametrize("case", sorted(HUGE))
def test_huge_numbers_are_one_line_errors(tmp_path, case):
    experiment, head, params, key = HUGE[case]
    f = tmp_path / "s.toml"
    f.write_text(f'scenario = "{LINE}"\n{experiment}[sweep]\n{head}\n[sweep.parameters]\n{params}\n')
    t0 = time.monotonic()
    r = run_cli("sweep", str(f), "--out", str(tmp_path / "o"), timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and f"{f}: {key}" in r.stderr, r.stderr
    assert len(r.stderr) < 600 and time.monotonic() - t0 < 60, r.stderr
