"""Malformed scenarios (tests/data/*.toml) and bad overrides: one-line InputErrors naming the
file and key; through the command line, exit status 2 and no traceback.

Each file is scenarios/line.toml with one mistake. The whole table runs in process against
the loader (parser and constructor); a few cases also run through ``python -m ckc_fmu run``
in a subprocess, as a user runs them, where nothing may be simulated (no results folder).
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from ckc_fmu.export.build.versions import resolve_model
from ckc_fmu.core.errors import InputError
from ckc_fmu.cosim import scenario
from ckc_fmu.cosim.scenario import Overrides

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data"
LINE = ROOT / "scenarios" / "line.toml"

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

# command-line overrides -> words of the message
OVERRIDES = [
    (["--step=-1e-3"], ["--step", "positive"]),
    (["--stop=-1"], ["--stop", "not after the start"]),
    (["--stop", "1.0005"], ["--stop", "whole number of steps"]),
    (["--set", "controller.kp1"], ["--set", "inst.param=value"]),
    (["--set", "robot.kp1=3"], ["--set robot.kp1", "unknown instance"]),
    (["--set", "controller.kp1=fast"], ["--set controller.kp1", "number"]),
    (["--set", "plant.coriolis=maybe"], ["--set plant.coriolis", "true or false"]),
]


def _message(path: Path, overrides: Overrides = Overrides()) -> str:
    with pytest.raises(InputError) as info:
        scenario.load(path, overrides, resolve_model=resolve_model)
    return str(info.value)


def _overrides(args: list[str]) -> Overrides:
    """The Overrides the run verb makes of these arguments (its own parser and helper)."""
    import argparse

    from ckc_fmu.commands import run
    from ckc_fmu.commands.common import scenario_overrides

    ap = argparse.ArgumentParser()
    run.add_arguments(ap)
    return scenario_overrides(ap.parse_args([str(LINE), *args]))


def _run(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "ckc_fmu", "run", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=120, env={**os.environ, "PYTHONUNBUFFERED": "1"})


def test_the_table_covers_at_least_twelve_files():
    on_disk = {p.stem for p in DATA.glob("*.toml")}
    assert set(CASES) <= on_disk
    assert len(CASES) >= 12


@pytest.mark.parametrize("name", sorted(CASES))
def test_malformed_scenario_is_one_line_naming_file_and_key(name):
    msg = _message(DATA / f"{name}.toml")
    assert f"{name}.toml" in msg, msg          # the message names the file
    for word in CASES[name]:
        assert word in msg, (word, msg)
    assert "\n" not in msg.strip(), msg         # one paragraph, no dump


@pytest.mark.parametrize("args, words", OVERRIDES)
def test_bad_command_line_overrides_are_one_line_naming_the_option(args, words):
    with pytest.raises(InputError) as info:
        scenario.load(LINE, _overrides(args), resolve_model=resolve_model)
    for w in words:
        assert w in str(info.value), (w, str(info.value))


def test_a_model_name_without_a_resolver_is_bad_input():
    with pytest.raises(InputError) as info:
        scenario.load(LINE)
    msg = str(info.value)
    assert "line.toml" in msg and "components.path.fmu" in msg and "'PathGenerator'" in msg


# ---------------------------------------------------------------------------------------------
# through the command line: exit status 2, one line on stderr, no traceback, nothing written

@pytest.mark.parametrize("name", ["not_toml", "negative_step", "unknown_model", "unconnected_input"])
def test_malformed_scenario_exits_2_naming_the_key(tmp_path, name):
    proc = _run([str(DATA / f"{name}.toml"), "--out", str(tmp_path / "out"), "--quiet"], tmp_path)
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    err = proc.stderr
    assert "Traceback" not in err and "Traceback" not in proc.stdout
    assert f"{name}.toml" in err, err
    for word in CASES[name]:
        assert word in err, (word, err)
    assert len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "out").exists()


def test_bad_override_exits_2(tmp_path):
    proc = _run([str(LINE), "--out", str(tmp_path / "out"), "--set", "controller.kp1=fast"], tmp_path)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr and "--set controller.kp1" in proc.stderr
    assert not (tmp_path / "out").exists()


def test_missing_scenario_file_exits_2(tmp_path):
    proc = _run([str(tmp_path / "nope.toml")], tmp_path)
    assert proc.returncode == 2 and "nope.toml" in proc.stderr and "not found" in proc.stderr
    assert "Traceback" not in proc.stderr
