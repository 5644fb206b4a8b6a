"""Several runs side by side: their paths and deviations overlaid, and a metrics table.

Runs compare when they follow the same desired path (every parameter of their
:class:`~ckc_fmu.core.paths.PathSpec`, its curve's included, and the start point equal); they may differ in anything else (gains, gravity
feed-forward, plant, algorithm, step, the tool that ran them). Runs whose paths differ are
refused with an :class:`InputError` naming the parameters that differ.

The table has one column per run and one row per value of the runs' ``metrics.json``: the
run (scenario, algorithm, step, completed, wall time, real-time factor), then what differs
between the runs (:func:`differences`: the stop time, each component's model and every
parameter ``<instance>.<parameter>`` whose value is not the same in all runs), every
number of its ``metrics`` (``circle_fit.*`` flattened) and of its ``timing`` (real-time
runs), and its error, formatted ``.6g``; a value a run lacks is "—".
The figure (PNG): the x-y paths [mm] full size and in a zoom of a few millimetres on the
middle of the tracking window, and the deviation (distance to the desired curve, the
metrics' own measure) over time. Each run has its own colour, line style and marker (runs
that coincide stay visible), the desired path is drawn beneath them, and the legend names
what differs (``label: kp1=2000``).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np

from ..core.errors import InputError
from ..core.roles import GRIPPER, PLANT
from ..core.units import MM

#: rows taken from metrics.json's top level, in table order
RUN_KEYS = ("scenario", "algorithm", "step_s", "completed", "wall_time_s", "real_time_factor")
#: metrics.json ``metrics`` keys that are not results (bookkeeping of the window)
#: metrics that are tables (flattened into table.key rows when present)
_TABLES = ("circle_fit",)
_SKIP = ("notes",)
MISSING = "—"
#: experiment values that may differ between runs of one path (beside RUN_KEYS' algorithm, step)
_EXPERIMENT = ("stop_s",)
#: per run: (line style, marker); the colour is C<i>
STYLES = (("-", "o"), ("--", "s"), ("-.", "^"), (":", "D"), ((0, (5, 1, 1, 1)), "v"), ((0, (1, 1)), "P"))
#: at most this many differing values named in a legend entry
LEGEND_DIFFS = 3


def path_of(run) -> dict:
    """The values that define a run's desired path: its PathSpec's parameters and the start point [m]."""
    out = run.trajectory.spec.parameters()
    out["start point"] = tuple(round(v, 12) for v in run.trajectory.start_point)
    return out


def check_same_path(runs: Sequence, labels: Sequence[str]) -> None:
    """InputError naming each path parameter that differs between the runs (with its values)."""
    paths = [path_of(r) for r in runs]
    keys = list(dict.fromkeys(k for p in paths for k in p))  # runs of other kinds have other curve fields
    diff = [k for k in keys if any(p.get(k, MISSING) != paths[0].get(k, MISSING) for p in paths[1:])]
    if diff:
        what = "; ".join(f"{k}: " + ", ".join(f"{p.get(k, MISSING)!r} ({lab})" for p, lab in zip(paths, labels))
                         for k in diff)
        raise InputError(f"the runs follow different paths, cannot compare them: {what}")


def cell(value) -> str:
    """A table cell: numbers as .6g, True/False, strings as they are, None as '—'."""
    if value is None:
        return MISSING
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return format(value, ".6g")
    if isinstance(value, (list, tuple)) and all(isinstance(v, (int, float)) for v in value):
        return " .. ".join(cell(float(v)) for v in value)
    return str(value)


def flat_metrics(info: dict) -> dict:
    """metrics.json's ``metrics`` flattened: {name: value}, nested tables as 'table.key' (numbers only)."""
    out = {}
    for k, v in (info.get("metrics") or {}).items():
        if k in _SKIP:
            continue
        if isinstance(v, dict):
            out.update({f"{k}.{kk}": vv for kk, vv in v.items() if isinstance(vv, (int, float))})
        elif k not in _TABLES:  # a metric without a value (null: e.g. no tracking window) is a cell
            out[k] = v
    return out


def _settings(run) -> dict:
    """What a run was run with, by row name: the experiment, each component's model and
    parameter values (recorded, else the model's start values)."""
    from .rundir import parameters

    out = {k: run.info.get(k) for k in RUN_KEYS[1:3] + _EXPERIMENT}
    for inst, comp in run.components.items():
        out[f"{inst}.model"] = comp.get("model")
        for name, value in parameters(comp).items():
            out[f"{inst}.{name}"] = value
    return out


def differences(runs: Sequence) -> list[tuple[str, list[str]]]:
    """(name, one cell per run) of every setting (:func:`_settings`) that is not the same in
    all runs, in the first run's order (a setting a run lacks is "—")."""
    settings = [_settings(r) for r in runs]
    names = list(dict.fromkeys(k for s in settings for k in s))
    return [(k, [cell(s.get(k)) for s in settings]) for k in names
            if len({cell(s.get(k)) for s in settings}) > 1]


def legend_labels(runs: Sequence, labels: Sequence[str]) -> list[str]:
    """Each run's label and what differs in it (``label: kp1=2000, ...``), parameter names
    without their instance when that stays unambiguous."""
    diff = [(k, cells) for k, cells in differences(runs)]
    short = [k.split(".", 1)[-1] for k, _ in diff]
    names = [s if short.count(s) == 1 else k for (k, _), s in zip(diff, short)]
    out = []
    for i, lab in enumerate(labels):
        items = [f"{n}={cells[i]}" for n, (_, cells) in zip(names, diff)]
        more = len(items) - LEGEND_DIFFS
        text = ", ".join(items[:LEGEND_DIFFS]) + (f", +{more} more" if more > 0 else "")
        out.append(f"{lab}: {text}" if text else lab)
    return out


def table(runs: Sequence) -> list[tuple[str, list[str]]]:
    """(row name, one cell per run) for the run keys, the settings that differ and the union
    of the runs' metrics."""
    rows = [(k, [cell(r.info.get(k)) for r in runs]) for k in RUN_KEYS]
    shown = set(RUN_KEYS)
    rows += [(k, cells) for k, cells in differences(runs) if k not in shown]
    metrics = [flat_metrics(r.info) for r in runs]
    names = list(dict.fromkeys(k for m in metrics for k in m))
    rows += [(f"metrics.{k}", [cell(m.get(k)) for m in metrics]) for k in names]
    timing = [r.info.get("timing") or {} for r in runs]
    names = list(dict.fromkeys(k for tm in timing for k, v in tm.items() if isinstance(v, (int, float))))
    rows += [(f"timing.{k}", [cell(tm.get(k)) for tm in timing]) for k in names]
    if any("error" in r.info for r in runs):
        rows.append(("error", [cell(r.info.get("error")) for r in runs]))
    return rows


def markdown(rows, labels: Sequence[str]) -> str:
    """The table as Markdown (one column per run)."""
    esc = [str(v).replace("|", "\\|") for v in labels]
    lines = ["| | " + " | ".join(esc) + " |", "|---|" + "---|" * len(labels)]
    lines += ["| " + name + " | " + " | ".join(c.replace("|", "\\|") for c in cells) + " |" for name, cells in rows]
    return "\n".join(lines) + "\n"


def text(rows, labels: Sequence[str], limit: int = 40) -> str:
    """The table as aligned plain text for the terminal (long cells cut at ``limit`` characters)."""
    def cut(s: str) -> str:
        return s if len(s) <= limit else s[:limit - 1] + "…"

    body = [("", list(labels))] + [(n, [cut(c) for c in cs]) for n, cs in rows]
    w0 = max(len(n) for n, _ in body)
    ws = [max(len(cs[i]) for _, cs in body) for i in range(len(labels))]
    return "\n".join("  " + n.ljust(w0) + "  " + "  ".join(c.rjust(w) for c, w in zip(cs, ws)) for n, cs in body)


def deviation(run) -> np.ndarray:
    """Distance [m] of the run's gripper to the desired curve at every row (the metrics' measure)."""
    from .metrics import extended

    x, y = (run.column(PLANT.name, n) for n in GRIPPER)
    return np.atleast_1d(extended(run.trajectory).distance_to_curve(x, y))


def _window(run) -> tuple[float, float]:
    w = (run.info.get("metrics") or {}).get("window")
    if isinstance(w, (list, tuple)) and len(w) == 2:
        return float(w[0]), float(w[1])
    t0 = float(run.info.get("start_s", run.time[0]))
    return t0 + run.trajectory.t_approach, t0 + run.trajectory.t_end


def plot(runs: Sequence, labels: Sequence[str], out: Path) -> Path:
    """The comparison figure (x-y full, x-y zoom [mm], deviation over time [mm]) as ``out``."""
    fig = figure(runs, labels)
    try:
        fig.savefig(out)
    except OSError as exc:
        raise InputError(f"{out}: cannot write the figure ({exc.strerror or exc})") from None
    return out


def figure(runs: Sequence, labels: Sequence[str]):
    """The comparison figure (a matplotlib Figure, not drawn): panels full x-y, zoom, deviation."""
    from matplotlib.figure import Figure

    names = legend_labels(runs, labels)
    entries = len(runs) + 2                                  # the runs, the desired path, the window
    ncol = min(entries, 2 if max(map(len, names)) > 45 else 4)
    legend_h = 0.24 * math.ceil(entries / ncol) + 0.15         # [in] below the panels, hiding none
    fig = Figure(figsize=(14, 4.8 + legend_h), dpi=100)
    a_full, a_zoom, a_dev = fig.subplots(1, 3, gridspec_kw={"width_ratios": (1, 1, 1.5)})
    traj = runs[0].trajectory
    cx, cy = (np.asarray(c) / MM for c in traj.curve_points(1500))
    devs = [deviation(r) for r in runs]
    for ax in (a_full, a_zoom):  # beneath the runs: a wide light band, never hiding one
        ax.plot(cx, cy, "-", color="0.75", lw=3.0, zorder=1, solid_capstyle="butt", label="desired path")
    count = len(runs)
    for i, (r, lab, dev) in enumerate(zip(runs, names, devs)):
        ls, marker = STYLES[i % len(STYLES)]
        # markers at equal distances along each line, shifted per run so that coinciding runs show each
        style = dict(ls=ls, marker=marker, color=f"C{i}", lw=1.2, ms=5, mfc="none", mew=1.1,
                     markevery=(0.1 * i / count, 0.1), zorder=2 + i)
        x, y = (r.column(PLANT.name, n) / MM for n in GRIPPER)
        for ax in (a_full, a_zoom):
            ax.plot(x, y, label=lab, **style)
        a_dev.plot(r.time, dev / MM, label=lab, **style)
    _zoom(a_zoom, runs, devs)
    a_full.set_aspect("equal", adjustable="datalim")
    a_full.set_title("x-y path", fontsize=10)
    for ax in (a_full, a_zoom):
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
    a_dev.set_xlabel("time [s]")
    a_dev.set_ylabel("deviation [mm]")
    a_dev.set_title("distance to the desired curve", fontsize=10)
    w0, w1 = _window(runs[0])
    a_dev.axvspan(w0, w1, color="#e6f0ff", lw=0, label="tracking window")
    _clip_approach(a_dev, runs, devs)
    for ax in (a_full, a_zoom, a_dev):
        ax.grid(True, lw=0.4)
    handles, texts = a_full.get_legend_handles_labels()
    window = a_dev.get_legend_handles_labels()
    fig.legend(handles + window[0][-1:], texts + window[1][-1:], loc="lower center", ncol=ncol, fontsize=9,
               frameon=False)
    fig.tight_layout(rect=(0.0, legend_h / (4.8 + legend_h), 1.0, 1.0))
    return fig


def _zoom(ax, runs, devs) -> None:
    """A square window on the set-point at the middle of the first run's tracking window,
    wide enough for the largest deviation there (12 mm across at least, 60 mm at most)."""
    w0, w1 = _window(runs[0])
    tm = 0.5 * (w0 + min(w1, float(runs[0].time[-1])))
    t0 = float(runs[0].info.get("start_s", runs[0].time[0]))
    zx, zy = (v / MM for v in runs[0].trajectory.evaluate(tm - t0)[:2])
    inwin = [d[(r.time >= w0) & (r.time <= w1)] for r, d in zip(runs, devs)]
    peak = max((float(d.max()) for d in inwin if d.size), default=0.0) / MM
    half = min(30.0, max(6.0, math.ceil(1.3 * peak)))
    ax.set_xlim(zx - half, zx + half)
    ax.set_ylim(zy - half, zy + half)
    ax.set_aspect("equal", adjustable="box")
    ax.set_title(f"zoom, {2 * half:g} mm across (set-point at t = {tm:.2f} s)", fontsize=10)


def _clip_approach(ax, runs, devs) -> None:
    """Let the tracking window's millimetres set the deviation scale, not the approach."""
    w0, w1 = _window(runs[0])
    inwin = [d[(r.time >= w0) & (r.time <= w1)] for r, d in zip(runs, devs)]
    top = max((float(d.max()) for d in inwin if d.size), default=0.0) / MM
    if top > 0 and max(float(d.max()) for d in devs) / MM > 1.4 * top:
        ax.set_ylim(0.0, 1.4 * top)
        ax.text(0.01, 0.97, "approach clipped", transform=ax.transAxes, fontsize=8, va="top")


def compare(runs: Sequence, labels: Sequence[str], out: Path) -> tuple[Path, Path, str]:
    """Check the paths, write the figure ``out`` and the table beside it (``out`` with .md);
    return (figure, table file, terminal table)."""
    if len(runs) != len(labels):
        raise InputError(f"--labels: {len(labels)} labels for {len(runs)} runs")
    check_same_path(runs, labels)
    rows = table(runs)
    md_path = Path(out).with_suffix(".md")
    plot(runs, labels, Path(out))
    folders = "\n".join(f"- {lab}: `{r.folder}`" for r, lab in zip(runs, labels))
    try:
        md_path.write_text(f"# Comparison of {len(runs)} runs\n\n{folders}\n\n{markdown(rows, labels)}",
                           encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{md_path}: cannot write the table ({exc.strerror or exc})") from None
    return Path(out), md_path, text(rows, labels)
