"""A second independent engine runs the exported SSP: Ecos (``ecospy``, a C++ co-simulation
engine with its own SSP reader), through its Python API and through its ``ecos`` command line.

Ecos gathers the parameter sets of all components by their ``ssv:ParameterSet`` name and
applies ONE named set at initialization (none without a name). The export names every
component's set ``scenario`` (``schema.PARAMETER_SET``), so that one name applies every value.
The line runs with values away from the FMUs' defaults, so a set that Ecos ignored would
show (4.4 mm). Ecos's fixed-step algorithm steps every component, then transfers every
connection (Jacobi, like libcosim), so it is compared with ``--algorithm jacobi``.

Ecos's library needs oneTBB's ``libtbb.so.12`` (the ``tbb`` wheel puts it into the
environment's ``lib/``) on ``LD_LIBRARY_PATH`` before the process starts, so Ecos runs in a
subprocess with that variable set.
"""
from __future__ import annotations

import csv
import importlib.util
import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ckc_fmu.cosim import scenario as scen
from ckc_fmu.cosim.master import simulate
from ckc_fmu.export.ssp import schema, write

SPEC = importlib.util.find_spec("ecospy")
pytestmark = pytest.mark.skipif(SPEC is None, reason="ecospy (test extra) is not installed")

ROOT = Path(__file__).resolve().parents[1]
LINE = ROOT / "scenarios" / "line.toml"
# values away from the FMUs' defaults, on two components: a set that Ecos ignored would show
SETS = ("controller.kp1=2200", "controller.kd2=25", "path.approach_time=1.5")
#: [m] measured 9.3e-15 m over the 8 s line; an ignored set is 4.4 mm off
TOLERANCE = 1e-10

# Runs the archive in Ecos: argv = archive, parameter set ('' for none), steps, output .npy;
# saves plant x, y, l1, l2 after each step (rows at t = h, 2h, ...).
RUNNER = """
import sys
import numpy as np
from ecospy import EcosLib, EcosSimulation

archive, pset, steps, out = sys.argv[1], sys.argv[2] or None, int(sys.argv[3]), sys.argv[4]
EcosLib.set_log_level("warn")
sim = EcosSimulation(step_size=float(sys.argv[5]), ssp_path=archive)
sim.init(parameter_set=pset)
rows = []
for _ in range(steps):
    sim.step()
    rows.append([sim.get_real("plant::" + n) for n in ("x", "y", "l1", "l2")])
sim.terminate()
np.save(out, np.array(rows))
"""


def tbb_lib() -> Path:
    """The folder holding libtbb.so.12 (the tbb wheel installs it into <prefix>/lib)."""
    import site

    for base in (sys.prefix, site.getuserbase()):
        if (Path(base) / "lib" / "libtbb.so.12").is_file():
            return Path(base) / "lib"
    raise AssertionError(f"libtbb.so.12 is in neither {sys.prefix}/lib nor {site.getuserbase()}/lib: "
                         f"install the 'tbb' package (test extra)")


def ecos_env() -> dict:
    old = os.environ.get("LD_LIBRARY_PATH")
    return {**os.environ, "LD_LIBRARY_PATH": str(tbb_lib()) + (os.pathsep + old if old else "")}


def ecos_run(archive: Path, parameter_set: str, steps: int, step: float, tmp: Path) -> np.ndarray:
    script, out = tmp / "ecos_runner.py", tmp / f"ecos_{parameter_set or 'none'}.npy"
    script.write_text(RUNNER)
    r = subprocess.run([sys.executable, str(script), str(archive), parameter_set, str(steps), str(out), repr(step)],
                       capture_output=True, text=True, env=ecos_env(), timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    return np.load(out)


@pytest.fixture(scope="module")
def line(built_fmus):
    """The line with non-default values, Jacobi (Ecos's scheme), and our master's run of it."""
    sc = scen.load(LINE, scen.Overrides(algorithm="jacobi", sets=scen.Overrides.parse_sets(SETS)),
                   resolve_model=lambda name, where: built_fmus[name])
    ours = simulate(sc)
    assert ours.completed
    return sc, ours


@pytest.fixture(scope="module")
def archive(line, tmp_path_factory):
    return write.export_ssp(line[0], tmp_path_factory.mktemp("ecos") / "line.ssp")


def _gripper_gap(theirs_xy: np.ndarray, ours) -> np.ndarray:
    mine = np.column_stack([ours["plant.x"], ours["plant.y"]])[1:]          # t = h .. stop
    assert mine.shape == theirs_xy.shape
    return np.hypot(*(theirs_xy - mine).T)


def test_ecos_applies_the_one_named_set_and_runs_like_the_jacobi_master(line, archive, tmp_path):
    sc, ours = line
    n, h = sc.experiment.steps, sc.experiment.step
    theirs = ecos_run(archive, schema.PARAMETER_SET, n, h, tmp_path)
    assert theirs.shape == (n, 4)
    gap = _gripper_gap(theirs[:, :2], ours)
    assert gap.max() < TOLERANCE, gap.max()
    mine = np.column_stack([ours["plant.l1"], ours["plant.l2"]])[1:]
    assert np.abs(theirs[:, 2:] - mine).max() < TOLERANCE
    # the gripper travelled the line (about 10 cm), so the agreement is not of resting states
    assert np.hypot(np.ptp(theirs[:, 0]), np.ptp(theirs[:, 1])) > 0.05

    # without a set name Ecos applies no parameter: the FMUs' defaults, millimetres away
    bare = ecos_run(archive, "", n, h, tmp_path)
    assert _gripper_gap(bare[:, :2], ours).max() > 1e-3
    # Gauss-Seidel (no delay on the controller's feedthrough) is measurably different
    gs = simulate(scen.with_experiment(sc, algorithm="gauss-seidel"))
    assert _gripper_gap(theirs[:, :2], gs).max() > 1e-5 > TOLERANCE


def test_the_documented_ecos_command_line(line, archive, tmp_path):
    sc, ours = line
    args = f"simulate --path line.ssp --stepSize {sc.experiment.step!r} --stopTime {sc.experiment.stop:g} " \
           f"--parameterSet {schema.PARAMETER_SET}"
    assert args == "simulate --path line.ssp --stepSize 0.001 --stopTime 8 --parameterSet scenario"
    assert f'"$ECOS" {args}' in (ROOT / "docs" / "export.md").read_text()   # the command the docs give
    # the wheel installs the executable without its execute bit: run a copy that has it
    ecos = tmp_path / "ecos"
    shutil.copyfile(Path(SPEC.submodule_search_locations[0]) / "binaries" / "ecos", ecos)
    ecos.chmod(ecos.stat().st_mode | stat.S_IXUSR)
    shutil.copyfile(archive, tmp_path / "line.ssp")
    r = subprocess.run([str(ecos), *args.split()], cwd=tmp_path, capture_output=True, text=True,
                       env=ecos_env(), timeout=600)
    assert r.returncode == 0, (r.stdout + r.stderr)[-2000:]
    with open(tmp_path / "line.csv", newline="") as f:
        rows = list(csv.reader(f, skipinitialspace=True))
    names = ("time", "plant::x[REAL]", "plant::y[REAL]", "controller::kp1[REAL]", "path::kind[STR]")
    idx = [rows[0].index(n) for n in names]
    # one row per step from t = 0, the last at stop - h (Ecos writes no row after its last step)
    t = np.array([float(row[idx[0]]) for row in rows[1:]])
    assert np.array_equal(t, np.round(np.arange(sc.experiment.steps) * sc.experiment.step, 9))
    assert (rows[-1][idx[3]], rows[-1][idx[4]]) == ("2200.000000", "line")  # the set's value, not the default
    xy = np.array([[float(row[i]) for i in idx[1:3]] for row in rows[2:]])   # t = h .. stop - h
    mine = np.column_stack([ours["plant.x"], ours["plant.y"]])[1:len(rows) - 1]
    # the CSV prints 6 decimals: each coordinate within half a micrometre of ours
    assert np.abs(xy - mine).max() <= 5e-7 + 1e-12
