"""Our values of the simulation and experiment rows, from the run folders of :mod:`.runs`.

key -> (value, text, source, run name). Deviations, circle fits and the tracking window are
the master's metrics (``metrics.json``); the velocity readings are
:func:`ckc_fmu.analysis.metrics.velocity_readings` over the same window.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from ...core.kinematics import forward
from ...core.roles import PATH, PLANT
from ...core.units import MM
from ..metrics import (cartesian_velocity_of, circle_fit, extended, velocity_readings, velocity_y_printed_eq8,
                       window_mask)
from ..rundir import Run
from .runs import l1_offset, left_shift_offsets


def metric(run: Run, name: str) -> float:
    """A metric of metrics.json (``circle_fit.<name>`` for the fit's), NaN when the run has none."""
    m = run.info.get("metrics") or {}
    if name.startswith("circle_fit."):
        m, name = (m.get("circle_fit") or {}), name.split(".", 1)[1]
    v = m.get(name)
    return float(v) if isinstance(v, (int, float)) else math.nan


def readings(run: Run, period: float) -> dict:
    """The candidate velocity readings [1] of a run over its tracking window, positions sampled every period [s]."""
    col = run.column
    lengths = [col(PLANT.name, n) for n in ("l1", "l2", "l1_dot", "l2_dot")]
    vx, vy = cartesian_velocity_of(*lengths, run.robot)
    window = tuple((run.info.get("metrics") or {}).get("window") or (math.nan, math.nan))
    return velocity_readings(run.time, col(PLANT.name, "x"), col(PLANT.name, "y"), vx, vy, lengths[2], lengths[3],
                             col(PATH.name, "vx_d"), col(PATH.name, "vy_d"), window, period,
                             vy_eq8=velocity_y_printed_eq8(*lengths, run.robot))


def real_gripper(run: Run, offsets: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) [m] of the real gripper over the tracking window: the forward kinematics of the
    LVDT readings minus the emulator's calibration offsets [m] (noise and quantization stay)."""
    sel = window_mask(run.time, tuple(run.info["metrics"]["window"]))
    l1 = run.column(PLANT.name, "l1")[sel] - offsets[0]
    l2 = run.column(PLANT.name, "l2")[sel] - offsets[1]
    pts = np.array([forward(float(a), float(b), run.robot) for a, b in zip(l1, l2)])
    return pts[:, 0], pts[:, 1]


def real_shift(run: Run, offsets: tuple[float, float]) -> dict:
    """The circle fit (metrics.circle_fit) of the real gripper's path, offsets removed."""
    return circle_fit(*real_gripper(run, offsets), run.trajectory)


def real_deviation(run: Run, offsets: tuple[float, float]) -> float:
    """Max distance [mm] of the real gripper to the desired curve over the window, offsets removed."""
    return float(np.max(extended(run.trajectory).distance_to_curve(*real_gripper(run, offsets)))) / MM


def _mm(v: float, signed: bool = False) -> str:
    return "n/a" if not math.isfinite(v) else (f"{v:+.2f} mm" if signed else f"{v:.2f} mm")


def _pct(v: float) -> str:
    return "n/a" if not math.isfinite(v) else f"{100 * v:.1f} %"


def _fails(run: Run) -> str:
    """'completes' or 'diverges at t = ... s' for a run."""
    if run.info.get("completed"):
        return "completes"
    return f"diverges at t = {run.time[-1]:.2f} s"


def measured_values(runs: dict[str, Run]) -> dict:
    """key -> (value, text, source, run name) of every simulation and experiment row."""
    out: dict = {}

    def put(key, run, value, text, source):
        out[key] = (value if math.isfinite(value) else None, text, source, run)

    def dev(key, run, name="max_path_deviation_mm"):
        v = metric(runs[run], name)
        put(key, run, v, _mm(v), f"metrics.{name} of {run}")

    def shift(key, run, axis):
        v = metric(runs[run], f"circle_fit.centre_shift_{axis}_mm")
        put(key, run, v, _mm(v, signed=True), f"metrics.circle_fit of {run}")

    def speed(key, run, name, period):
        v = readings(runs[run], period)[name]
        put(key, run, 100 * v, _pct(v), f"metrics.velocity_readings[{name}] of {run}, T = {period:.4g} s")

    _simulation(dev, shift, speed)
    _experiment(dev, shift, speed, put, runs)
    return out


def _simulation(dev: Callable, shift: Callable, speed: Callable) -> None:
    dev("sim_line_dev", "sim_line")
    for key, name in (("speed", "velocity_ratio"), ("sampled", "velocity_ratio_sampled"), ("x", "velocity_ratio_x"),
                      ("y", "velocity_ratio_y"), ("l1", "joint_rate_ratio_1"),
                      ("eq8", "velocity_ratio_y_printed_eq8")):
        speed(f"sim_line_v_{key}", "sim_line", name, 1e-3)
    speed("sim_line_v_100hz", "sim_line_100hz", "velocity_ratio_sampled", 0.01)
    dev("sim_sin_dev_max", "sim_sinusoid")
    dev("sim_sin_dev_rms", "sim_sinusoid", "rms_path_deviation_mm")
    shift("sim_circle_shift_x", "sim_circle", "x")
    shift("sim_circle_shift_y", "sim_circle", "y")


def _experiment(dev: Callable, shift: Callable, speed: Callable, put: Callable, runs: dict) -> None:
    lab, bare = runs["lab_line"], runs["sim_line_3sps"]
    put("exp_stable", "lab_line", math.nan, f"yes: the lab emulator {_fails(lab)}; the bare model {_fails(bare)}",
        "lab_line and sim_line_3sps (bare model at 3 samples/s)")
    dev("exp_line_dev", "lab_line")
    third = 1.0 / 3.0
    for key, name in (("speed", "velocity_ratio"), ("sampled", "velocity_ratio_sampled"),
                      ("per_sample", "velocity_ratio_per_sample"), ("l2", "joint_rate_ratio_2")):
        speed(f"exp_line_v_{key}", "lab_line", name, third)
    speed("exp_line_v_limit", "lab_line_limit", "velocity_ratio", third)
    shift("exp_circle_shift_x", "lab_circle", "x")
    shift("exp_circle_shift_rec_both", "lab_circle_both", "x")
    both, one = left_shift_offsets(), (l1_offset(), 0.0)
    v = real_deviation(runs["lab_line_offset"], both)
    put("exp_line_dev_offset", "lab_line_offset", v, _mm(v), "real gripper (LVDT minus offsets) of lab_line_offset")
    for key, run, off, axis in (("exp_circle_shift_x_l1", "lab_circle_l1", one, "x"),
                                ("exp_circle_shift_y_l1", "lab_circle_l1", one, "y"),
                                ("exp_circle_shift_x_both", "lab_circle_both", both, "x"),
                                ("exp_circle_shift_y_both", "lab_circle_both", both, "y")):
        v = real_shift(runs[run], off)[f"centre_shift_{axis}_mm"]
        put(key, run, v, _mm(v, signed=True), f"circle fit of the real gripper (LVDT minus offsets) of {run}")
    h = metric(runs["lab_circle"], "circle_fit.size_error_y_mm")
    put("exp_circle_height", "lab_circle", h, _mm(h, signed=True), "metrics.circle_fit.size_error_y_mm of lab_circle")
