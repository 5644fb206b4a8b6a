"""The FMUs are self-contained: they load and simulate in a fresh virtual environment that has
only fmpy and numpy (no scipy, not this project), and in this process they use their own
vendored core, never the installed ckc_fmu.
"""
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from ckc_fmu.core import dynamics, integrator
from ckc_fmu.core.control import pd_force
from ckc_fmu.core.kinematics import forward
from ckc_fmu.core.params import REPORT as P
from ckc_fmu.core.paths import PathSpec, Trajectory
from fmu_driver import Instance

SCRIPT = textwrap.dedent("""
    import json, sys
    from fmpy import simulate_fmu
    out = {}
    for mod in ("ckc_fmu", "scipy"):
        try:
            __import__(mod)
            out[mod] = "importable"
        except ImportError:
            out[mod] = "absent"
    plant, path, ctrl = sys.argv[1:4]
    r = simulate_fmu(plant, stop_time=0.1, step_size=0.01, output_interval=0.01,
                     start_values={"F1": -5.0, "F2": -4.0, "coriolis": True}, output=["l1", "l2", "x", "y"])
    out["plant"] = [list(map(float, r[-1]))]
    r = simulate_fmu(path, stop_time=3.0, step_size=0.01, output_interval=0.01,
                     start_values={"kind": "sinusoid"}, output=["x_d", "y_d", "vx_d", "vy_d"])
    out["path"] = [list(map(float, r[-1]))]
    r = simulate_fmu(ctrl, stop_time=0.01, step_size=0.001, output_interval=0.001,
                     start_values={"x_d": 0.35}, output=["F1", "F2"])
    out["ctrl"] = [list(map(float, r[0]))]
    print(json.dumps(out))
""")


def test_fmus_simulate_in_a_fresh_environment(built_fmus, fresh_python, tmp_path):
    script = tmp_path / "run.py"
    script.write_text(SCRIPT)
    r = subprocess.run([str(fresh_python), str(script), str(built_fmus["CkcPlant"]),
                        str(built_fmus["PathGenerator"]), str(built_fmus["CartesianPD"])],
                       capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["ckc_fmu"] == "absent" and out["scipy"] == "absent"
    # plant: 10 steps of 10 ms under constant force, against this process's core
    rhs = dynamics.make_rhs(P, True)
    z = (*P.home, 0.0, 0.0)
    for _ in range(10):
        z = integrator.advance(rhs, z, -5.0, -4.0, 0.01, 1e-3)
    t_end, l1, l2, x, y = out["plant"][0]
    assert t_end == pytest.approx(0.1)
    assert abs(l1 - z[0]) < 1e-12 and abs(l2 - z[1]) < 1e-12
    # path: the sinusoid at t = 3 s
    t_end, *xv = out["path"][0]
    want = Trajectory(PathSpec.of("sinusoid"), P).evaluate(t_end)
    assert max(abs(a - b) for a, b in zip(xv, want)) < 1e-12
    # controller: a 6 mm x error at home, first sample (zero velocity estimate): the core law's force
    t0, f1, f2 = out["ctrl"][0]
    x0, y0 = forward(*P.home, P)
    want = pd_force(P, (2400.0, 2600.0, 20.0, 20.0), 0.35, y0, 0.0, 0.0, x0, y0, 0.0, 0.0, *P.home)
    assert t0 == 0.0 and abs(f1) > 1.0
    assert [f1, f2] == pytest.approx(list(want), rel=1e-9, abs=1e-12)


def test_fmu_uses_its_vendored_core_not_the_installed_package(built_fmus):
    import ckc_fmu

    installed = Path(ckc_fmu.__file__).resolve().parent
    with Instance(built_fmus["CkcPlant"]) as p:
        p.step(0.01)
        core = {name: m for name, m in sys.modules.items() if name.startswith("ckc_core_")}
        assert any(name.endswith(".dynamics") for name in core), "no vendored core module was imported"
        for name, m in core.items():
            f = Path(m.__file__).resolve()
            # <extracted FMU>/resources/ckc_core_<hash>/[<subpackage>/]<module>.py, never the installed package
            assert installed not in f.parents, name
            top = next(a for a in f.parents if a.name == name.split(".")[0])
            assert top.parent.name == "resources", f
