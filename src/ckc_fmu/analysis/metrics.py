"""The report's tracking metrics, from recorded trajectories (SI in, millimetres out).

Everything is computed over the **tracking window** [t_approach + settling_time, t_end]:
after the desired point has joined the path (end of the approach blend) and the loop has
settled, until the desired point reaches the path end (after which it stops).

============================  ==============================================================
metric                        definition
============================  ==============================================================
max_path_deviation_mm         max over the window of the geometric distance from the gripper
                              to the desired curve (the report's "deviation"; a line or
                              sinusoid continued 5 cm past the travelled stretch)
rms_path_deviation_mm         root mean square of the same distance
max_tracking_error_mm         max distance from the gripper to the moving set-point (x_d, y_d)
velocity_ratio                mean actual speed / mean desired speed |(vx_d, vy_d)|; the
                              actual velocity is J(l) (l1_dot, l2_dot), exact, not differenced
peak_F1_N, peak_F2_N          max |F1|, |F2| over the whole run (approach included: on the
                              report's paths the t = 0 transient of the drop onto the path)
peak_F1_t_s, peak_F2_t_s      the time of each whole-run peak [s]
window_peak_F1_N, _F2_N       max |F1|, |F2| over the tracking window (the forces of tracking)
velocity_readings             (not in metrics.json) the candidate readings of the report's
                              "velocity ... % of the desired one" over the window, each
                              against the mean desired path speed: per component, per joint
                              rate, and the per-sample position difference not divided by
                              the sample period, vy through the printed eq. (8)
                              (docs/design.md, "Velocity readings")
circle_fit (circle only)      least-squares axis-aligned ellipse through the gripper positions
                              and through the desired curve: centre shift (x, y) [mm] and size
                              errors (width, height) [mm] = fitted minus desired diameters
============================  ==============================================================
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Optional

import numpy as np

from ..core.errors import CkcError
from ..core.kinematics import jacobian, jacobian_checked, q_squared
from ..core.roles import CONTROLLER, GRIPPER, PATH, PLANT, SETPOINT
from ..core.units import MM
from .models import component, outputs, robot_of, trajectory_of


@dataclass
class Metrics:
    """The metrics of one run (see the module table); times in s, lengths in mm, forces in N."""

    t_approach: float
    settling_time: float
    window: tuple[float, float]
    samples: int
    max_path_deviation_mm: float
    rms_path_deviation_mm: float
    max_tracking_error_mm: float
    velocity_ratio: float
    peak_F1_N: float
    peak_F2_N: float
    circle_fit: Optional[dict] = None
    peak_F1_t_s: float = math.nan
    peak_F2_t_s: float = math.nan
    window_peak_F1_N: float = math.nan
    window_peak_F2_N: float = math.nan
    notes: list = field(default_factory=list)

    def as_dict(self) -> dict:
        return asdict(self)


#: [m] how far the desired line or sinusoid is continued past the travelled stretch for distances
EXTENSION = 0.05


def extended(trajectory):
    """The trajectory's curve continued by EXTENSION past its end (line, sinusoid), for distances.

    The report's paths are whole curves (y = -x - 42 cm is a line, not a segment). A gripper
    that runs slightly ahead of its set-point (the gravity sag has a component along a
    descending path) would otherwise be measured against the segment's end point in the
    last moments before the set-point stops. A closed curve (the circle) is not continued.
    """
    from ..core.paths import Trajectory

    if trajectory.curve.closed:
        return trajectory
    try:
        return Trajectory(trajectory.spec.continued(EXTENSION), trajectory.params)
    except CkcError:  # the continuation leaves the robot's reach: keep the travelled stretch
        return trajectory


def fit_ellipse(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float, float]:
    """Least-squares axis-aligned ellipse ((x-cx)/a)^2 + ((y-cy)/b)^2 = 1 through points [m].

    Solves the linear algebraic form A x^2 + C y^2 + D x + E y = 1 (after centring the data
    for conditioning). Returns (cx, cy, a, b) [m]: centre and semi-axes along x and y.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.size < 5:
        raise ValueError(f"an ellipse fit needs at least 5 points, got {x.size}")
    mx, my = x.mean(), y.mean()
    u, v = x - mx, y - my
    s = max(np.abs(u).max(), np.abs(v).max(), 1e-12)
    u, v = u / s, v / s
    M = np.column_stack([u * u, v * v, u, v])
    (A, C, D, E), *_ = np.linalg.lstsq(M, np.ones_like(u), rcond=None)
    if A <= 0 or C <= 0:
        raise ValueError("the points do not lie on an ellipse (fit is not elliptic)")
    cu, cv = -D / (2 * A), -E / (2 * C)
    rhs = 1.0 + A * cu * cu + C * cv * cv
    a, b = math.sqrt(rhs / A), math.sqrt(rhs / C)
    return (mx + s * cu, my + s * cv, s * a, s * b)


def compute(t: np.ndarray, x: np.ndarray, y: np.ndarray, x_d: np.ndarray, y_d: np.ndarray,
            vx: np.ndarray, vy: np.ndarray, vx_d: np.ndarray, vy_d: np.ndarray,
            f1: np.ndarray, f2: np.ndarray, trajectory, settling_time: float) -> Metrics:
    """Metrics from arrays over time [SI] and the desired :class:`~ckc_fmu.core.paths.Trajectory`.

    t [s]; x, y, x_d, y_d [m]; vx, vy, vx_d, vy_d [m/s]; f1, f2 [N]; settling_time [s] after
    the approach. The window is clipped to the recorded time span.
    """
    t = np.asarray(t, dtype=float)
    notes = []
    t_a = float(trajectory.t_approach)
    w0 = t_a + settling_time
    w1 = min(float(trajectory.t_end), float(t[-1]))
    sel = (t >= w0 - 1e-12) & (t <= w1 + 1e-12)
    if sel.sum() < 2:
        notes.append(f"the run ends at t = {t[-1]:g} s, before the tracking window "
                     f"[{w0:g}, {trajectory.t_end:g}] s opens: metrics over the whole run")
        sel = np.ones_like(t, dtype=bool)
        w0, w1 = float(t[0]), float(t[-1])
    xs, ys = np.asarray(x)[sel], np.asarray(y)[sel]
    dev = np.asarray(extended(trajectory).distance_to_curve(xs, ys))
    err = np.hypot(xs - np.asarray(x_d)[sel], ys - np.asarray(y_d)[sel])
    speed = np.hypot(np.asarray(vx)[sel], np.asarray(vy)[sel])
    speed_d = np.hypot(np.asarray(vx_d)[sel], np.asarray(vy_d)[sel])
    # a ratio to a path speed the set-point has not reached (no window) says nothing
    ratio = float(speed.mean() / speed_d.mean()) if speed_d.mean() > 0 and not notes else math.nan
    fit = None
    if trajectory.curve.closed and notes:
        notes.append("no circle fit: it is made over the tracking window")
    elif trajectory.curve.closed:
        try:
            fit = circle_fit(xs, ys, trajectory)
        except ValueError as exc:  # too short a stretch of the circle to fit an ellipse to
            notes.append(f"no circle fit: {exc}")
        if fit is not None and fit.get("coverage_turns", 1.0) < 0.9:
            notes.append(f"the tracking window covers {fit['coverage_turns']:.2f} turns of the circle: "
                         "the fit is less certain than over a full lap")
    return Metrics(t_approach=t_a, settling_time=float(settling_time), window=(float(w0), float(w1)),
                   samples=int(sel.sum()),
                   max_path_deviation_mm=float(dev.max() / MM), rms_path_deviation_mm=float(
                       math.sqrt(np.mean(dev * dev)) / MM),
                   max_tracking_error_mm=float(err.max() / MM), velocity_ratio=ratio,
                   peak_F1_N=float(np.abs(f1).max()), peak_F2_N=float(np.abs(f2).max()),
                   circle_fit=fit, notes=notes,
                   peak_F1_t_s=float(t[np.argmax(np.abs(f1))]), peak_F2_t_s=float(t[np.argmax(np.abs(f2))]),
                   window_peak_F1_N=float(np.abs(np.asarray(f1)[sel]).max()),
                   window_peak_F2_N=float(np.abs(np.asarray(f2)[sel]).max()))


def circle_fit(x: np.ndarray, y: np.ndarray, trajectory) -> dict:
    """Ellipse fit of the actual points against the same fit of the desired circle [mm]."""
    cxd, cyd, ad, bd = fit_ellipse(*map(np.asarray, trajectory.curve_points(2000)))
    cx, cy, a, b = fit_ellipse(x, y)
    ang = np.unwrap(np.arctan2(np.asarray(y) - cyd, np.asarray(x) - cxd))
    return {"centre_shift_x_mm": (cx - cxd) / MM, "centre_shift_y_mm": (cy - cyd) / MM,
            "size_error_x_mm": 2 * (a - ad) / MM, "size_error_y_mm": 2 * (b - bd) / MM,
            "fitted_centre_m": [cx, cy], "fitted_semi_axes_m": [a, b],
            "desired_centre_m": [cxd, cyd], "desired_radius_m": 0.5 * (ad + bd),
            "coverage_turns": float(abs(ang[-1] - ang[0]) / (2 * math.pi)) if len(ang) else 0.0}


def from_result(result, scenario) -> Metrics:
    """Metrics of a recorded run (master or reference :class:`~ckc_fmu.cosim.master.Result`)."""
    path, ctl, plant = (outputs(result, scenario, role) for role in (PATH, CONTROLLER, PLANT))
    x, y = (plant[n] for n in GRIPPER)
    x_d, y_d = (path[n] for n in SETPOINT)
    vx, vy = cartesian_velocity(result, scenario)
    return compute(result.time, x, y, x_d, y_d, vx, vy, path["vx_d"], path["vy_d"], ctl["F1"], ctl["F2"],
                   trajectory_of(component(scenario, PATH)), scenario.metrics.settling_time)


def cartesian_velocity(result, scenario) -> tuple[np.ndarray, np.ndarray]:
    """Actual gripper velocity (vx, vy) [m/s] = J(l) l_dot from the recorded plant outputs."""
    plant = outputs(result, scenario, PLANT)
    return cartesian_velocity_of(plant["l1"], plant["l2"], plant["l1_dot"], plant["l2_dot"],
                                 robot_of(component(scenario, PLANT)))


def cartesian_velocity_of(l1: np.ndarray, l2: np.ndarray, l1d: np.ndarray, l2d: np.ndarray,
                          robot) -> tuple[np.ndarray, np.ndarray]:
    """(vx, vy) [m/s] = J(l) l_dot from recorded lengths [m] and rates [m/s] (robot: RobotParams)."""
    qq = q_squared(l1, l2, robot.d)
    q = np.sqrt(np.maximum(qq, 0.0))
    if not (np.all(qq > 0.0) and np.all(l1 > 0.0) and np.all(l2 > 0.0)
            and np.all(q / (2.0 * robot.d) >= robot.min_depth)):  # the core's checks name the first bad sample
        for a, b in zip(l1, l2):
            jacobian(a, b, robot, stroke=False)
    j11, j12, j21, j22 = jacobian_checked(l1, l2, q, robot.d)  # the core's formula, elementwise
    return j11 * l1d + j12 * l2d, j21 * l1d + j22 * l2d


def table(m: Metrics) -> str:
    """A short plain-text table of the metrics."""
    rows = [("tracking window", f"{m.window[0]:.3f} .. {m.window[1]:.3f} s "
                                f"(approach {m.t_approach:g} s + settling {m.settling_time:g} s)"),
            ("max path deviation", f"{m.max_path_deviation_mm:.3f} mm"),
            ("rms path deviation", f"{m.rms_path_deviation_mm:.3f} mm"),
            ("max tracking error", f"{m.max_tracking_error_mm:.3f} mm (to the moving set-point)"),
            ("velocity ratio", f"{m.velocity_ratio * 100:.1f} % of desired path speed"
                               if math.isfinite(m.velocity_ratio) else "n/a (no tracking window)"),
            ("peak forces", f"F1 {m.window_peak_F1_N:.2f} N, F2 {m.window_peak_F2_N:.2f} N in the tracking window"),
            ("", f"F1 {m.peak_F1_N:.2f} N at t = {m.peak_F1_t_s:.3f} s, F2 {m.peak_F2_N:.2f} N at t = "
                 f"{m.peak_F2_t_s:.3f} s over the whole run"
                 + (" (in the approach)" if max(m.peak_F1_t_s, m.peak_F2_t_s) < m.t_approach else ""))]
    if m.circle_fit:
        c = m.circle_fit
        rows.append(("circle centre shift", f"x {c['centre_shift_x_mm']:+.3f} mm, y {c['centre_shift_y_mm']:+.3f} mm"))
        rows.append(("circle size error", f"width {c['size_error_x_mm']:+.3f} mm, height {c['size_error_y_mm']:+.3f} mm"))
    w = max(len(a) for a, _ in rows)
    return "\n".join(f"  {a:<{w}}  {b}" for a, b in rows + [("note", n) for n in m.notes])


# ---------------------------------------------------------------------------------------
# candidate readings of the report's velocity figures (docs/design.md, "Velocity readings")

def window_mask(t: np.ndarray, window: tuple[float, float]) -> np.ndarray:
    """Boolean mask of the samples of t [s] inside the window (t0, t1) [s] (ends included)."""
    t = np.asarray(t, dtype=float)
    return (t >= window[0] - 1e-12) & (t <= window[1] + 1e-12)


def velocity_ratio_components(vx: np.ndarray, vy: np.ndarray, vx_d: np.ndarray,
                              vy_d: np.ndarray) -> tuple[float, float]:
    """(mean |vx|, mean |vy|) over the mean desired path speed |(vx_d, vy_d)| [1]: one component
    of the actual velocity [m/s] read against the whole path speed (a figure "in x and y")."""
    speed_d = float(np.mean(np.hypot(vx_d, vy_d)))
    return float(np.mean(np.abs(vx))) / speed_d, float(np.mean(np.abs(vy))) / speed_d


def joint_rate_ratios(l1_dot: np.ndarray, l2_dot: np.ndarray, vx_d: np.ndarray,
                      vy_d: np.ndarray) -> tuple[float, float]:
    """(mean |l1_dot|, mean |l2_dot|) [m/s] over the mean desired path speed [m/s] [1]: an LVDT's
    differentiated length read as "the actual velocity"."""
    speed_d = float(np.mean(np.hypot(vx_d, vy_d)))
    return float(np.mean(np.abs(l1_dot))) / speed_d, float(np.mean(np.abs(l2_dot))) / speed_d


def sampled_positions(t: np.ndarray, x: np.ndarray, y: np.ndarray, window: tuple[float, float],
                      period: float) -> tuple[np.ndarray, np.ndarray]:
    """The positions [m] recorded at the sample instants t0 + k*period [s] inside the window
    (the recorded row at or just after each instant)."""
    t = np.asarray(t, dtype=float)
    k = np.arange(int(math.floor((window[1] - window[0]) / period + 1e-9)) + 1)
    idx = np.searchsorted(t, window[0] + k * period - 1e-9)
    idx = idx[idx < len(t)]
    return np.asarray(x)[idx], np.asarray(y)[idx]


def velocity_ratio_per_sample(t: np.ndarray, x: np.ndarray, y: np.ndarray, vx_d: np.ndarray,
                              vy_d: np.ndarray, window: tuple[float, float], period: float,
                              divide: bool = False) -> float:
    """Mean distance moved per sample [m] (``divide``: per sample over the period [m/s]) over the
    mean desired path speed in the window [m/s].

    ``divide=False`` is the data-acquisition reading of "differentiating the actual position"
    that forgets the sample period: the number is then ``period`` x the true speed ratio
    (1/3 of it at 3 samples/s); ``divide=True`` is the controller's own backward difference.
    """
    xs, ys = sampled_positions(t, x, y, window, period)
    if xs.size < 2:
        return math.nan
    step = float(np.mean(np.hypot(np.diff(xs), np.diff(ys))))
    sel = window_mask(t, window)
    speed_d = float(np.mean(np.hypot(np.asarray(vx_d)[sel], np.asarray(vy_d)[sel])))
    return (step / period if divide else step) / speed_d


def velocity_y_printed_eq8(l1: np.ndarray, l2: np.ndarray, l1d: np.ndarray, l2d: np.ndarray,
                           robot) -> np.ndarray:
    """vy [m/s] through eq. (11)'s second row with q as eq. (8) prints it, sqrt(4 d^2 l1^2 - B2)
    (the square on B2 dropped), evaluated in SI units: J(l) l_dot's y component scaled by
    q_true / q_printed (about 1.10 on the line). vx does not involve q."""
    d = robot.d
    b1, b2 = l2 * l2 - l1 * l1 + d * d, l1 * l1 - l2 * l2 + d * d
    q8 = np.sqrt(4.0 * d * d * l1 * l1 - b2)
    return -(l1 * b1 * l1d + l2 * b2 * l2d) / (q8 * d)


def velocity_readings(t, x, y, vx, vy, l1_dot, l2_dot, vx_d, vy_d, window: tuple[float, float],
                      period: float, vy_eq8=None) -> dict:
    """Every candidate reading over the window [1], by name (see the functions above); the
    arrays are whole-run recordings [SI], period [s] the sample period the readings assume,
    vy_eq8 [m/s] :func:`velocity_y_printed_eq8` (default: vy, the reading then equals velocity_ratio_y)."""
    sel = window_mask(t, window)
    w = [np.asarray(a)[sel] for a in (vx, vy, l1_dot, l2_dot, vx_d, vy_d, vy if vy_eq8 is None else vy_eq8)]
    speed_d = float(np.mean(np.hypot(w[4], w[5])))
    rx, ry = velocity_ratio_components(w[0], w[1], w[4], w[5])
    r1, r2 = joint_rate_ratios(w[2], w[3], w[4], w[5])
    return {"velocity_ratio": float(np.mean(np.hypot(w[0], w[1]))) / speed_d,
            "velocity_ratio_x": rx, "velocity_ratio_y": ry,
            "joint_rate_ratio_1": r1, "joint_rate_ratio_2": r2,
            "velocity_ratio_y_printed_eq8": float(np.mean(np.abs(w[6]))) / speed_d,
            "velocity_ratio_per_sample": velocity_ratio_per_sample(t, x, y, vx_d, vy_d, window, period),
            "velocity_ratio_sampled": velocity_ratio_per_sample(t, x, y, vx_d, vy_d, window, period, divide=True)}
