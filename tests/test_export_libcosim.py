"""An independent engine reproduces our runs: libcosim (libcosimpy, the Open Simulation
Platform's C++ co-simulation library) loads the exported SSP and runs the line scenario.

libcosim's fixed-step algorithm steps every component from t_k to t_k+1, then moves every
output to the connected inputs: the Jacobi scheme, one communication step of delay on every
connection. Its initialization iterates output -> input transfers in Initialization Mode and
transfers once more after fmi2ExitInitializationMode. So it is compared with
``--algorithm jacobi``; Gauss-Seidel (no delay on the controller's feedthrough path) differs
from it measurably, which the test also checks so the comparison is known to be sensitive.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ckc_fmu.cosim import scenario as scen
from ckc_fmu.export.ssp import write
from ckc_fmu.cosim.master import simulate

libcosim = pytest.importorskip("libcosimpy.CosimExecution", reason="libcosimpy (test extra) is not installed")

LINE = Path(__file__).resolve().parents[1] / "scenarios" / "line.toml"
# values away from the FMUs' defaults: a tool that ignored the parameter sets would disagree
SETS = ("controller.kp1=2200", "controller.kd2=25", "path.approach_time=1.5")


def _libcosim_run(archive: Path, steps: int) -> np.ndarray:
    """plant x, y, l1, l2 after each of `steps` libcosim steps (rows at t = h, 2h, ...)."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_ssp_file(str(archive))
    assert ex.num_slaves() == 3
    obs = CosimObserver.create_last_value()
    assert ex.add_observer(obs)
    plant = ex.slave_index_from_instance_name("plant")
    vr = {v.name.decode(): v.reference for v in ex.slave_variables(plant)}
    refs = [vr[n] for n in ("x", "y", "l1", "l2")]
    rows = np.empty((steps, 4))
    for k in range(steps):
        assert ex.step(1), f"libcosim step {k} failed"
        rows[k] = obs.last_real_values(plant, refs)
    return rows


def test_libcosim_runs_the_exported_line_ssp_like_the_jacobi_master(built_fmus, tmp_path):
    sc = scen.load(LINE, scen.Overrides(algorithm="jacobi", sets=scen.Overrides.parse_sets(SETS)),
                   resolve_model=lambda name, where: built_fmus[name])
    archive = write.export_ssp(sc, tmp_path / "line.ssp")
    n = sc.experiment.steps
    theirs = _libcosim_run(archive, n)

    ours = simulate(sc)
    assert ours.completed
    cols = ["plant.x", "plant.y", "plant.l1", "plant.l2"]
    mine = np.column_stack([ours[c] for c in cols])[1:]          # t = h .. stop
    assert mine.shape == theirs.shape
    gap = np.hypot(*(theirs[:, :2] - mine[:, :2]).T)
    assert gap.max() < 1e-5                                       # target: 0.01 mm over the line
    assert np.abs(theirs[:, 2:] - mine[:, 2:]).max() < 1e-5
    # the gripper travelled the line (about 10 cm), so the agreement is not of resting states
    assert np.hypot(np.ptp(mine[:, 0]), np.ptp(mine[:, 1])) > 0.05

    # Gauss-Seidel (zero delay on the controller's feedthrough) is measurably different
    gs = simulate(scen.with_experiment(sc, algorithm="gauss-seidel"))
    gs_gap = np.hypot(theirs[:, 0] - gs["plant.x"][1:], theirs[:, 1] - gs["plant.y"][1:])
    assert gs_gap.max() > 1e-5 > gap.max()
