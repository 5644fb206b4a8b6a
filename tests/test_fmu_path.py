"""PathGenerator FMU through fmpy: outputs equal the core Trajectory's and lie on the printed curves.

The path maths are tested in test_paths.py; here the FMU's outputs are compared with
``Trajectory.evaluate`` (the adapter must add nothing) and, independently, with the
report's printed equations evaluated in their printed units.
"""
import math

import numpy as np
import pytest

from ckc_fmu.core.kinematics import forward
from ckc_fmu.core.params import REPORT as P
from ckc_fmu.core.paths import PathSpec, Trajectory
from fmu_driver import FmuFailure, Instance

V = 0.017
HOME = forward(P.home_l1, P.home_l2, P)
CM, INCH = 0.01, 0.0254


def on_printed_curve(kind, x, y):
    """Residual [m] of (x, y) [m] against the printed equation in its default printed units."""
    if kind == "line":     # y = -x - 42 (cm)
        return abs(x / CM + y / CM + 42.0) / math.sqrt(2.0) * CM
    if kind == "sinusoid":  # y = 2.5 sin(2x - 50) - 82.5 (cm, rad): the vertical residual, an upper
        # bound of the geometric distance (dividing by sqrt(1 + max slope^2) would give a lower bound)
        return abs(y / CM - (2.5 * math.sin(2.0 * x / CM - 50.0) - 82.5)) * CM
    # circle (x - 13.5)^2 + (y + 33)^2 = 14 (in)
    return abs(math.hypot(x / INCH - 13.5, y / INCH + 33.0) - math.sqrt(14.0)) * INCH


def run_path(fmu, h, n, **params):
    rows = []
    with Instance(fmu, **params) as g:
        rows.append(g.get("x_d", "y_d", "vx_d", "vy_d"))
        for k in range(n):
            g.step(h, t=k * h)
            rows.append(g.get("x_d", "y_d", "vx_d", "vy_d"))
        assert not g.errors()
    return np.array(rows)


@pytest.mark.parametrize("params", [
    {"kind": "line"},
    {"kind": "sinusoid", "direction": -1, "length": 0.05},
    {"kind": "circle", "laps": 0.25, "approach_time": 3.0},
    {"kind": "sinusoid", "sinusoid_angle_unit": "deg", "length": 0.05},
])
def test_outputs_equal_core_trajectory(built_fmus, params):
    h, n = 0.05, 200
    out = run_path(built_fmus["PathGenerator"], h, n, **params)
    traj = Trajectory(PathSpec.of(**params), P)
    # the FMU's time after doStep(t, h) is t + h (the master's t = k h)
    want = np.array([traj.evaluate(0.0)] + [traj.evaluate(k * h + h) for k in range(n)])
    assert np.array_equal(out, want)


@pytest.mark.parametrize("kind, extra", [("line", {}), ("sinusoid", {}), ("circle", {"laps": 0.3})])
def test_speed_on_curve_and_hand_over(built_fmus, kind, extra):
    T = 2.0
    h = 0.01
    traj = Trajectory(PathSpec.of(kind, **extra), P)
    n = int(traj.t_end / h) - 1
    out = run_path(built_fmus["PathGenerator"], h, n, kind=kind, approach_time=T, **extra)
    t = h * np.arange(n + 1)
    after = t > T + 1e-9
    speed = np.hypot(out[after, 2], out[after, 3])
    assert np.max(np.abs(speed / V - 1.0)) < 1e-3
    assert max(on_printed_curve(kind, x, y) for x, y in out[after, :2]) < 1e-9
    # starts at rest at home
    assert np.allclose(out[0], [HOME[0], HOME[1], 0.0, 0.0], rtol=0, atol=1e-15)
    # hand-over at t = T: continuous position and velocity
    k = int(round(T / h))
    step_p = np.hypot(*(out[k + 1, :2] - out[k, :2]))
    assert step_p < 1.01 * V * h
    assert np.max(np.abs(out[k + 1, 2:] - out[k, 2:])) < 0.05 * V
    assert np.max(np.abs(out[k, 2:] - out[k - 1, 2:])) < 0.05 * V


def test_line_starts_at_home(built_fmus):
    """The line's path start is the foot of the perpendicular from home: 0.23 mm away."""
    with Instance(built_fmus["PathGenerator"], kind="line", approach_time=0.0) as g:
        x, y, vx, vy = g.get("x_d", "y_d", "vx_d", "vy_d")
        assert math.hypot(x - HOME[0], y - HOME[1]) < 0.3e-3
        assert on_printed_curve("line", x, y) < 1e-12
        assert math.hypot(vx, vy) == pytest.approx(V, rel=1e-12)


def test_start_time_offsets_the_trajectory(built_fmus):
    traj = Trajectory(PathSpec.of("circle"), P)
    with Instance(built_fmus["PathGenerator"], start_time=10.0, kind="circle") as g:
        g.step(1.5, t=10.0)
        assert g.get("x_d", "y_d", "vx_d", "vy_d") == list(traj.evaluate(1.5))


@pytest.mark.parametrize("params, text", [
    ({"kind": "spiral"}, "PathSpec.kind must be one of line, sinusoid, circle; got 'spiral'"),
    ({"circle_unit": "furlong", "kind": "circle"}, "unknown length unit 'furlong'"),
    ({"speed": 0.0}, "PathSpec.speed must be positive"),
    ({"direction": 0}, "PathSpec.direction must be +1 or -1"),
    ({"m1": 0.0}, "m1 must be positive"),
])
def test_invalid_parameters_are_fmi_errors(built_fmus, params, text):
    with Instance(built_fmus["PathGenerator"], initialize=False, **params) as g:
        with pytest.raises(FmuFailure) as init:
            g.call("exitInitializationMode")
        assert init.value.status == 3  # fmi2Error
        assert math.isnan(g.get("x_d")[0])
        with pytest.raises(FmuFailure) as e:
            g.step(0.01)
        msg = " ".join(e.value.messages)
        assert e.value.status == 3 and "invalid parameter" in msg and text in msg, msg
