"""The whole controlled robot as one FMU (fmpy's container FMU of the scenario's three FMUs),
checked against the master's runs: in a Python host (fmpy) for both algorithms, with a
parameter changed through the container, and in the plain C host (a tool that takes one
FMU and is not a Python process)."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from ckc_fmu.export import nativehost
from ckc_fmu.cosim import scenario as scen
from ckc_fmu.export.container import export_container
from ckc_fmu.cosim.master import simulate

from export_helpers import compile_host, extract, rows, run_host, scenario_with_built_fmus

LINE = Path(__file__).resolve().parents[1] / "scenarios" / "line.toml"
STOP = 0.5
OUT = ["plant.x", "plant.y", "plant.l1", "plant.l2", "controller.F1", "controller.F2"]


def _scenario(built_fmus, **kw):
    return scen.load(LINE, scen.Overrides(stop=STOP, **kw), resolve_model=lambda name, where: built_fmus[name])


def _fmpy_run(fmu: Path, h: float, start_values=None) -> np.ndarray:
    from fmpy import simulate_fmu

    r = simulate_fmu(str(fmu), stop_time=STOP, output_interval=h, output=OUT, start_values=start_values or {})
    return np.column_stack([r["time"]] + [r[n] for n in OUT])


def _master(sc) -> np.ndarray:
    res = simulate(sc)
    assert res.completed
    return np.column_stack([res.time] + [res[n] for n in OUT])


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_container_fmu_in_fmpy_reproduces_the_master(built_fmus, tmp_path, algorithm):
    sc = _scenario(built_fmus, algorithm=algorithm)
    fmu = export_container(sc, tmp_path / "robot.fmu")
    got, want = _fmpy_run(fmu, sc.experiment.step), _master(sc)
    assert got.shape == want.shape
    assert np.abs(got[:, 0] - want[:, 0]).max() < 1e-12
    assert np.hypot(got[:, 1] - want[:, 1], got[:, 2] - want[:, 2]).max() <= 1e-12
    assert np.abs(got[:, 5:] - want[:, 5:]).max() <= 1e-9      # forces [N]
    assert np.ptp(want[:, 5]) > 1.0                             # the controller did act


def test_container_parameters_reach_the_nested_fmus(built_fmus, tmp_path):
    sc = _scenario(built_fmus)
    fmu = export_container(sc, tmp_path / "robot.fmu")
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    start = {v.name: v.start for v in md.modelVariables}
    for c in sc.components:                                      # the scenario's values as start values
        for name, value in c.parameters:
            text = ("true" if value else "false") if isinstance(value, bool) else \
                repr(value) if isinstance(value, float) else str(value)
            assert start[f"{c.name}.{name}"] == text, (c.name, name)
    got = _fmpy_run(fmu, sc.experiment.step, {"controller.kp1": 1800.0, "path.speed": 0.03})
    want = _master(_scenario(built_fmus, sets=scen.Overrides.parse_sets(["controller.kp1=1800", "path.speed=0.03"])))
    assert np.hypot(got[:, 1] - want[:, 1], got[:, 2] - want[:, 2]).max() <= 1e-12
    default = _master(sc)
    assert np.hypot(default[:, 1] - want[:, 1], default[:, 2] - want[:, 2]).max() > 1e-6  # it mattered


@pytest.mark.skipif(not sys.platform.startswith("linux") or nativehost.find_compiler() is None,
                    reason="needs Linux and a C compiler for the C importer")
@pytest.mark.skipif(bool(nativehost.discover_python().problems()), reason="no shared libpython / headers")
def test_cli_export_fmu_runs_the_closed_loop_in_the_c_host(cli, built_fmus, tmp_path):
    toml = scenario_with_built_fmus(LINE, built_fmus, tmp_path)
    p = cli("export-fmu", str(toml), "-o", str(tmp_path / "robot.fmu"), "--stop", str(STOP))
    assert p.returncode == 0, p.stderr
    host = compile_host(nativehost.find_compiler(), tmp_path / "fmi2_host")
    unzipped, md = extract(tmp_path / "robot.fmu", tmp_path / "robot")
    sc = _scenario(built_fmus)
    n = sc.experiment.steps
    proc = run_host(host, unzipped, md, "container_fmu.so", sc.experiment.step, n, {}, OUT[:2], "robot")
    assert proc.returncode == 0, proc.stderr
    got = np.array(rows(proc.stdout))
    want = _master(sc)
    assert got.shape == (n + 1, 3)
    assert np.hypot(got[:, 1] - want[:, 1], got[:, 2] - want[:, 2]).max() <= 1e-12


def test_cli_export_fmu_rejects_a_wrong_suffix(cli, tmp_path):
    p = cli("export-fmu", str(LINE), "-o", str(tmp_path / "robot.zip"))
    assert p.returncode == 2 and "expected a file name ending in .fmu" in p.stderr


def test_cli_export_fmu_passes_ckc_fmu_validate(cli, built_fmus, tmp_path):
    """Our own checks, not only fmpy's: a unit on every Real (time's is s, defined in
    UnitDefinitions) and a model version (issue 23: both were missing)."""
    from fmpy import read_model_description

    toml = scenario_with_built_fmus(LINE, built_fmus, tmp_path)
    p = cli("export-fmu", str(toml), "-o", str(tmp_path / "out" / "robot.fmu"), "--stop", str(STOP))
    assert p.returncode == 0, p.stderr
    v = cli("validate", str(tmp_path / "out"))
    assert v.returncode == 0, v.stdout + v.stderr
    assert "robot.fmu: ok" in v.stdout and "1 FMU(s) valid" in v.stdout
    md = read_model_description(str(tmp_path / "out" / "robot.fmu"))
    time = next(x for x in md.modelVariables if x.name == "time")
    assert time.causality == "independent" and time.unit == "s"
    assert "s" in {u.name for u in md.unitDefinitions}
    from ckc_fmu import __version__
    assert md.version == __version__
