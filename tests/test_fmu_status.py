"""The FMUs' return statuses tell the truth in every host (issue 25; docs/fmus.md, "Return statuses").

A host that trusts the statuses (as the FMI standard says it may: the Modelica Association's
fmuCheck does) must see a failed initialization or a failed step as fmi2Error / fmi3Error, and
every later call that the standard's error state does not allow refused the same way; the calls
it does allow (getting values, the FMU state, reset, free) keep their status. pythonfmu alone
returns fmi2OK from a failed ExitInitializationMode and fmi2Discard from a refused step; the
native shim, the FMU's binary, corrects them from the status the glue keeps.

Hosts: the plain C importers tests/c/fmi2_host.c and fmi3_host.c with ``--trace`` (every call's
status, the whole standard sequence run after a failure), fmpy, and ``ckc-fmu run``. The
expected statuses are the FMI 2.0.4 co-simulation state table (section 4.2.4, column "error")
and FMI 3.0 state Terminated (section 2.3.1), not the code's output.
"""
from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from ckc_fmu.core.dynamics import make_rhs
from ckc_fmu.core.integrator import advance
from ckc_fmu.core.params import REPORT
from ckc_fmu.export import nativehost

from conftest import ROOT, free_port, run_cli
from export_helpers import CLEAN_ENV, compile_host, extract
from fmu_driver import FmuFailure, Instance

OK, WARNING, DISCARD, ERROR, FATAL = range(5)
CC = nativehost.find_compiler()
RUNTIME = nativehost.discover_python()
HOST3 = Path(__file__).parent / "c" / "fmi3_host.c"
_C_HOST = [
    pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the native-host shim is built on Linux only"),
    pytest.mark.skipif(CC is None, reason="no C compiler to build the C importers"),
    pytest.mark.skipif(bool(RUNTIME.problems()), reason="; ".join(RUNTIME.problems()) or "ok"),
]


def needs_c_host(test):
    """Skip a C-host test where the shim or the importers cannot be built."""
    for mark in _C_HOST:
        test = mark(test)
    return test

SC = ROOT / "scenarios"


@pytest.fixture(scope="module")
def hosts(tmp_path_factory):
    d = tmp_path_factory.mktemp("hosts")
    h3 = d / "fmi3_host"
    proc = subprocess.run([*CC.split(), "-std=c99", "-O1", "-Wall", "-Wextra", "-Werror", str(HOST3), "-o", str(h3),
                           "-ldl"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return {2: compile_host(CC, d / "fmi2_host"), 3: h3}


def trace(hosts, fmu: Path, dest: Path, fmi: int, h: float, n: int, reals=None, ints=None, gets=("l1",)):
    """Run the C host with --trace on the extracted fmu: Real values `reals` set before
    initialization and before every step, Integer start values `ints`, the Reals `gets` read at
    every communication point. Returns (calls, rows, process): calls = [(function, status)] in
    call order (FreeInstance: None), rows = the CSV rows (time, then the gets)."""
    unzipped, md = extract(fmu, dest)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    if fmi == 2:
        binary, where = unzipped / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so", \
            (unzipped / "resources").as_uri()
    else:
        binary, where = unzipped / "binaries" / "x86_64-linux" / f"{md.coSimulation.modelIdentifier}.so", \
            str(unzipped / "resources") + "/"
    args = [str(hosts[fmi]), str(binary), where, md.guid, "plant", repr(h), str(n), "--trace", "--logging"]
    for name, value in (reals or {}).items():
        args += ["--set", f"{vr[name]}={value!r}"]
    for name, value in (ints or {}).items():
        args += ["--int", f"{vr[name]}={int(value)}"]
    for name in gets:
        args += ["--get", str(vr[name])]
    proc = subprocess.run(args, capture_output=True, text=True, env=CLEAN_ENV, timeout=120)
    calls, rows = [], []
    for line in proc.stdout.split("\n"):
        if line.startswith("fmi"):
            name, status = line.split()
            calls.append((name[4:], None if status == "-" else int(status)))
        elif line:
            rows.append([float(c) for c in line.split(",")])
    return calls, rows, proc


def after(calls, name):
    """The calls after the first call of `name`."""
    i = [c for c, _ in calls].index(name)
    return calls[i + 1:]


# ------------------------------------------------------------------------------------------
# C hosts (FMI 2.0 and 3.0)

#: case -> (model, (Real values, Integer start values), an output, the logged reason)
FAILED_INIT = {
    "HardwarePlant without a server": ("HardwarePlant", lambda: ({"timeout": 0.2},
                                                                 {"port": free_port(), "retries": 0}),
                                       "l1", "no robot server"),
    "CkcPlant with an unreachable start": ("CkcPlant", lambda: ({"l1_0": 5.0}, {}), "l1",
                                           "the links cannot meet"),
    "CartesianPD with a negative sample period": ("CartesianPD", lambda: ({"sample_period": -1e-3}, {}), "F1",
                                                  "sample_period must be a positive"),
    "PathGenerator with a negative speed": ("PathGenerator", lambda: ({"speed": -0.1}, {}), "x_d",
                                            "speed must be positive"),
}


@needs_c_host
@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("case", sorted(FAILED_INIT))
def test_a_failed_initialization_is_an_error_in_the_c_host(case, fmi, hosts, built_fmus, built_fmus3, tmp_path):
    name, values, output, words = FAILED_INIT[case]
    reals, ints = values()
    fmu = (built_fmus if fmi == 2 else built_fmus3)[name]
    calls, rows, proc = trace(hosts, fmu, tmp_path / "x", fmi, 1e-3, 2, reals, ints, gets=(output,))
    assert words in proc.stderr, proc.stderr
    statuses = dict(calls[:calls.index(("EnterInitializationMode", OK)) + 1])
    assert set(statuses.values()) == {OK}, calls                  # up to initialization all is well
    assert ("ExitInitializationMode", ERROR) in calls, calls       # pythonfmu alone: OK
    later = after(calls, "ExitInitializationMode")
    want = {"GetReal": OK, "GetFloat64": OK,                       # allowed in the error state (values
            "FreeInstance": None}                                  # for debugging only), and free
    for call, status in later:                                     # every other call is refused
        assert status == want.get(call, ERROR), (call, status, calls)
    assert {c for c, _ in later} >= {"DoStep", "Terminate", "FreeInstance"}
    assert all(math.isnan(v) for row in rows for v in row[1:])     # no value invented
    assert proc.returncode == 1


@needs_c_host
@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("failure", ["non-finite force", "singular configuration"])
def test_a_failed_step_is_an_error_not_a_discard_in_the_c_host(failure, fmi, hosts, built_fmus, built_fmus3,
                                                               tmp_path):
    fmu = (built_fmus if fmi == 2 else built_fmus3)["CkcPlant"]
    # F1 = NaN fails the first step; pulling both links in hard lifts the gripper onto the
    # platform line (q -> 0) within 2 s (tests/test_fmu_plant.py)
    forces, n = ({"F1": math.nan}, 3) if failure == "non-finite force" else ({"F1": -300.0, "F2": -300.0}, 200)
    calls, rows, proc = trace(hosts, fmu, tmp_path / "x", fmi, 0.01, n, forces)
    steps = [s for c, s in calls if c == "DoStep"]
    first = next(i for i, s in enumerate(steps) if s != OK)
    assert steps[first] == ERROR and set(steps[first:]) == {ERROR}, steps     # pythonfmu 0.7 alone: Discard
    assert failure != "non-finite force" or first == 0
    assert ("ExitInitializationMode", OK) in calls
    later = calls[[i for i, (c, _) in enumerate(calls) if c == "DoStep"][first] + 1:]
    for call, status in later:
        assert status == {"GetReal": OK, "GetFloat64": OK, "FreeInstance": None}.get(call, ERROR), (call, calls)
    assert ("Terminate", ERROR) in later
    assert all(math.isfinite(r[1]) for r in rows[:first + 1]) and all(math.isnan(r[1]) for r in rows[first + 1:])
    assert proc.returncode == 1


@needs_c_host
@pytest.mark.parametrize("fmi", [2, 3])
def test_a_healthy_run_is_ok_throughout_in_the_c_host(fmi, hosts, built_fmus, built_fmus3, tmp_path):
    """The control: the same sequence without a failure returns fmi2OK / fmi3OK from every call."""
    fmu = (built_fmus if fmi == 2 else built_fmus3)["CkcPlant"]
    calls, rows, proc = trace(hosts, fmu, tmp_path / "x", fmi, 0.01, 3, {"F1": 0.0})
    assert proc.returncode == 0, proc.stderr
    assert [s for c, s in calls if c != "FreeInstance"] == [OK] * (len(calls) - 1)
    assert [c for c, _ in calls].count("DoStep") == 3 and all(math.isfinite(r[1]) for r in rows)


@needs_c_host
@pytest.mark.parametrize("fmi", [2, 3])
def test_an_output_that_cannot_be_computed_is_an_error_in_the_c_host(fmi, hosts, built_fmus, built_fmus3,
                                                                     tmp_path):
    """CartesianPD samples when its force is read: measured lengths whose links cannot meet
    across the pin distance d = 0.737 m fail that read (and so the instance)."""
    fmu = (built_fmus if fmi == 2 else built_fmus3)["CartesianPD"]
    calls, rows, proc = trace(hosts, fmu, tmp_path / "x", fmi, 1e-3, 2, {"l1": 0.3, "l2": 1.1}, gets=("F1",))
    assert "UnreachableError" in proc.stderr, proc.stderr
    gets = [s for c, s in calls if c in ("GetReal", "GetFloat64")]
    assert gets[0] == ERROR and set(gets[1:]) == {OK}, calls      # then allowed: values for debugging
    assert [s for c, s in calls if c == "DoStep"] == [ERROR, ERROR] and ("Terminate", ERROR) in calls
    assert all(math.isnan(r[1]) for r in rows)


# ------------------------------------------------------------------------------------------
# fmpy as host (it raises on a status above fmi2Warning)

def test_fmpy_sees_a_failed_initialization_as_an_error(built_fmus):
    port = free_port()
    with Instance(built_fmus["HardwarePlant"], "plant", initialize=False, port=port, timeout=0.2, retries=0) as p:
        with pytest.raises(FmuFailure) as e:
            p.call("exitInitializationMode")
        assert e.value.status == ERROR and any(f"127.0.0.1:{port}" in m for m in e.value.messages)
        with pytest.raises(FmuFailure) as e:
            p.step(1e-3)
        assert e.value.status == ERROR
        assert math.isnan(p.get("l1")[0])                          # allowed: fmi2OK, NaN


def test_fmpy_sees_a_failed_step_as_an_error_and_a_restored_state_recovers(built_fmus):
    """FMI 2.0: after fmi2Error the simulation may restart from an FMU state taken before it;
    the recovered run is the core integrator's (same arithmetic: exact)."""
    rhs = make_rhs(REPORT, coriolis=True)
    z = advance(rhs, (*REPORT.home, 0.0, 0.0), -5.0, -4.0, 0.01, 1e-3)
    with Instance(built_fmus["CkcPlant"], "plant") as p:
        p.set(F1=-5.0, F2=-4.0)
        p.step(0.01)
        state = p.call("getFMUstate")
        p.set(F1=math.nan)
        with pytest.raises(FmuFailure) as e:
            p.step(0.01, t=0.01)
        assert e.value.status == ERROR and any("force must be finite" in m for m in e.value.messages)
        with pytest.raises(FmuFailure) as e:                       # the error state refuses inputs
            p.set(F2=1.0)
        assert e.value.status == ERROR
        p.call("setFMUstate", state)                               # allowed, and it clears the error
        p.set(F1=-5.0, F2=-4.0)
        p.step(0.01, t=0.01)
        assert tuple(p.get("l1", "l2", "l1_dot", "l2_dot")) == advance(rhs, z, -5.0, -4.0, 0.01, 1e-3)
        p.call("freeFMUstate", state)


def test_fmpy_reset_after_an_error_gives_a_working_instance(built_fmus):
    """fmi2Reset (allowed in the error state) builds a new Python instance: it is healthy again."""
    with Instance(built_fmus["CkcPlant"], "plant") as p:
        p.set(F1=math.nan)
        with pytest.raises(FmuFailure):
            p.step(0.01)
        p.call("reset")
        p.call("setupExperiment", startTime=0.0)
        p.call("enterInitializationMode")
        p.call("exitInitializationMode")
        p.set(F1=0.0)
        p.step(0.01, t=0.0)
        assert math.isfinite(p.get("l1")[0])
        p.set(F1=math.nan)                                         # and its errors are still seen
        with pytest.raises(FmuFailure) as e:
            p.step(0.01, t=0.01)
        assert e.value.status == ERROR


def test_fmpy_fmi3_sees_a_failed_initialization_as_an_error(built_fmus3, tmp_path):
    from fmpy import extract as fmpy_extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi3 import FMU3Slave

    fmu = built_fmus3["HardwarePlant"]
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU3Slave(guid=md.guid, unzipDirectory=fmpy_extract(str(fmu), str(tmp_path / "x")),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="plant")
    s.instantiate()
    try:
        s.setInt32([vr["port"], vr["retries"]], [free_port(), 0])
        s.setFloat64([vr["timeout"]], [0.2])
        s.enterInitializationMode()
        with pytest.raises(FMICallException) as e:
            s.exitInitializationMode()
        assert e.value.status == ERROR
        with pytest.raises(FMICallException) as e:
            s.doStep(0.0, 1e-3)
        assert e.value.status == ERROR
        assert math.isnan(s.getFloat64([vr["l1"]])[0])
    finally:
        s.freeInstance()


# ------------------------------------------------------------------------------------------
# ckc-fmu run: the same one line, exit 1, what was recorded written, nothing more

@pytest.mark.parametrize("fmi", ["2", "3"])
def test_run_without_a_server_reports_the_fmu_message_in_one_line(fmi, tmp_path):
    port = free_port()
    r = run_cli("run", str(SC / "line_hardware.toml"), "--fmi", fmi, "--set", f"plant.port={port}",
                "--set", "plant.timeout=0.2", "--set", "plant.retries=0", "--out", str(tmp_path), "--no-plots",
                "--quiet", timeout=180)
    assert r.returncode == 1, r.stderr
    lines = r.stderr.strip().splitlines()
    assert lines[-1].startswith("ckc-fmu run: run failed: plant: FMU error at initialization: plant: "
                                "initialization failed: LinkRefused: no robot server at 127.0.0.1:"), lines[-1]
    assert r.stderr.count("] Error:") == 1 and "Warning" not in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert (tmp_path / "results.csv").read_text().count("\n") == 1   # the header: nothing was recorded


def test_run_with_a_failing_step_reports_the_error_status(tmp_path):
    r = run_cli("run", str(SC / "line.toml"), "--stop", "3", "--set", "plant.min_depth=0.755",
                "--set", "path.direction=-1", "--out", str(tmp_path), "--no-plots", "--quiet", timeout=180)
    assert r.returncode == 1, r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert " returned Error: plant: step from t=" in last and "near-singular" in last, last
    assert r.stderr.count("] Error:") == 1 and "Warning" not in r.stderr, r.stderr
