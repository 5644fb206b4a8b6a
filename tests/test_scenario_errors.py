"""Malformed scenarios (tests/data/*.toml): exit status 2, a message naming the key, no traceback.

Each file is scenarios/line.toml with one mistake. They run through ``python -m ckc_fmu run``
in a subprocess, as a user runs them; nothing may be simulated (no results folder appears).
"""
from __future__ import annotations

import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data"

# file -> words the one-paragraph message must contain (the key, and what was wrong/expected)
CASES = {
    "unknown_top_key": ["experimnt", "unknown key", "expected one of"],
    "unknown_experiment_key": ["experiment.stepsize", "unknown key"],
    "negative_step": ["experiment.step", "positive"],
    "zero_step": ["experiment.step", "positive"],
    "stop_before_start": ["experiment.stop", "not after the start"],
    "step_wrong_type": ["experiment.step", "a string", "number"],
    "unknown_algorithm": ["experiment.algorithm", "newton", "gauss-seidel"],
    "output_interval_not_multiple": ["experiment.output_interval", "multiple"],
    "realtime_wrong_type": ["experiment.realtime", "true or false"],
    "unknown_instance": ["controler", "unknown instance", "path, controller, plant"],
    "unknown_variable": ["connections", "vx_desired", "PathGenerator"],
    "output_to_output": ["path.x_d", "must be an input"],
    "unconnected_input": ["plant.F2", "not connected"],
    "unknown_parameter": ["components.controller.parameters.kp3", "no parameter", "kp1"],
    "parameter_wrong_type": ["components.controller.parameters.kp1", "high", "number"],
    "boolean_wrong_type": ["components.plant.parameters.coriolis", "true or false"],
    "parameter_is_output": ["components.plant.parameters.l1", "output"],
    "connected_input_with_value": ["plant.F1", "connected and also given a value"],
    "unknown_model": ["components.plant.fmu", "CkcPlnt", "CkcPlant"],
    "missing_fmu_file": ["components.plant.fmu", "not found"],
    "not_toml": ["not valid TOML", "line 20"],
    "record_unknown_variable": ["record.variables[1]", "'z'"],
    "metrics_unknown_instance": ["metrics.plant", "robot"],
    "guard_negative": ["guard.max_tracking_error_mm", "non-negative"],
    "no_components": ["components", "at least one"],
}


def _run(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "ckc_fmu", "run", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=120, env={**os.environ, "PYTHONUNBUFFERED": "1"})


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    """Run every malformed file once (two at a time: each is a separate interpreter)."""
    from ckc_fmu.export.fmubuild import build_all

    build_all()  # bring the default build folder up to date once, before parallel runs
    tmp = tmp_path_factory.mktemp("bad")
    files = {name: DATA / f"{name}.toml" for name in CASES}

    def one(item):
        name, path = item
        return name, _run([str(path), "--out", str(tmp / name), "--quiet"], tmp)

    with ThreadPoolExecutor(2) as pool:
        return dict(pool.map(one, files.items())), tmp


def test_the_table_covers_at_least_twelve_files():
    on_disk = {p.stem for p in DATA.glob("*.toml")}
    assert set(CASES) <= on_disk
    assert len(CASES) >= 12


@pytest.mark.parametrize("name", sorted(CASES))
def test_malformed_scenario_exits_2_naming_the_key(outcomes, name):
    results, tmp = outcomes
    proc = results[name]
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    err = proc.stderr
    assert "Traceback" not in err and "Traceback" not in proc.stdout
    assert f"{name}.toml" in err, err          # the message names the file
    for word in CASES[name]:
        assert word in err, (word, err)
    assert len(err.strip().splitlines()) == 1, err  # one paragraph, no dump
    assert not (tmp / name).exists()            # nothing ran, nothing written


@pytest.mark.parametrize("args, words", [
    (["--step=-1e-3"], ["--step", "positive"]),
    (["--stop=-1"], ["--stop", "not after the start"]),
    (["--stop", "1.0005"], ["--stop", "whole number of steps"]),
    (["--set", "controller.kp1"], ["--set", "inst.param=value"]),
    (["--set", "robot.kp1=3"], ["--set robot.kp1", "unknown instance"]),
    (["--set", "controller.kp1=fast"], ["--set controller.kp1", "number"]),
    (["--set", "plant.coriolis=maybe"], ["--set plant.coriolis", "true or false"]),
])
def test_bad_command_line_overrides_exit_2(tmp_path, args, words):
    proc = _run([str(ROOT / "scenarios" / "line.toml"), "--out", str(tmp_path / "out"), *args], tmp_path)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    for w in words:
        assert w in proc.stderr, (w, proc.stderr)
    assert not (tmp_path / "out").exists()


def test_missing_scenario_file_exits_2(tmp_path):
    proc = _run([str(tmp_path / "nope.toml")], tmp_path)
    assert proc.returncode == 2 and "nope.toml" in proc.stderr and "not found" in proc.stderr
    assert "Traceback" not in proc.stderr
