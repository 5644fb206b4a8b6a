"""Bad input is one line and exit status 2: never a traceback, never a runaway allocation.

Every number a scenario file, a ``--set``/``--stop``/``--step`` override or a command-line
option sets is bounded (ckc_fmu.core.bounds, the one place of the limits); sizes made of
them (the steps of a run, the memory it preallocates, the frames of an animation, the
points of a design) are refused before anything of that size is allocated. Through the
command line as a user runs it (``python -m ckc_fmu``), then the bounds in process, and a
property test: whatever values a TOML file or an override holds, the loader gives a valid
scenario or an InputError, never another exception.
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
import threading
import tomllib
from pathlib import Path

import pytest

from conftest import run_cli
from ckc_fmu.core import bounds
from ckc_fmu.core.errors import InputError
from ckc_fmu.cosim import scenario
from ckc_fmu.cosim.scenario import Overrides
from ckc_fmu.export.build.versions import resolve_model

ROOT = Path(__file__).resolve().parents[1]
LINE = ROOT / "scenarios" / "line.toml"
HUGE = "1" * 400            # a 400-digit integer


def _line_with(tmp_path: Path, old: str, new: str, name: str = "case.toml") -> Path:
    """scenarios/line.toml with one line's text replaced, written to tmp_path/name."""
    text = LINE.read_text()
    assert old in text, old
    path = tmp_path / name
    path.write_text(text.replace(old, new, 1))
    return path


def _one_line_exit_2(proc: subprocess.CompletedProcess, *words: str) -> str:
    """The contract for bad input: status 2, one line on stderr naming the key and the limit."""
    assert proc.returncode == 2, (proc.returncode, proc.stdout[-2000:], proc.stderr[-2000:])
    assert "Traceback" not in proc.stderr and "Traceback" not in proc.stdout, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


# ---------------------------------------------------------------------------------------------
# run: numbers in the file and on the command line

@pytest.mark.parametrize("old, new, words", [
    ("stop = 8.0 ", f"stop = {HUGE} ", ["experiment.stop", "400 digits"]),
    ("stop = 8.0 ", "stop = 1e308 ", ["experiment.stop", "1e+308", "1e+09"]),
    ("step = 1e-3 ", f"step = {HUGE} ", ["experiment.step", "400 digits"]),
    ("kp1 = 2400.0", f"kp1 = {HUGE}", ["components.controller.parameters.kp1", "400 digits"]),
    ("kp1 = 2400.0", "kp1 = nan", ["components.controller.parameters.kp1", "nan"]),
    ('kind = "line", ', 'kind = "line", direction = 4294967297, ',
     ["components.path.parameters.direction", "4294967297", "2147483647"]),
    ("settling_time = 1.0", f"settling_time = {HUGE}", ["metrics.settling_time", "400 digits"]),
    ("max_tracking_error_mm = 50.0", f"max_tracking_error_mm = -{HUGE}", ["guard.max_tracking_error_mm"]),
])
def test_huge_and_non_finite_numbers_in_the_file_are_one_line(tmp_path, old, new, words):
    path = _line_with(tmp_path, old, new)
    _one_line_exit_2(run_cli("run", str(path), "--out", str(tmp_path / "out"), "--no-plots", timeout=120),
                     "case.toml", *words)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("args, words", [
    (["--set", f"controller.kp1={HUGE}"], ["--set controller.kp1", "400 digits"]),
    (["--set", f"controller.kp1=-{HUGE}"], ["--set controller.kp1", "400 digits"]),
    (["--set", "controller.kp1=inf"], ["--set controller.kp1", "inf"]),
    (["--set", "path.direction=4294967297"], ["--set path.direction", "2147483647"]),   # would wrap to 1
    (["--set", f"path.direction={HUGE}"], ["--set path.direction", "400 digits"]),
    (["--stop", "1e300"], ["--stop", "1e+300", "1e+09"]),
    (["--stop", HUGE], ["--stop", "1e+09"]),
    (["--step", "1e300"], ["--step", "1e+09"]),
])
def test_huge_overrides_are_one_line(tmp_path, args, words):
    _one_line_exit_2(run_cli("run", "line", "--out", str(tmp_path / "out"), "--no-plots", *args, timeout=120),
                     *words)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("args, words", [
    (["--stop", "1e9"], ["--stop", "experiment.step", "= 1,000,000,000,000,", "limit of 100,000,000"]),
    (["--step", "1e-9"], ["experiment.stop, --step", "= 8,000,000,000,", "limit of 100,000,000"]),
])
def test_runs_over_the_step_limit_are_refused_before_allocating(tmp_path, args, words):
    """1e12 steps would be a 109 TiB recorder; 8e9 steps of 1e-9 s would run for days: both
    refused at once (the subprocess returns; nothing is allocated, nothing written)."""
    _one_line_exit_2(run_cli("run", "line", "--out", str(tmp_path / "out"), "--no-plots", *args, timeout=120),
                     *words)
    assert not (tmp_path / "out").exists()


def test_the_step_limit_is_the_environments_when_set(tmp_path, monkeypatch):
    monkeypatch.setenv(bounds.MAX_STEPS_ENV, "100")
    _one_line_exit_2(run_cli("run", "line", "--out", str(tmp_path / "out"), "--no-plots", "--stop", "0.2",
                             timeout=120), "= 200,", "more than the limit of 100;", bounds.MAX_STEPS_ENV)
    monkeypatch.setenv(bounds.MAX_STEPS_ENV, "lots")
    _one_line_exit_2(run_cli("run", "line", "--out", str(tmp_path / "out"), "--no-plots", "--stop", "0.2",
                             timeout=120), bounds.MAX_STEPS_ENV, "'lots' is not an integer")


def test_a_recorder_larger_than_memory_is_refused_with_its_size(tmp_path, monkeypatch):
    """With the step limit lifted, 1e11 steps of 15 recorded columns would need 11 TiB: refused,
    naming the rows, the columns, the size and the limit (a share of the memory available)."""
    monkeypatch.setenv(bounds.MAX_STEPS_ENV, str(10 ** 12))
    line = _one_line_exit_2(run_cli("run", "line", "--out", str(tmp_path / "out"), "--no-plots", "--stop", "1e8",
                                    timeout=120), "line.toml: experiment", "100,000,000,002 rows", "TiB",
                            "available", "output_interval")
    cols = int(line.split(" rows x ")[1].split()[0])
    recorded = scenario.load(LINE, resolve_model=resolve_model).record   # every Real output
    assert cols == 1 + len(recorded)
    size = float(line.split("would need ")[1].split()[0])
    # rows x columns x 8 bytes, in TiB to the message's 3 digits
    assert size == pytest.approx((10 ** 11 + 2) * cols * 8 / 2 ** 40, rel=5e-3)


def test_a_long_run_warns_with_its_steps_and_time(tmp_path):
    """Under the limit but over a million steps: one warning line on stderr before the run
    starts (the run itself is then stopped: only the warning is under test)."""
    cmd = [sys.executable, "-m", "ckc_fmu", "run", "line", "--step", "1e-9", "--stop", "0.0011",
           "--out", str(tmp_path / "out"), "--no-plots"]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    watchdog = threading.Timer(300, proc.kill)   # a generous bound on the wait for the warning
    watchdog.start()
    lines = []
    try:
        for line in proc.stderr:                 # until the warning (it comes before the run), or the end
            lines.append(line)
            if "warning" in line:
                break
    finally:
        watchdog.cancel()
        proc.kill()
        proc.wait(timeout=60)
    warning = [w for w in lines if "warning" in w]
    assert len(warning) == 1, lines
    assert "1,100,000 communication steps of 1e-09 s" in warning[0] and "roughly" in warning[0], warning


def test_a_short_run_does_not_warn(tmp_path):
    proc = run_cli("run", "line", "--stop", "0.05", "--out", str(tmp_path / "out"), "--no-plots", timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "warning" not in proc.stderr


# ---------------------------------------------------------------------------------------------
# run: names, loops, refused parameters

@pytest.mark.parametrize("name", ["ABS", "../../x", "..", ".", "", "a/b", "a\\b", "tab\there"])
def test_a_name_that_is_not_one_folder_is_refused(tmp_path, name):
    """The default output folder is results/<name>/: an absolute or climbing name would write
    outside it. Refused, pointing at --out; nothing written where the name points."""
    target = tmp_path / "elsewhere" / "abs"
    name = str(target) if name == "ABS" else name
    work = tmp_path / "work" / "deep"
    work.mkdir(parents=True)
    path = _line_with(tmp_path, 'name = "line"', f"name = {tomllib_string(name)}")
    _one_line_exit_2(run_cli("run", str(path), "--no-plots", cwd=work, timeout=120), "case.toml: name", "--out")
    assert not target.exists() and not (work.parent / "x").exists() and not (work / "results").exists()


def tomllib_string(text: str) -> str:
    """text as a TOML basic string."""
    out = text.replace("\\", "\\\\").replace('"', '\\"').replace("\t", "\\t")
    assert tomllib.loads(f'v = "{out}"')["v"] == text
    return f'"{out}"'


def test_a_plain_name_with_a_dot_and_a_space_is_fine(tmp_path):
    path = _line_with(tmp_path, 'name = "line"', 'name = "line v2.1 (short)"')
    s = scenario.load(path, Overrides(stop=0.01), resolve_model=resolve_model)
    assert s.name == "line v2.1 (short)"


LOOP = """
name = "loop"
[experiment]
stop = 0.01
step = 1e-3
[components.a]
fmu = "CartesianPD"
parameters = { x_d = 0.0, y_d = -0.8, vx_d = 0.0, vy_d = 0.0 }
[components.b]
fmu = "CartesianPD"
parameters = { x_d = 0.0, y_d = -0.8, vx_d = 0.0, vy_d = 0.0 }
[connections]
"a.l1" = "b.x"
"a.l2" = "b.y"
"b.l1" = "a.x"
"b.l2" = "a.y"
"""


def test_an_algebraic_loop_is_bad_input(tmp_path):
    """Two controllers whose measured position (a feedthrough of l1, l2) feeds the other's
    l1, l2: the connections make a loop. That is the scenario's fault: exit 2, one line
    naming the file and the connections, before any FMU is instantiated (nothing written)."""
    path = tmp_path / "loop.toml"
    path.write_text(LOOP)
    _one_line_exit_2(run_cli("run", str(path), "--out", str(tmp_path / "out"), "--no-plots", timeout=120),
                     "loop.toml: connections: algebraic loop", "a.l1 <- b.x", "b.l1 <- a.x")
    assert not (tmp_path / "out").exists()


def test_a_parameter_the_fmu_refuses_is_one_line(tmp_path):
    """The FMU's own log line is not echoed beside the CLI's: one line, naming the component,
    the parameter, the value and why."""
    proc = run_cli("run", "line", "--out", str(tmp_path / "out"), "--no-plots", "--set", "plant.m1=-1",
                   timeout=120)
    line = _one_line_exit_2(proc, "--set plant.m1", "invalid parameter", "m1", "-1")  # where it was given
    assert line.startswith("ckc-fmu run: error:"), line


# ---------------------------------------------------------------------------------------------
# design and animate

@pytest.mark.parametrize("args, words", [
    (["--rates", "1e308"], ["--rates", "1e+308", "1e+06"]),
    (["--rates", "1e-300"], ["--rates", "0.001"]),
    (["--rates", ",".join(["30"] * 5000)], ["--rates", "5000 numbers", "1000"]),
    (["--path-points", "1000000000"], ["--path-points", "10000"]),
    (["--path-points", "1e9"], ["--path-points", "not an integer"]),
    (["--gains", "1e308,2600,20,20"], ["--gains", "1e+09"]),
    (["--wn", "1e-300,60", "--zeta", "0.3,0.3"], ["--wn", "0.001"]),
    (["--wn", "60,60", "--zeta", "1e300,0.3"], ["--zeta", "100"]),
    (["--poles=-1e300+1j,-1e300-1j,-1+1j,-1-1j"], ["--poles", "1e+07"]),
])
def test_design_arguments_are_bounded(tmp_path, args, words):
    """Out of range, the sampled loop's matrices overflow (LinAlgError), the least-squares fit
    gives up with RuntimeWarnings, a billion path points run out of memory: all refused."""
    _one_line_exit_2(run_cli("design", *args, "--plot", str(tmp_path / "p.png"), cwd=tmp_path, timeout=120),
                     *words)


def test_design_at_the_bounds_still_answers(tmp_path):
    proc = run_cli("design", "--gains", "1e9,1e9,1e9,1e9", "--rates", "0.001,1e6", "--path-points", "2",
                   "--plot", str(tmp_path / "p.png"), "--json", cwd=tmp_path, timeout=300)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    import json

    out = json.loads(proc.stdout)
    assert all(math.isfinite(r) for r in out["sampled"]["spectral_radius"])


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    where = tmp_path_factory.mktemp("run") / "line"
    proc = run_cli("run", "line", "--stop", "0.5", "--out", str(where), "--no-plots", timeout=300)
    assert proc.returncode == 0, proc.stderr
    return where


@pytest.mark.parametrize("args", [["--speed", "1e-9"], ["--speed", "1e-300"], ["--fps", "50", "--speed", "1e-4"]])
def test_animate_refuses_more_frames_than_the_limit(tmp_path, run_dir, args):
    _one_line_exit_2(run_cli("animate", str(run_dir), "-o", str(tmp_path / "a.gif"), *args, timeout=120),
                     "--fps, --speed", "number of frames", "50,000")
    assert not (tmp_path / "a.gif").exists()


def test_animate_refuses_a_frame_rate_below_its_range(tmp_path, run_dir):
    """--fps 1e-300 made a frame delay too large for the GIF format (OverflowError in pillow)."""
    _one_line_exit_2(run_cli("animate", str(run_dir), "-o", str(tmp_path / "a.gif"), "--fps", "1e-300",
                             timeout=120), "--fps", "0.01")
    assert not (tmp_path / "a.gif").exists()


# ---------------------------------------------------------------------------------------------
# the bounds in process

def test_finite_takes_numbers_in_range_and_refuses_the_rest():
    assert bounds.finite("k", 3, 0, 5) == 3.0 and isinstance(bounds.finite("k", 3, 0, 5), float)
    assert bounds.finite("k", 0.0, 0.0, 1.0) == 0.0
    assert bounds.finite("k", 10 ** 300, 0) == 1e300          # an int a float can hold is a number
    for v in (10 ** 400, -10 ** 400, math.nan, math.inf, -math.inf, True, "3", None, [1]):
        with pytest.raises(InputError, match=r"^k: "):
            bounds.finite("k", v)
    for v, kw in ((0.0, dict(lo=0.0, lo_open=True)), (5.0001, dict(hi=5.0)), (-1e-300, dict(lo=0.0))):
        with pytest.raises(InputError, match=r"^k: is "):
            bounds.finite("k", v, **kw)


def test_count_takes_integers_in_range_only():
    lo, hi = bounds.INT32
    assert bounds.count("k", hi, lo, hi) == 2147483647 and bounds.count("k", lo, lo, hi) == -2147483648
    for v in (hi + 1, lo - 1, 10 ** 400, 3.0, True, "3", math.nan):
        with pytest.raises(InputError, match=r"^k: is .*expected an integer in \[-2147483648, 2147483647\]"):
            bounds.count("k", v, lo, hi)
    assert bounds.parse_count("--n", " 42 ", 2, 100) == 42
    with pytest.raises(InputError, match="not an integer"):
        bounds.parse_count("--n", "4e1", 2, 100)


def test_check_count_refuses_huge_infinite_and_nan_sizes():
    assert bounds.check_count("k", 1e8, 10 ** 8, "steps", "fewer") == 10 ** 8
    for n in (1e8 + 1, math.inf, math.nan, 1e308 * 10):
        with pytest.raises(InputError, match="more than the limit of 100,000,000; expected fewer"):
            bounds.check_count("k", n, 10 ** 8, "steps", "fewer")


def test_huge_numbers_show_by_their_length():
    assert bounds.show(10 ** 399) == "100000... (400 digits)"
    assert bounds.show(-(10 ** 30)) == "-100000... (31 digits)"
    assert bounds.show(12345) == "12345" and len(bounds.show("x" * 10_000)) <= 80


@pytest.mark.parametrize("stop", [4.5e-142, 1e-10, 4e-4])
def test_a_run_shorter_than_one_step_is_refused(stop):
    """(found by the property test below: stop = 4.5e-142 passed as "a whole number of steps", zero)"""
    with pytest.raises(InputError, match="shorter than one step of 0.001 s"):
        scenario.load(LINE, Overrides(stop=stop), resolve_model=resolve_model)


def test_the_step_limit_lets_the_limit_itself_through(monkeypatch):
    monkeypatch.setenv(bounds.MAX_STEPS_ENV, "1000")
    assert scenario.load(LINE, Overrides(stop=1.0), resolve_model=resolve_model).experiment.steps == 1000
    with pytest.raises(InputError, match="= 1,001, more than the limit of 1,000;"):
        scenario.load(LINE, Overrides(stop=1.001), resolve_model=resolve_model)


def test_string_parameters_are_bounded():
    with pytest.raises(InputError, match="--set path.kind: is a string of 70000 characters"):
        scenario.load(LINE, Overrides(sets=(("path", "kind", "x" * 70000),)), resolve_model=resolve_model)
    with pytest.raises(InputError, match="with a NUL"):
        scenario.load(LINE, Overrides(sets=(("path", "kind", "line\0circle"),)), resolve_model=resolve_model)


# ---------------------------------------------------------------------------------------------
# property: any value where a number goes gives a scenario or an InputError, nothing else

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402

_VALUES = st.one_of(
    st.integers(), st.integers(min_value=-(10 ** 400), max_value=10 ** 400),
    st.sampled_from([0, -1, 1, 2 ** 31, -(2 ** 31) - 1, 10 ** 400, 1e308, -1e308, 5e-324, 1e-9, 1e9, 1e12]),
    st.floats(allow_nan=True, allow_infinity=True), st.booleans(), st.text(max_size=20),
    st.lists(st.integers(), max_size=3), st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))

#: (table path, key) where the parser meets a number (or a parameter of any type)
_SLOTS = [(("experiment",), "start"), (("experiment",), "stop"), (("experiment",), "step"),
          (("experiment",), "output_interval"), (("metrics",), "settling_time"),
          (("guard",), "max_tracking_error_mm"), (("components", "controller", "parameters"), "kp1"),
          (("components", "controller", "parameters"), "sample_period"),
          (("components", "path", "parameters"), "direction"), (("components", "path", "parameters"), "kind"),
          (("components", "plant", "parameters"), "coriolis"), (("components", "plant", "parameters"), "m1"),
          ((), "name")]


def _base() -> dict:
    return tomllib.loads(LINE.read_text())


def _accepts_or_refuses(data: dict, overrides: Overrides = Overrides()) -> None:
    from ckc_fmu.cosim.master import check_run

    try:
        s = scenario.from_dict(data, LINE, overrides, resolve_model=resolve_model)
        check_run(s)
    except InputError as exc:
        assert "\n" not in str(exc) and len(str(exc)) < 1000, str(exc)
        return
    ex = s.experiment
    assert math.isfinite(ex.start) and math.isfinite(ex.stop) and ex.step > 0
    assert 1 <= ex.steps <= bounds.max_steps() and ex.output_every >= 1
    assert s.name and "/" not in s.name


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(slots=st.lists(st.tuples(st.sampled_from(_SLOTS), _VALUES), min_size=1, max_size=3))
def test_any_value_in_a_scenario_file_is_a_scenario_or_an_input_error(slots):
    data = _base()
    for (where, key), value in slots:
        table = data
        for part in where:
            table = table.setdefault(part, {})
        table[key] = value
    _accepts_or_refuses(data)


_TEXTS = st.one_of(st.sampled_from([HUGE, "-" + HUGE, "1e400", "nan", "inf", "-inf", "1e308", "-1e308", "1e-9",
                                    "0", "-1", "4294967297", "true", '"x"', "[1, 2]", "{a = 1}", "", "1_000"]),
                   st.text(max_size=12), st.integers().map(str), st.floats().map(repr))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(step=st.one_of(st.none(), st.floats(), st.sampled_from([1e-300, 5e-324, 1e-9, 1e9, 1e300])),
       stop=st.one_of(st.none(), st.floats(), st.integers(min_value=-(10 ** 400), max_value=10 ** 400)),
       sets=st.lists(st.tuples(st.sampled_from(["controller.kp1", "path.direction", "path.kind",
                                                "plant.coriolis", "controller.sample_period"]), _TEXTS),
                     max_size=3))
def test_any_override_is_a_scenario_or_an_input_error(step, stop, sets):
    try:
        parsed = Overrides.parse_sets([f"{k}={v}" for k, v in sets])
    except InputError:
        return
    _accepts_or_refuses(_base(), Overrides(step=step, stop=stop, sets=parsed))
