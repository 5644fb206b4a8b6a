"""Trajectory generator against the printed path equations, scipy quadrature and finite differences.

References are independent of ckc_fmu.core.paths: the curves are re-evaluated here from the
report's printed equations in their printed units (cm / in), arc lengths come from
scipy.integrate.quad, velocities and accelerations from finite differences of positions.
"""
import ast
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import minimize_scalar

from ckc_fmu.core import kinematics
from ckc_fmu.core.errors import ConfigurationError, ParameterError, StrokeLimitError
from ckc_fmu.core.params import REPORT as P
from ckc_fmu.core.interfaces import PATH_GENERATOR
from ckc_fmu.core.params import NAMES
from ckc_fmu.core.paths import KINDS, PathSpec, Trajectory, parameter_names
from ckc_fmu.core.paths.spec import _CURVES

V = 0.017                                   # the report's 1.7 cm/s
_SHARED = {"speed", "direction", "start_x", "start_y", "approach_time"}
HOME = kinematics.forward(P.home_l1, P.home_l2, P)
DEG = math.pi / 180.0


# --- the printed equations, evaluated in their printed units (independent of paths.py)

def line_residual(x, y):
    """distance [m] from the printed line y = -x - 42 (cm)."""
    xc, yc = x * 100.0, y * 100.0
    return abs(xc + yc + 42.0) / math.sqrt(2.0) / 100.0


def sinusoid_y(x, angle="rad"):
    """y [m] of the printed y = 2.5 sin(2x - 50) - 82.5 (cm), argument in rad or deg."""
    arg = 2.0 * x * 100.0 - 50.0
    if angle == "deg":
        arg *= DEG
    return (2.5 * math.sin(arg) - 82.5) / 100.0


def circle_residual(x, y, unit="in"):
    """|distance from the centre - radius| [m] for the printed (x - 13.5)^2 + (y + 33)^2 = 14."""
    f = 0.0254 if unit == "in" else 0.01
    return abs(math.hypot(x / f - 13.5, y / f + 33.0) - math.sqrt(14.0)) * f


def on_curve_residual(kind, x, y, spec):
    if kind == "line":
        return line_residual(x, y)
    if kind == "sinusoid":
        # vertical residual bounds the geometric distance from above
        return abs(y - sinusoid_y(x, spec.curve.sinusoid_angle_unit))
    return circle_residual(x, y, spec.curve.circle_unit)


SPECS = [
    PathSpec.of("line"),
    PathSpec.of("line", direction=-1),
    PathSpec.of("sinusoid"),
    PathSpec.of("sinusoid", direction=-1),
    PathSpec.of("sinusoid", sinusoid_angle_unit="deg"),
    PathSpec.of("circle"),
    PathSpec.of("circle", direction=-1, laps=0.5),
]
IDS = ["line", "line-rev", "sinusoid", "sinusoid-rev", "sinusoid-deg", "circle", "circle-cw-half"]


@pytest.fixture(scope="module", params=range(len(SPECS)), ids=IDS)
def case(request):
    spec = SPECS[request.param]
    return spec, Trajectory(spec, P)


def pos(tr, t):
    return np.array(tr.evaluate(t)[:2])


# --- constant speed and on-curve

def test_speed_after_approach_by_finite_differences(case):
    spec, tr = case
    h = 1e-3   # the 1 ms communication step
    ts = np.linspace(tr.t_approach + h, tr.t_end - h, 400)
    speeds = np.array([np.linalg.norm(pos(tr, t + h) - pos(tr, t - h)) / (2 * h) for t in ts])
    assert np.max(np.abs(speeds / V - 1.0)) < 1e-3
    # tighter with a shorter chord: a chord is shorter than its arc by (kappa ds)^2 / 24,
    # < 5e-7 relative for ds = 3.4 um even at the sinusoid's 1 mm radius peaks
    h = 1e-4
    speeds = np.array([np.linalg.norm(pos(tr, t + h) - pos(tr, t - h)) / (2 * h) for t in ts])
    assert np.max(np.abs(speeds / V - 1.0)) < 1e-6


def test_output_points_after_approach_lie_on_the_printed_curve(case):
    spec, tr = case
    for t in np.linspace(tr.t_approach, tr.t_end + 1.0, 997):
        x, y = tr.evaluate(t)[:2]
        assert on_curve_residual(spec.kind, x, y, spec) < 1e-9


def test_velocity_output_matches_position_differences(case):
    spec, tr = case
    h = 1e-5
    for t in np.linspace(0.0 + h, tr.t_end - h, 301):
        fd = (pos(tr, t + h) - pos(tr, t - h)) / (2 * h)
        np.testing.assert_allclose(tr.evaluate(t)[2:], fd, atol=2e-7)


def test_sinusoid_arc_length_against_quadrature():
    for angle in ("rad", "deg"):
        tr = Trajectory(PathSpec.of("sinusoid", sinusoid_angle_unit=angle, length=0.2), P)
        x0 = tr.point_at(0.0)[0]
        k = 2.0 if angle == "rad" else 2.0 * DEG
        for s in np.linspace(0.0, 0.2, 23):
            x = tr.point_at(s)[0]
            # arc length in cm of y = 2.5 sin(k x - c) - 82.5 (x, y in cm)
            sc, _ = quad(lambda xc: math.sqrt(1.0 + (2.5 * k * math.cos(k * xc - 50.0 * k / 2.0)) ** 2),
                         x0 * 100.0, x * 100.0, epsabs=1e-13, epsrel=1e-13, limit=200)
            assert sc / 100.0 == pytest.approx(s, abs=1e-13)


def test_sinusoid_speed_from_quadrature():
    tr = Trajectory(PathSpec.of("sinusoid"), P)
    dt = 0.05
    for t in np.linspace(tr.t_approach, tr.t_end - dt, 40):
        xa, xb = tr.evaluate(t)[0] * 100.0, tr.evaluate(t + dt)[0] * 100.0
        sc, _ = quad(lambda xc: math.sqrt(1.0 + (5.0 * math.cos(2.0 * xc - 50.0)) ** 2), xa, xb,
                     epsabs=1e-14, epsrel=1e-14)
        assert (sc / 100.0) / dt == pytest.approx(V, rel=1e-9)


# --- approach: starts at rest, continuous position, velocity and acceleration

def test_approach_starts_at_rest_at_the_start_point(case):
    spec, tr = case
    assert tr.evaluate(0.0) == pytest.approx((HOME[0], HOME[1], 0.0, 0.0), abs=1e-15)
    assert tr.evaluate(-1.0) == pytest.approx((HOME[0], HOME[1], 0.0, 0.0), abs=1e-15)
    h = 1e-3
    # zero acceleration at t = 0: the one-sided second difference is O(h) (jerk-limited)
    acc0 = (pos(tr, 2 * h) - 2 * pos(tr, h) + pos(tr, 0.0)) / h ** 2
    assert np.linalg.norm(acc0) < 0.1
    acc_mid = (pos(tr, 1.0 + h) - 2 * pos(tr, 1.0) + pos(tr, 1.0 - h)) / h ** 2
    assert np.linalg.norm(acc0) < 0.05 * max(np.linalg.norm(acc_mid), 1e-6) + 2e-3


def test_handover_continuous_in_position_velocity_and_acceleration(case):
    spec, tr = case
    T = tr.t_approach
    h = 2e-4
    p = {k: pos(tr, T + k * h) for k in range(-3, 4)}
    # position: both sides extrapolate to the same point
    assert np.linalg.norm(tr.evaluate(T)[:2] - (2 * p[-1] - p[-2])) < 1e-9
    # velocity: one-sided second-order differences from each side agree and equal the path velocity
    v_left = (3 * p[0] - 4 * p[-1] + p[-2]) / (2 * h)
    v_right = (-3 * p[0] + 4 * p[1] - p[2]) / (2 * h)
    np.testing.assert_allclose(v_left, v_right, atol=1e-7)
    assert np.linalg.norm(v_right) == pytest.approx(V, rel=1e-5)
    np.testing.assert_allclose(tr.evaluate(T - 1e-12)[2:], tr.evaluate(T)[2:], atol=1e-12)
    # acceleration: second-order one-sided second differences from each side agree with the
    # path's own acceleration v^2 kappa N, computed from the printed equation
    a_left = (2 * p[0] - 5 * p[-1] + 4 * p[-2] - p[-3]) / h ** 2
    a_right = (2 * p[0] - 5 * p[1] + 4 * p[2] - p[3]) / h ** 2
    a_ref = path_acceleration(spec, *tr.evaluate(T)[:2])
    np.testing.assert_allclose(a_left, a_ref, atol=1e-6)
    np.testing.assert_allclose(a_right, a_ref, atol=1e-6)
    np.testing.assert_allclose(tr.acceleration(T - 1e-12), a_ref, atol=1e-9)
    np.testing.assert_allclose(tr.acceleration(T), a_ref, atol=1e-9)


def path_acceleration(spec, x, y):
    """v^2 kappa N [m/s^2] of the printed curve at its point (x, y)."""
    if spec.kind == "line":
        return np.zeros(2)
    if spec.kind == "circle":
        r = math.sqrt(14.0) * 0.0254
        return V * V / r * np.array([0.3429 - x, -0.8382 - y]) / r
    k = 2.0 * (DEG if spec.curve.sinusoid_angle_unit == "deg" else 1.0)
    arg = k * (x * 100.0 - 25.0)
    yp = 2.5 * k * math.cos(arg)
    ypp = -2.5 * k * k * math.sin(arg) * 100.0
    g = math.hypot(1.0, yp)
    return V * V * ypp / g ** 3 * np.array([-yp, 1.0]) / g


def test_approach_does_not_overshoot(case):
    spec, tr = case
    ts = np.linspace(0.0, tr.t_approach, 2001)
    pts = np.array([tr.evaluate(t)[:2] for t in ts])
    # progress along the straight line from the start point to the hand-over point
    d = pts[-1] - pts[0]
    progress = (pts - pts[0]) @ d / (d @ d)
    assert progress.min() > -1e-9
    # at most 10 % beyond the hand-over point; that much only where the path at the hand-over
    # heads back towards the start point (the sinusoid rising from its zero crossing: 3 mm)
    assert progress.max() < 1.1
    if spec.kind != "sinusoid" or spec.direction < 0:
        assert progress.max() < 1.0 + 1e-9
        assert np.diff(progress).min() > -1e-12      # never moves backwards
    # the line starts on its path: the desired point never backs up along the line
    if spec.kind == "line":
        t_dir = np.array(tr.tangent_at(0.0))
        assert np.diff(pts @ t_dir).min() > -1e-15


def test_holds_at_the_end(case):
    spec, tr = case
    end = tr.evaluate(tr.t_end)
    assert end[2:] == (0.0, 0.0)
    assert tr.evaluate(tr.t_end + 100.0) == end
    np.testing.assert_allclose(end[:2], pos(tr, tr.t_end - 1e-9), atol=1e-10)


# --- path geometry per kind

def test_line_starts_at_home():
    tr = Trajectory(PathSpec.of("line"), P)
    assert math.dist(tr.path_start, HOME) < 0.5e-3
    assert line_residual(*tr.path_start) < 1e-12
    # the point of the line nearest home: home - start is along the normal (1, 1)/sqrt 2
    dx, dy = HOME[0] - tr.path_start[0], HOME[1] - tr.path_start[1]
    assert abs(dx - dy) < 1e-15
    assert math.hypot(dx, dy) == pytest.approx(abs(HOME[0] + HOME[1] + 0.42) / math.sqrt(2.0), rel=1e-9)
    # direction +1: increasing x, 10 cm of arc
    assert tr.path_end[0] - tr.path_start[0] == pytest.approx(0.1 / math.sqrt(2.0), rel=1e-12)


def test_line_with_zero_approach_starts_moving_at_home():
    tr = Trajectory(PathSpec.of("line", approach_time=0.0), P)
    assert tr.t_approach == 0.0 and tr.t_end == pytest.approx(0.1 / V)
    x, y, vx, vy = tr.evaluate(0.0)
    assert math.dist((x, y), HOME) < 0.5e-3
    assert math.hypot(vx, vy) == pytest.approx(V, rel=1e-12)


def test_sinusoid_default_starts_at_the_zero_crossing():
    tr = Trajectory(PathSpec.of("sinusoid"), P)
    x0, y0 = tr.path_start
    assert x0 * 100.0 == pytest.approx(34.425, abs=1e-3)
    assert math.sin(2.0 * x0 * 100.0 - 50.0) == pytest.approx(0.0, abs=1e-12)
    assert y0 == pytest.approx(-0.825, abs=1e-12)
    assert HOME[1] - y0 == pytest.approx(0.061, abs=1e-3)     # 6 cm below home


def test_sinusoid_degrees_reading():
    tr = Trajectory(PathSpec.of("sinusoid", sinusoid_angle_unit="deg"), P)
    # zero crossings at 2x - 50 = 180 k (degrees): the one nearest home x = 34.43 cm is 25 cm
    assert tr.path_start[0] == pytest.approx(0.25, abs=1e-12)
    xs, ys = tr.curve_points(200)
    assert max(abs(y - sinusoid_y(x, "deg")) for x, y in zip(xs, ys)) < 1e-12
    # a gentle curve: 10 cm of arc advance almost 10 cm in x (largest slope 5 pi/180)
    assert tr.path_end[0] - tr.path_start[0] > 0.0995


def test_circle_inch_reading_and_laps_close():
    tr = Trajectory(PathSpec.of("circle", laps=2.0), P)
    c = tr.shape
    assert (c.cx, c.cy, c.r) == pytest.approx((0.3429, -0.8382, 0.09504), abs=5e-6)
    # path start = circle point nearest home, on the ray from the centre through home
    ang_home = math.atan2(HOME[1] + 0.8382, HOME[0] - 0.3429)
    ang_start = math.atan2(tr.path_start[1] + 0.8382, tr.path_start[0] - 0.3429)
    assert ang_start == pytest.approx(ang_home, abs=1e-12)
    lap = 2.0 * math.pi * math.sqrt(14.0) * 0.0254
    assert tr.length == pytest.approx(2.0 * lap, rel=1e-14)
    np.testing.assert_allclose(tr.path_end, tr.path_start, atol=1e-13)
    t1 = tr.t_approach + 0.3
    np.testing.assert_allclose(tr.evaluate(t1)[:2], tr.evaluate(t1 + lap / V)[:2], atol=1e-12)
    # counter-clockwise by default: the angle increases
    a = [math.atan2(tr.evaluate(t)[1] + 0.8382, tr.evaluate(t)[0] - 0.3429) for t in (t1, t1 + 0.1)]
    assert (a[1] - a[0]) % (2 * math.pi) < math.pi


def test_circle_centimetre_reading_geometry():
    # in cm the circle sits near the platform, outside the default stroke ...
    with pytest.raises(StrokeLimitError, match=r"circle trajectory: the start point|circle trajectory: the"):
        Trajectory(PathSpec.of("circle", circle_unit="cm"), P)
    # ... with a longer stroke it is centre (0.135, -0.33) m, radius sqrt(14) cm, links ~32-39 cm
    tr = Trajectory(PathSpec.of("circle", circle_unit="cm", start_x=0.135, start_y=-0.30),
                    P.with_(l_min=0.2))
    xs, ys = tr.curve_points(100)
    assert max(circle_residual(x, y, "cm") for x, y in zip(xs, ys)) < 1e-13
    (l1lo, l1hi), _ = tr.link_range
    assert 0.31 < l1lo < 0.33 and 0.38 < l1hi < 0.40


def test_link_ranges_inside_default_stroke():
    for spec in SPECS:
        tr = Trajectory(spec, P)
        for lo, hi in tr.link_range:
            assert P.l_min <= lo <= hi <= P.l_max
        # the range includes the start and the path end
        for point in (HOME, tr.path_end):
            for (lo, hi), li in zip(tr.link_range, kinematics.inverse(*point, P)):
                assert lo - 1e-12 <= li <= hi + 1e-12


# --- distance to the desired curve

def test_distance_line_known_offsets():
    tr = Trajectory(PathSpec.of("line"), P)
    n = np.array([1.0, 1.0]) / math.sqrt(2.0)
    s = np.linspace(0.0, tr.length, 50)
    pts = np.array([tr.point_at(si) for si in s])
    for sign in (1, -1):
        q = pts + sign * 3e-3 * n
        np.testing.assert_allclose(tr.distance_to_curve(q[:, 0], q[:, 1]), 3e-3, atol=1e-12)
    # beyond the end: distance to the end point
    t = np.array([1.0, -1.0]) / math.sqrt(2.0)
    e = np.array(tr.path_end) + 5e-3 * t + 3e-3 * n
    assert tr.distance_to_curve(*e) == pytest.approx(math.hypot(5e-3, 3e-3), abs=1e-12)
    assert isinstance(tr.distance_to_curve(*e), float)


def test_distance_circle_known_offsets():
    tr = Trajectory(PathSpec.of("circle"), P)
    cx, cy, r = 0.3429, -0.8382, math.sqrt(14.0) * 0.0254
    a = np.linspace(0, 2 * math.pi, 73)
    for dr in (3e-3, -3e-3):
        d = tr.distance_to_curve(cx + (r + dr) * np.cos(a), cy + (r + dr) * np.sin(a))
        np.testing.assert_allclose(d, 3e-3, atol=1e-12)
    # half a lap: the far side is measured to the nearest end point
    half = Trajectory(PathSpec.of("circle", laps=0.5), P)
    a0 = math.atan2(half.path_start[1] - cy, half.path_start[0] - cx)
    inside = half.distance_to_curve(cx + (r + 3e-3) * math.cos(a0 + 1.0), cy + (r + 3e-3) * math.sin(a0 + 1.0))
    assert inside == pytest.approx(3e-3, abs=1e-12)
    q = (cx + r * math.cos(a0 - 0.5), cy + r * math.sin(a0 - 0.5))
    assert half.distance_to_curve(*q) == pytest.approx(2 * r * math.sin(0.25), abs=1e-12)


def test_distance_sinusoid_known_offsets_along_the_normal():
    tr = Trajectory(PathSpec.of("sinusoid", length=0.2), P)
    pts, normals, radii = [], [], []
    for s in np.linspace(0.0, 0.2, 401):
        x, y = tr.point_at(s)
        arg = 2.0 * x * 100.0 - 50.0
        yp = 5.0 * math.cos(arg)                 # dy/dx from the printed equation
        ypp = -2.5 * 4.0 * math.sin(arg) * 100.0  # d2y/dx2 [1/m]
        nrm = np.array([-yp, 1.0]) / math.hypot(yp, 1.0)
        kappa = ypp / (1.0 + yp * yp) ** 1.5     # signed curvature, centre on +normal side if > 0
        pts.append((x, y))
        normals.append(nrm)
        radii.append(kappa)
    pts, normals, kappa = np.array(pts), np.array(normals), np.array(radii)
    # offset away from the centre of curvature (always exact), and towards it where the
    # radius of curvature exceeds the offset by a margin (locally exact)
    away = -np.sign(kappa)[:, None] * normals
    away[kappa == 0] = normals[kappa == 0]
    q = pts + 3e-3 * away
    interior = slice(1, -1)  # at the two ends the normal offset may be nearer the end's continuation
    np.testing.assert_allclose(tr.distance_to_curve(q[interior, 0], q[interior, 1]), 3e-3, atol=1e-10)
    toward = np.abs(kappa) < 1.0 / 30e-3
    q = pts - 3e-3 * away
    d = tr.distance_to_curve(q[toward, 0], q[toward, 1])
    np.testing.assert_allclose(d, 3e-3, atol=1e-10)


def test_distance_sinusoid_against_brute_force_minimisation():
    tr = Trajectory(PathSpec.of("sinusoid"), P)
    xa, xb = sorted((tr.path_start[0], tr.path_end[0]))
    rng = np.random.default_rng(1)
    qx = rng.uniform(xa - 0.005, xb + 0.005, 60)
    qy = rng.uniform(-0.86, -0.79, 60)
    got = tr.distance_to_curve(qx, qy)
    grid = np.linspace(xa, xb, 20001)
    for px, py, d in zip(qx, qy, got):
        d2 = (grid - px) ** 2 + (np.array([sinusoid_y(g) for g in grid]) - py) ** 2
        i = int(np.argmin(d2))
        lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
        res = minimize_scalar(lambda xx: (xx - px) ** 2 + (sinusoid_y(xx) - py) ** 2,
                              bounds=(lo, hi), method="bounded", options={"xatol": 1e-14})
        ref = math.sqrt(min(res.fun, d2[i]))
        assert d == pytest.approx(ref, abs=1e-9)


def test_distance_scalar_and_array_shapes():
    tr = Trajectory(PathSpec.of("sinusoid"), P)
    x, y = tr.point_at(0.05)
    assert tr.distance_to_curve(x, y) == pytest.approx(0.0, abs=1e-12)
    d = tr.distance_to_curve(np.full((3, 4), x), y)
    assert d.shape == (3, 4)


# --- errors

@pytest.mark.parametrize("changes, field", [
    (dict(kind="spiral"), "kind"),
    (dict(speed=0.0), "speed"),
    (dict(speed=-0.01), "speed"),
    (dict(speed=float("nan")), "speed"),
    (dict(direction=0), "direction"),
    (dict(direction=2), "direction"),
    (dict(length=0.0), "length"),
    (dict(length=float("inf")), "length"),
    (dict(kind="circle", laps=-1.0), "laps"),
    (dict(kind="circle", circle_start_angle="1"), "circle_start_angle"),
    (dict(path_start_x=float("inf")), "path_start_x"),
    (dict(laps=2.0), "laps"),                          # not a parameter of the line
    (dict(kind="circle", length=0.2), "length"),       # nor length of the circle
    (dict(line_unit="ft"), "line_unit"),
    (dict(kind="sinusoid", sinusoid_unit="yd"), "sinusoid_unit"),
    (dict(kind="sinusoid", sinusoid_angle_unit="grad"), "sinusoid_angle_unit"),
    (dict(kind="circle", circle_unit="furlong"), "circle_unit"),
    (dict(approach_time=-1.0), "approach_time"),
    (dict(start_x=0.3), "start_x"),
    (dict(start_x="0.3", start_y=-0.8), "start_x"),
    (dict(length=0.01, approach_time=2.0), "approach_time"),
    (dict(kind="sinusoid", approach_time=0.0), "approach_time"),
])
def test_bad_specs_raise_parameter_error_naming_the_field(changes, field):
    with pytest.raises(ParameterError, match=rf"PathSpec\.{field}\b"):
        Trajectory(PathSpec.of(**changes), P)


def test_path_outside_the_stroke_names_the_point():
    # up-left along the line for 30 cm: l1 falls below l_min = 0.70 m
    with pytest.raises(StrokeLimitError, match=r"line trajectory: the path point at arc length s = 0\.\d+ m") as err:
        Trajectory(PathSpec.of("line", direction=-1, length=0.3), P)
    assert err.value.x is not None and err.value.l1 < P.l_min + 1e-3
    with pytest.raises(ConfigurationError, match=r"the start point"):
        Trajectory(PathSpec.of("line", start_x=0.3, start_y=0.1), P)


def test_each_kind_reads_only_its_own_parameters_as_the_fmu_does():
    """from_parameters (the FMU's, the analyses' and the run folders' constructor) takes the
    FMU's full parameter set: the kind picks the curve, whose fields are the only curve
    parameters read; NaN in an optional field and None anywhere mean the default."""
    table = {v.name: v.start for v in PATH_GENERATOR.of("parameter")}
    assert set(parameter_names()) == set(table) - set(NAMES)
    for kind, own in (("line", {"line_unit", "length", "path_start_x"}),
                      ("sinusoid", {"sinusoid_unit", "sinusoid_angle_unit", "length", "path_start_x"}),
                      ("circle", {"circle_unit", "laps", "circle_start_angle"})):
        # every other kind's parameter set to nonsense: not read
        values = {**table, "kind": kind, **{n: "bad" for n in set(parameter_names()) - own - _SHARED - {"kind"}}}
        spec = PathSpec.from_parameters(values)
        assert spec == PathSpec.of(kind) and type(spec.curve).__name__.lower() == kind
        assert set(spec.parameters()) == {"kind"} | _SHARED | own
        assert Trajectory(spec, P).evaluate(3.0) == Trajectory(PathSpec.of(kind), P).evaluate(3.0)
    spec = PathSpec.from_parameters({"kind": "circle", "laps": 2.0, "direction": -1.0, "start_x": None})
    assert spec == PathSpec.of("circle", laps=2.0, direction=-1) and isinstance(spec.direction, int)
    assert PathSpec.from_parameters({}) == PathSpec()
    with pytest.raises(ParameterError, match="PathSpec.kind must be one of line, sinusoid, circle; got 'spiral'"):
        PathSpec.from_parameters({"kind": "spiral"})


def test_the_registry_and_what_the_analyses_ask_of_a_curve():
    assert KINDS == tuple(_CURVES) == ("line", "sinusoid", "circle")
    assert {k: c.closed for k, c in _CURVES.items()} == {"line": False, "sinusoid": False, "circle": True}
    # an open curve continues past its end along the same curve; a closed one does not
    for kind in KINDS:
        spec = PathSpec.of(kind)
        a, b = Trajectory(spec, P), Trajectory(spec.continued(0.02), P)
        if spec.curve.closed:
            assert b.length == a.length
        else:
            assert b.length == pytest.approx(a.length + 0.02, rel=1e-12)
            assert math.dist(b.point_at(a.length), a.path_end) < 1e-12
    # only the registry's curves make a trajectory
    with pytest.raises(ParameterError, match="PathSpec.curve must be a curve of one of the kinds"):
        Trajectory(PathSpec(curve="circle"), P)


def test_nan_means_default():
    a = Trajectory(PathSpec.of("circle"), P)
    b = Trajectory(PathSpec.of("circle", start_x=float("nan"), start_y=float("nan"),
                            circle_start_angle=float("nan")), P)
    assert a.evaluate(3.3) == b.evaluate(3.3)


# --- vendorability: standard library, numpy and relative imports only

def test_paths_and_units_import_only_stdlib_numpy_and_relative():
    allowed = {"math", "bisect", "dataclasses", "typing", "__future__", "numpy"}
    src = Path(__file__).resolve().parents[1] / "src" / "ckc_fmu" / "core"
    files = sorted((src / "paths").glob("*.py")) + [src / "units.py"]
    assert len(files) >= 7
    for path in files:
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                assert all(a.name.split(".")[0] in allowed for a in node.names), (path.name, ast.dump(node))
                assert all(a.name != "numpy" for a in node.names) or path.name == "trajectory.py", path.name
            elif isinstance(node, ast.ImportFrom):
                assert node.level >= 1 or node.module.split(".")[0] in allowed, (path.name, ast.dump(node))


def test_vendored_copy_runs_without_scipy_numpy_or_the_installed_package(tmp_path):
    import shutil
    import subprocess
    import sys
    import textwrap
    src = Path(__file__).resolve().parents[1] / "src" / "ckc_fmu" / "core"
    pkg = tmp_path / "vendored_paths_pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    for name in ("units.py", "errors.py", "kinematics.py", "params.py"):
        (pkg / name).write_text((src / name).read_text())
    shutil.copytree(src / "paths", pkg / "paths", ignore=shutil.ignore_patterns("__pycache__"))
    script = textwrap.dedent("""
        import sys
        sys.modules["scipy"] = None          # importing scipy now fails
        sys.modules["numpy"] = None          # numpy too: the FMU's path needs none
        sys.modules["ckc_fmu"] = None        # and so does the installed package
        from vendored_paths_pkg.paths import PathSpec, Trajectory
        from vendored_paths_pkg.params import REPORT
        tr = Trajectory(PathSpec.of("sinusoid"), REPORT)
        print(repr(tr.evaluate(3.21)))
    """)
    out = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True,
                         check=True).stdout
    assert eval(out) == Trajectory(PathSpec.of("sinusoid"), P).evaluate(3.21)
