"""``ckc-fmu run`` as a user runs it (subprocess, temporary folder): the README's main job,
the divergence of the 3 samples/s scenario and an FMU error mid-run."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"


def ckc_fmu(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    exe = shutil.which("ckc-fmu")
    cmd = [exe] if exe else [sys.executable, "-m", "ckc_fmu"]
    return subprocess.run(cmd + list(args), cwd=cwd, capture_output=True, text=True, timeout=300,
                          env={**os.environ, "PYTHONUNBUFFERED": "1"})


@pytest.fixture(scope="module")
def main_job(tmp_path_factory):
    """`ckc-fmu run scenarios/line.toml` in a fresh folder holding a copy of scenarios/."""
    tmp = tmp_path_factory.mktemp("mainjob")
    shutil.copytree(SCENARIOS, tmp / "scenarios")
    return ckc_fmu("run", "scenarios/line.toml", cwd=tmp), tmp / "results" / "line"


@pytest.fixture(scope="module")
def line_reference():
    """The monolithic reference (plain Python/scipy, no FMI) of the whole line scenario."""
    from ckc_fmu.analysis import reference
    from ckc_fmu.export.build.versions import resolve_model
    from ckc_fmu.cosim import scenario

    s = scenario.load(SCENARIOS / "line.toml", resolve_model=resolve_model)
    return s, reference.simulate(s)


def test_main_job_writes_results_metrics_and_plots(main_job):
    proc, out = main_job
    assert proc.returncode == 0, proc.stderr
    for name in ("results.csv", "metrics.json", "path_xy.png", "deviation.png", "velocity.png", "forces.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    for name in ("max path deviation", "rms path deviation", "velocity ratio", "peak forces"):
        assert name in proc.stdout
    assert "Traceback" not in proc.stderr


def test_results_csv_is_readable_by_fmpy_and_matches_the_reference(main_job, line_reference):
    from fmpy.util import read_csv

    _, out = main_job
    res = read_csv(out / "results.csv")
    names = res.dtype.names
    assert names[0] == "time"
    for col in ("path.x_d", "path.y_d", "controller.F1", "controller.F2", "plant.x", "plant.y", "plant.l1"):
        assert col in names
    assert res["time"][-1] == pytest.approx(8.0) and res.size == 8001
    # against the monolithic reference over the whole run (independent integration, no FMI)
    _, ref = line_reference
    assert ref.data.shape[0] == res.size and ref.time == pytest.approx(res["time"], abs=1e-12)
    dx = np.hypot(res["plant.x"] - ref["plant.x"], res["plant.y"] - ref["plant.y"])
    assert dx.max() < 0.05e-3


def test_metrics_json_matches_metrics_recomputed_from_the_reference(main_job, line_reference):
    from ckc_fmu.analysis import metrics

    _, out = main_job
    info = json.loads((out / "metrics.json").read_text())
    assert info["completed"] is True and info["algorithm"] == "gauss-seidel" and info["step_s"] == 1e-3
    m = info["metrics"]
    assert m["t_approach"] == 2.0 and m["settling_time"] == 1.0
    s, ref_result = line_reference
    ref = metrics.from_result(ref_result, s)
    for key in ("max_path_deviation_mm", "rms_path_deviation_mm", "max_tracking_error_mm", "velocity_ratio"):
        assert m[key] == pytest.approx(getattr(ref, key), rel=1e-3, abs=1e-4), key


def test_three_samples_per_second_diverges_and_stops_cleanly(tmp_path):
    proc = ckc_fmu("run", str(SCENARIOS / "line_3sps.toml"), "--out", "out", "--quiet", cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr
    assert "diverged" in proc.stderr and "max_tracking_error_mm" in proc.stderr
    assert "Traceback" not in proc.stderr
    info = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert info["completed"] is False and "diverged" in info["error"]
    data = np.loadtxt(tmp_path / "out" / "results.csv", delimiter=",", skiprows=1)
    assert np.isfinite(data).all()
    x, y = data[:, -2], data[:, -1]
    assert np.hypot(x - x[0], y - y[0]).max() < 0.2   # stopped near the guard, not flung away
    assert not list((tmp_path / "out").glob("*.png"))


def test_fmu_error_mid_run_exits_1_with_every_step_before_it(tmp_path):
    proc = ckc_fmu("run", str(SCENARIOS / "line.toml"), "--out", "out", "--stop", "3",
                   "--set", "plant.min_depth=0.755", "--set", "path.direction=-1", cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr
    assert "[plant] Error:" in proc.stderr            # the FMU's own message, with the instance name
    assert "near-singular" in proc.stderr and "run failed" in proc.stderr
    assert "Traceback" not in proc.stderr
    data = np.loadtxt(tmp_path / "out" / "results.csv", delimiter=",", skiprows=1)
    k = np.arange(data.shape[0])
    assert data[:, 0] == pytest.approx(k * 1e-3, abs=1e-9)    # every step, none missing
    t_fail = float(proc.stderr.split("fmi2DoStep from t = ")[1].split(" s")[0])
    assert data[-1, 0] == pytest.approx(t_fail)                # up to the failing step's start
    assert np.isfinite(data).all()


@pytest.mark.parametrize("setting, component, words", [
    ("plant.l1_0=5", "plant", "the links cannot meet"),
    ("controller.sample_period=-1", "controller", "sample_period must be a positive"),
    ("path.kind=spiral", "path", "must be one of line, sinusoid, circle"),
    ("plant.m1=-0.5", "plant", "m1 must be positive"),
    ("path.speed=-1", "path", "speed must be positive"),
])
def test_parameter_values_an_fmu_refuses_are_bad_input(tmp_path, setting, component, words):
    """A value only the FMU can judge (checked at initialization) still exits 2, naming the
    --set that gave it (not the file's parameters: issue 23) and the FMU's reason, with no traceback and no run: one line (the
    FMU's own log line of the refusal is not echoed beside it). The first refusal ends the
    initialization: no second error from a component fed the refusing one's NaN outputs (the
    controller's "force is not finite")."""
    proc = ckc_fmu("run", str(SCENARIOS / "line.toml"), "--out", "out", "--stop", "0.1", "--no-plots",
                   "--set", setting, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith(f"ckc-fmu run: error: --set {setting.split('=')[0]}: invalid parameter:"), last
    assert "line.toml" not in last and component == setting.split(".")[0]
    assert words in last and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "] Error:" not in proc.stderr, proc.stderr
    assert "not finite" not in proc.stderr, proc.stderr


def test_fmu_warnings_are_surfaced_with_the_instance_name_at_the_chosen_level(tmp_path):
    args = ("run", str(SCENARIOS / "line.toml"), "--stop", "3.5", "--no-plots", "--set", "plant.l_max=0.865")
    shown = ckc_fmu(*args, "--out", "a", cwd=tmp_path)
    assert shown.returncode == 0, shown.stderr
    assert "[plant] Warning:" in shown.stderr and "left the actuator stroke" in shown.stderr
    hidden = ckc_fmu(*args, "--out", "b", "--log-level", "error", cwd=tmp_path)
    assert hidden.returncode == 0 and "[plant]" not in hidden.stderr


def test_ctrl_c_writes_what_was_recorded_and_exits_130(tmp_path):
    import re
    import select
    import signal
    import time

    exe = shutil.which("ckc-fmu")
    cmd = ([exe] if exe else [sys.executable, "-m", "ckc_fmu"]) + [
        "run", str(SCENARIOS / "circle.toml"), "--out", "out", "--realtime"]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,  # (SIGINT as at a terminal)
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    # wait (bounded) until the progress bar reports t >= 0.2 s: the FMUs are loaded and the paced
    # loop is stepping, however long loading took on this machine (no guessed sleep)
    seen, deadline = b"", time.monotonic() + 120.0
    while not [t for t in re.findall(rb"t = +([0-9.]+) /", seen) if float(t) >= 0.2]:
        assert proc.poll() is None and time.monotonic() < deadline, seen.decode(errors="replace")
        if select.select([proc.stderr], [], [], 0.5)[0]:
            seen += os.read(proc.stderr.fileno(), 4096)
    proc.send_signal(signal.SIGINT)
    _, rest = proc.communicate(timeout=60)
    err = (seen + rest).decode(errors="replace")
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    # said once, with what was kept (the CLI adds no second "interrupted" line)
    kept = [line for line in err.splitlines() if "interrupted" in line]
    assert len(kept) == 1 and "interrupted (Ctrl-C): kept" in kept[0] and "recorded rows" in kept[0], err
    info = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert info["completed"] is False and "interrupted" in info["error"]
    data = np.loadtxt(tmp_path / "out" / "results.csv", delimiter=",", skiprows=1)
    assert 200 <= data.shape[0] < 45000 and np.isfinite(data).all()


def test_rt_priority_is_applied_or_warned_and_a_bad_one_is_bad_input(tmp_path):
    p = ckc_fmu("run", str(SCENARIOS / "line.toml"), "--stop", "0.05", "--rt-priority", "200", "--no-plots",
                "--out", str(tmp_path / "bad"), cwd=tmp_path)
    assert p.returncode == 2 and "--rt-priority 200" in p.stderr and "Traceback" not in p.stderr
    assert not (tmp_path / "bad").exists()
    p = ckc_fmu("run", str(SCENARIOS / "line.toml"), "--stop", "0.05", "--rt-priority", "10", "--no-plots",
                "--out", str(tmp_path / "ok"), cwd=tmp_path)
    assert p.returncode == 0, p.stderr   # granted (root) or refused with a warning: the run goes on
    import os
    if os.geteuid() != 0:
        assert "warning" in p.stderr
    assert (tmp_path / "ok" / "results.csv").is_file()


def test_cpus_pins_the_run_and_a_malformed_list_is_bad_input(tmp_path):
    import argparse
    import os

    from ckc_fmu.commands.run import _realtime_priority

    before = os.sched_getaffinity(0)
    try:
        _realtime_priority(argparse.Namespace(rt_priority=0, cpus=str(min(before))))
        assert os.sched_getaffinity(0) == {min(before)}
    finally:
        os.sched_setaffinity(0, before)
    p = ckc_fmu("run", str(SCENARIOS / "line.toml"), "--stop", "0.05", "--cpus", "1-0", "--no-plots",
                "--out", str(tmp_path / "bad"), cwd=tmp_path)
    assert p.returncode == 2 and "--cpus 1-0" in p.stderr and "not a valid range" in p.stderr
    assert not (tmp_path / "bad").exists()
    p = ckc_fmu("run", str(SCENARIOS / "line.toml"), "--stop", "0.05", "--cpus", "0", "--no-plots",
                "--out", str(tmp_path / "ok"), cwd=tmp_path)
    assert p.returncode == 0, p.stderr
