"""Plots of a run (matplotlib, Agg backend, PNG): what a control engineer looks at.

* ``path_xy.png``: desired curve and actual gripper path in the x-y plane [mm], full view
  and a zoom (equal aspect, about 12 mm across) where millimetre deviations show;
* ``deviation.png``: distance to the desired curve and to the moving set-point [mm] over
  time, with the approach and the tracking window marked;
* ``velocity.png``: desired and actual velocity components vx, vy [mm/s] (the report's
  Figs. 6-7);
* ``forces.png``: actuator forces F1, F2 [N].

Lengths are converted to millimetres here, once, for display.
"""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np

from ..core.units import MM


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _mark(ax, m) -> None:
    if m is None:
        return
    ax.axvspan(0.0, m.t_approach, color="0.92", lw=0, label="approach")
    ax.axvspan(m.window[0], m.window[1], color="#e6f0ff", lw=0, label="tracking window")


def plot_all(result, scenario, out_dir: Path, metrics=None, title: Optional[str] = None) -> list[Path]:
    """Write the PNGs into out_dir; return their paths. Skips what the recorded columns lack."""
    from .metrics import cartesian_velocity, extended
    from .reference import trajectory_of

    plt = _plt()
    out_dir = Path(out_dir)
    r = scenario.metrics
    title = title or scenario.name
    t = result.time
    written: list[Path] = []
    if None in (r.path, r.plant, r.controller):
        return written
    traj = trajectory_of(scenario)
    col = result.column
    x, y = col(f"{r.plant}.x"), col(f"{r.plant}.y")
    xd, yd = col(f"{r.path}.x_d"), col(f"{r.path}.y_d")
    cx, cy = traj.curve_points(1500)
    cx, cy = np.asarray(cx) / MM, np.asarray(cy) / MM

    # x-y path: full and zoomed ----------------------------------------------------------
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 5.2))
    for ax in (a1, a2):
        ax.plot(cx, cy, "-", color="0.55", lw=1.2, label="desired curve")
        ax.plot(x / MM, y / MM, "-", color="C3", lw=1.0, label="actual gripper path")
        ax.plot([x[0] / MM], [y[0] / MM], "ko", ms=4, label="start")
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        ax.grid(True, lw=0.4)
    a1.set_aspect("equal", adjustable="datalim")
    a2.set_aspect("equal", adjustable="box")
    if metrics is not None and metrics.circle_fit:
        c = metrics.circle_fit
        th = np.linspace(0, 2 * np.pi, 400)
        (fx, fy), (fa, fb) = c["fitted_centre_m"], c["fitted_semi_axes_m"]
        a1.plot((fx + fa * np.cos(th)) / MM, (fy + fb * np.sin(th)) / MM, "--", color="C0", lw=0.8,
                label="fitted ellipse")
    a1.set_title(f"{title}: path in the x-y plane")
    a1.legend(fontsize=8, loc="best")
    # zoom on the middle of the tracking window, 12 mm across
    if metrics is not None:
        tm = 0.5 * (metrics.window[0] + metrics.window[1])
    else:
        tm = 0.5 * (t[0] + t[-1])
    i = int(np.clip(np.searchsorted(t, tm), 0, t.size - 1))
    zx, zy = x[i] / MM, y[i] / MM
    a2.set_xlim(zx - 6, zx + 6)
    a2.set_ylim(zy - 6, zy + 6)
    a2.plot([xd[i] / MM], [yd[i] / MM], "s", color="C0", ms=5, label=f"set-point at t = {t[i]:.2f} s")
    a2.plot([zx], [zy], "o", color="C3", ms=5, label=f"gripper at t = {t[i]:.2f} s")
    a2.set_title("zoom (12 mm across): millimetres show")
    a2.legend(fontsize=8, loc="best")
    fig.tight_layout()
    written.append(_save(fig, out_dir / "path_xy.png", plt))

    # deviation over time ------------------------------------------------------------------
    dev = np.asarray(extended(traj).distance_to_curve(x, y)) / MM
    err = np.hypot(x - xd, y - yd) / MM
    fig, ax = plt.subplots(figsize=(9, 4.2))
    _mark(ax, metrics)
    ax.plot(t, dev, color="C3", lw=1.1, label="deviation: distance to the desired curve")
    ax.plot(t, err, color="C0", lw=0.9, ls="--", label="tracking error: distance to the set-point")
    if metrics is not None:  # millimetres of the tracking window, not the approach, set the scale
        inwin = (t >= metrics.window[0]) & (t <= metrics.window[1])
        if inwin.any():
            top = 1.4 * max(dev[inwin].max(), err[inwin].max())
            if np.nanmax(np.r_[dev, err]) > top:
                ax.set_ylim(0.0, top)
                ax.text(0.01, 0.97, "approach clipped", transform=ax.transAxes, fontsize=8, va="top")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("[mm]")
    ax.set_title(f"{title}: path deviation" + (f" (max {metrics.max_path_deviation_mm:.2f} mm in the window)"
                                              if metrics is not None else ""))
    ax.grid(True, lw=0.4)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    written.append(_save(fig, out_dir / "deviation.png", plt))

    # velocity components (Figs. 6-7) -----------------------------------------------------------
    vx, vy = cartesian_velocity(result, scenario)
    vxd, vyd = col(f"{r.path}.vx_d"), col(f"{r.path}.vy_d")
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for ax, act, des, name in ((axes[0], vx, vxd, "x"), (axes[1], vy, vyd, "y")):
        _mark(ax, metrics)
        ax.plot(t, des / MM, color="0.4", lw=1.4, label=f"desired v{name}")
        ax.plot(t, act / MM, color="C3", lw=0.9, label=f"actual v{name}")
        ax.set_ylabel(f"v{name} [mm/s]")
        ax.grid(True, lw=0.4)
        ax.legend(fontsize=8, loc="best")
    axes[0].set_title(f"{title}: desired and actual velocity components")
    axes[1].set_xlabel("time [s]")
    fig.tight_layout()
    written.append(_save(fig, out_dir / "velocity.png", plt))

    # forces ---------------------------------------------------------------------------------
    fig, ax = plt.subplots(figsize=(9, 4.2))
    _mark(ax, metrics)
    ax.plot(t, col(f"{r.controller}.F1"), lw=0.9, label="F1")
    ax.plot(t, col(f"{r.controller}.F2"), lw=0.9, label="F2")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("force [N]")
    ax.set_title(f"{title}: actuator forces")
    ax.grid(True, lw=0.4)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    written.append(_save(fig, out_dir / "forces.png", plt))
    return written


def _save(fig, path: Path, plt) -> Path:
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
