"""Plots of a run (matplotlib, Agg backend, PNG): what a control engineer looks at.

* ``path_xy.png``: desired curve and actual gripper path in the x-y plane [mm], full view
  and a zoom (equal aspect, about 12 mm across) where millimetre deviations show;
* ``deviation.png``: distance to the desired curve and to the moving set-point [mm] over
  time, with the approach and the tracking window marked;
* ``velocity.png``: desired and actual velocity components vx, vy [mm/s] (the report's
  Figs. 6-7), the y scale set by the desired velocity and the actual one from the tracking
  window on: the drop transient of the approach (about 100 mm/s at t = 0.04 s on the
  report's line) is clipped, marked by a triangle at the panel's edge and a note of its peak;
* ``forces.png``: actuator forces F1, F2 [N].

Lengths are converted to millimetres here, once, for display.
"""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np

from ..core.roles import CONTROLLER, GRIPPER, PATH, PLANT, SETPOINT
from ..core.units import MM
from .metrics import cartesian_velocity, extended
from .models import component, has_roles, outputs, trajectory_of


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


#: the figures: file name -> name of its drawing function (see the module docstring)
FIGURES = {"path_xy.png": "_path_xy", "velocity.png": "_velocity", "deviation.png": "_deviation",
           "forces.png": "_forces"}


def plot_all(result, scenario, out_dir: Path, metrics=None, title: Optional[str] = None,
             renderer: Optional["Renderer"] = None) -> list[Path]:
    """Write the PNGs into out_dir; return their paths (none when ``[metrics]`` lacks a role).
    With a started :class:`Renderer` its worker processes draw them."""
    if not has_roles(scenario):
        return []
    if renderer is not None and renderer.pool is not None:
        tasks = [(name, result, scenario, Path(out_dir), metrics, title) for name in FIGURES]
        return renderer.pool.map(_draw_task, tasks, chunksize=1)
    plt, run = _plt(), _Run(result, scenario, metrics, title or scenario.name)  # once for the four figures
    return [_draw(plt, name, run, Path(out_dir)) for name in FIGURES]


def _draw_task(task) -> Path:
    """Draw and write one figure of :data:`FIGURES` (a worker's task)."""
    name, result, scenario, out_dir, metrics, title = task
    return _draw(_plt(), name, _Run(result, scenario, metrics, title or scenario.name), out_dir)


def _draw(plt, name: str, run: "_Run", out_dir: Path) -> Path:
    """Draw figure ``name`` of :data:`FIGURES` of ``run`` and write it into ``out_dir``."""
    return _save(globals()[FIGURES[name]](plt, run), out_dir / name, plt)


class Renderer:
    """Worker processes that draw a run's figures, started before the run.

    Forked (POSIX) before the co-simulation starts, they import matplotlib and draw a first
    figure (its fonts) on the other core while the run goes on, and then draw the figures two
    at a time. That is a gain only with a core to spare: measured side by side on this 2-core
    machine, about 0.7 s less per run when it was otherwise idle, and slower than drawing in
    the process itself while other work loaded both cores. So :meth:`start` forks only when the
    one-minute load average leaves about a core free (below cores - 0.5: a user's
    runs back to back keep it near 1 on their own); otherwise (or without ``fork``) ``pool`` is None
    and :func:`plot_all` draws in this process. Call order: start -> run -> plot_all -> close
    (always, e.g. in a ``finally``).
    """

    def __init__(self, pool) -> None:
        self.pool = pool

    @classmethod
    def start(cls, workers: int = 2) -> "Renderer":
        import multiprocessing
        import os

        cores = os.cpu_count() or 1
        spare = cores >= 2 and os.getloadavg()[0] < cores - 0.5  # about a core free (runs back to back load one)
        if not spare or "fork" not in multiprocessing.get_all_start_methods():
            return cls(None)
        return cls(multiprocessing.get_context("fork").Pool(min(workers, cores), initializer=_warm_up))

    def close(self) -> None:
        if self.pool is not None:
            self.pool.terminate()
            self.pool.join()
            self.pool = None


def _warm_up() -> None:
    """In a worker: Ctrl-C is the parent's to handle; import matplotlib and draw once (fonts)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    plt = _plt()
    fig, ax = plt.subplots(figsize=(2, 2))
    ax.plot([0, 1], [0, 1], label="warm-up")
    ax.legend()
    fig.canvas.draw()
    plt.close(fig)


class _Run:
    """What the figures show of one run: the roles' recorded outputs (port -> array), the
    desired trajectory, the metrics (or None) and the title."""

    def __init__(self, result, scenario, metrics, title: str) -> None:
        self.t = result.time
        self.path, self.controller, self.plant = (outputs(result, scenario, r) for r in (PATH, CONTROLLER, PLANT))
        self.velocity = cartesian_velocity(result, scenario)
        self.trajectory = trajectory_of(component(scenario, PATH))
        self.metrics = metrics
        self.title = title

    def gripper(self) -> tuple[np.ndarray, np.ndarray]:
        """(x, y) [m] of the plant's gripper."""
        return tuple(self.plant[n] for n in GRIPPER)

    def setpoint(self) -> tuple[np.ndarray, np.ndarray]:
        """(x_d, y_d) [m] of the path's set-point."""
        return tuple(self.path[n] for n in SETPOINT)


def _path_xy(plt, run: _Run):
    """Desired curve and gripper path in the x-y plane: full view and a 12 mm zoom."""
    x, y = run.gripper()
    cx, cy = (np.asarray(c) / MM for c in run.trajectory.curve_points(1500))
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
    m = run.metrics
    if m is not None and m.circle_fit:
        c = m.circle_fit
        th = np.linspace(0, 2 * np.pi, 400)
        (fx, fy), (fa, fb) = c["fitted_centre_m"], c["fitted_semi_axes_m"]
        a1.plot((fx + fa * np.cos(th)) / MM, (fy + fb * np.sin(th)) / MM, "--", color="C0", lw=0.8,
                label="fitted ellipse")
    a1.set_title(f"{run.title}: path in the x-y plane")
    a1.legend(fontsize=8, loc="best")
    _zoom(a2, run)
    fig.subplots_adjust(left=0.075, right=0.985, bottom=0.1, top=0.93, wspace=0.25)  # fixed: no layout pass
    return fig


def _zoom(ax, run: _Run) -> None:
    """Zoom on the middle of the tracking window (else of the run), 12 mm across."""
    t, m = run.t, run.metrics
    (x, y), (xd, yd) = run.gripper(), run.setpoint()
    tm = 0.5 * (m.window[0] + m.window[1]) if m is not None else 0.5 * (t[0] + t[-1])
    i = int(np.clip(np.searchsorted(t, tm), 0, t.size - 1))
    zx, zy = x[i] / MM, y[i] / MM
    ax.set_xlim(zx - 6, zx + 6)
    ax.set_ylim(zy - 6, zy + 6)
    ax.plot([xd[i] / MM], [yd[i] / MM], "s", color="C0", ms=5, label=f"set-point at t = {t[i]:.2f} s")
    ax.plot([zx], [zy], "o", color="C3", ms=5, label=f"gripper at t = {t[i]:.2f} s")
    ax.set_title("zoom (12 mm across): millimetres show")
    ax.legend(fontsize=8, loc="best")


def _deviation(plt, run: _Run):
    """Distance to the desired curve and to the moving set-point [mm] over time."""
    t, m = run.t, run.metrics
    (x, y), (xd, yd) = run.gripper(), run.setpoint()
    dev = np.asarray(extended(run.trajectory).distance_to_curve(x, y)) / MM
    err = np.hypot(x - xd, y - yd) / MM
    fig, ax = plt.subplots(figsize=(9, 4.2))
    _mark(ax, m)
    ax.plot(t, dev, color="C3", lw=1.1, label="deviation: distance to the desired curve")
    ax.plot(t, err, color="C0", lw=0.9, ls="--", label="tracking error: distance to the set-point")
    if m is not None:  # millimetres of the tracking window, not the approach, set the scale
        inwin = (t >= m.window[0]) & (t <= m.window[1])
        if inwin.any():
            top = 1.4 * max(dev[inwin].max(), err[inwin].max())
            if np.nanmax(np.r_[dev, err]) > top:
                ax.set_ylim(0.0, top)
                ax.text(0.01, 0.97, "approach clipped", transform=ax.transAxes, fontsize=8, va="top")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("[mm]")
    ax.set_title(f"{run.title}: path deviation" + (f" (max {m.max_path_deviation_mm:.2f} mm in the window)"
                                                  if m is not None else ""))
    ax.grid(True, lw=0.4)
    ax.legend(fontsize=8, loc="best")
    fig.subplots_adjust(left=0.08, right=0.985, bottom=0.12, top=0.92)
    return fig


def _velocity(plt, run: _Run):
    """Desired and actual velocity components vx, vy [mm/s] (the report's Figs. 6-7)."""
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    desired = (run.path["vx_d"], run.path["vy_d"])
    for ax, act, des, name in zip(axes, run.velocity, desired, ("x", "y")):
        _mark(ax, run.metrics)
        ax.plot(run.t, des / MM, color="0.4", lw=1.4, label=f"desired v{name}")
        ax.plot(run.t, act / MM, color="C3", lw=0.9, label=f"actual v{name}")
        _clip_transient(ax, run.t, act / MM, des / MM, run.metrics, f"v{name}")
        ax.set_ylabel(f"v{name} [mm/s]")
        ax.grid(True, lw=0.4)
        ax.legend(fontsize=8, loc="best")
    axes[0].set_title(f"{run.title}: desired and actual velocity components")
    axes[1].set_xlabel("time [s]")
    fig.subplots_adjust(left=0.09, right=0.985, bottom=0.08, top=0.94, hspace=0.08)
    return fig


def _clip_transient(ax, t: np.ndarray, act: np.ndarray, des: np.ndarray, m, name: str) -> None:
    """Let the desired velocity and the actual one from the tracking window on set the y
    scale [mm/s], not the approach's transient; a clipped peak gets a triangle at the edge
    and a note with its value and time. Nothing without a tracking window (no metrics)."""
    if m is None:
        return
    later = t >= m.window[0]
    if not later.any():
        return
    shown = np.r_[des, act[later]]
    lo, hi = float(np.nanmin(shown)), float(np.nanmax(shown))
    pad = max(0.15 * (hi - lo), 1.0)
    lo, hi = lo - pad, hi + pad
    out = (act < lo) | (act > hi)
    if not out.any():
        return
    ax.set_ylim(lo, hi)
    notes = []
    for side, idx in (("top", int(np.argmax(act))), ("bottom", int(np.argmin(act)))):
        v = float(act[idx])
        if (side == "top" and v > hi) or (side == "bottom" and v < lo):
            ax.plot([t[idx]], [hi if side == "top" else lo], "^" if side == "top" else "v", color="C3", ms=7,
                    clip_on=False, zorder=6)
            notes.append(f"{v:+.0f} mm/s at t = {t[idx]:.2f} s")
    ax.text(0.03, 0.96, f"{name} clipped: " + ", ".join(notes) + " (approach transient)",
            transform=ax.transAxes, fontsize=8, va="top", color="C3", zorder=7,
            bbox=dict(fc="white", ec="none", alpha=0.85, pad=1.5))


def _forces(plt, run: _Run):
    """The controller's actuator forces [N]."""
    fig, ax = plt.subplots(figsize=(9, 4.2))
    _mark(ax, run.metrics)
    for port in CONTROLLER.outputs:
        ax.plot(run.t, run.controller[port], lw=0.9, label=port)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("force [N]")
    ax.set_title(f"{run.title}: actuator forces")
    ax.grid(True, lw=0.4)
    ax.legend(fontsize=8, loc="best")
    fig.subplots_adjust(left=0.08, right=0.985, bottom=0.12, top=0.92)
    return fig


def _save(fig, path: Path, plt) -> Path:
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
