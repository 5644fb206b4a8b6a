"""Figures of a sweep: the metric against one swept parameter, a heat map over two, and
scatter plots and histograms for random / latin-hypercube samples (and grids of more axes).

Diverged runs are drawn as red crosses (in a heat map: the cell marked "div."), failed runs
as grey crosses ("fail"): they have no metric, but where they are is the answer to a
stability question. A swept parameter's axis is labelled with its unit (``units``: key ->
the unit of the FMU's variable, :func:`units_of`); histograms have outlined bars.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping, Optional

from .spec import Sweep

METRIC = "max_path_deviation_mm"
LABELS = {"max_path_deviation_mm": "max path deviation [mm]", "rms_path_deviation_mm": "rms path deviation [mm]",
          "velocity_ratio": "velocity ratio [1] (actual / desired speed)",
          "max_tracking_error_mm": "max tracking error [mm]"}
#: units shown as they are named in the FMUs' UnitDefinitions except the dimensionless one
_NO_UNIT = ("", "1")


def units_of(keys, fmus: Mapping[str, Path]) -> dict[str, str]:
    """The unit of each swept ``instance.parameter`` as its FMU's model description declares
    it (``fmus``: instance -> FMU file); "" for a dimensionless one or one without a unit."""
    from fmpy import read_model_description

    units, mds = {}, {}
    for key in keys:
        inst, name = key.split(".", 1)
        if inst not in fmus:
            units[key] = ""
            continue
        if inst not in mds:
            mds[inst] = {v.name: v for v in read_model_description(str(fmus[inst])).modelVariables}
        v = mds[inst].get(name)
        unit = (v.unit or (v.declaredType.unit if v.declaredType is not None else None)) if v is not None else None
        units[key] = "" if unit in (None, *_NO_UNIT) else unit
    return units


def axis_label(key: str, units: Optional[Mapping[str, str]]) -> str:
    """``instance.parameter [unit]`` (no brackets without a unit)."""
    unit = (units or {}).get(key, "")
    return f"{key} [{unit}]" if unit else key


def plot_sweep(sweep: Sweep, rows: list[dict], out: Path, units: Optional[Mapping[str, str]] = None) -> list[Path]:
    """Write the sweep's figures into ``out``; returns their paths. ``units``: swept key -> unit
    (:func:`units_of`) for the axis labels."""
    import matplotlib

    matplotlib.use("Agg")
    if not rows:
        return []
    numeric = [a.key for a in sweep.axes if all(_is_number(r[a.key]) for r in rows)]
    if sweep.mode == "grid" and len(sweep.axes) == 1:
        return [_line(sweep.axes[0].key, rows, out / "sweep_metric.png", units)]
    if sweep.mode == "grid" and len(sweep.axes) == 2:
        return [_heatmap(sweep, rows, out / "sweep_heatmap.png", units)]
    return [_scatter(numeric, rows, out / "sweep_scatter.png", units), _histograms(rows, out / "sweep_histograms.png")]


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _finite(v) -> bool:
    return isinstance(v, float) and math.isfinite(v)


def _line(key: str, rows: list[dict], path: Path, units=None) -> Path:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    rows = sorted(rows, key=lambda r: r[key])
    for ax, metric in zip(axes, (METRIC, "velocity_ratio")):
        ok = [r for r in rows if r["status"] == "ok" and _finite(r[metric])]
        ax.plot([r[key] for r in ok], [r[metric] for r in ok], "o-", color="C0", label="ok")
        _mark_bad(ax, rows, key, None)
        ax.set_ylabel(LABELS[metric])
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel(axis_label(key, units))
    fig.suptitle(f"{METRIC} against {key}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _mark_bad(ax, rows: list[dict], xkey: str, ykey) -> None:
    """Crosses for diverged (red) and failed (grey) runs, at the top of the axis when ykey is None."""
    for status, color in (("diverged", "red"), ("failed", "grey")):
        bad = [r for r in rows if r["status"] == status]
        if not bad:
            continue
        ys = [r[ykey] for r in bad] if ykey else [1.0] * len(bad)
        kw = {"transform": ax.get_xaxis_transform()} if ykey is None else {}
        ax.plot([r[xkey] for r in bad], ys, "x", color=color, ms=9, mew=2, clip_on=False, label=status, **kw)


def _heatmap(sweep: Sweep, rows: list[dict], path: Path, units=None) -> Path:
    import matplotlib.pyplot as plt
    import numpy as np

    kx, ky = sweep.axes[1].key, sweep.axes[0].key
    xs, ys = list(sweep.axes[1].values), list(sweep.axes[0].values)
    grid = np.full((len(ys), len(xs)), np.nan)
    marks = {}
    for r in rows:
        i, j = ys.index(r[ky]), xs.index(r[kx])
        if r["status"] == "ok" and _finite(r[METRIC]):
            grid[i, j] = r[METRIC]
        else:
            marks[(i, j)] = "div." if r["status"] == "diverged" else "fail"
    fig, ax = plt.subplots(figsize=(min(12.0, 0.75 * len(xs) + 3), min(8.0, 0.6 * len(ys) + 2)))
    from matplotlib.colors import LogNorm

    finite = np.isfinite(grid) & (grid > 0)
    norm = LogNorm(float(grid[finite].min()), float(grid[finite].max())) if finite.any() else None
    im = ax.imshow(grid, origin="lower", cmap="viridis", aspect="auto", norm=norm)
    cb = fig.colorbar(im, ax=ax, label=f"{LABELS[METRIC]}, log scale")
    from matplotlib.ticker import FuncFormatter

    plain = FuncFormatter(lambda v, _: f"{v:g}")  # 2, 3, 5 rather than 2x10^0
    cb.ax.yaxis.set_major_formatter(plain)
    cb.ax.yaxis.set_minor_formatter(plain)
    middle = np.nanmean(np.log10(grid)) if np.isfinite(grid).any() else 0.0
    for i in range(len(ys)):
        for j in range(len(xs)):
            v = grid[i, j]
            text = marks.get((i, j)) or (f"{v:.3g}" if np.isfinite(v) else "")
            color = "red" if (i, j) in marks else ("black" if np.log10(v) > middle else "white")
            ax.text(j, i, text, ha="center", va="center", fontsize=7, color=color,
                    fontweight="bold" if (i, j) in marks else None)
    ax.set_xticks(range(len(xs)), [f"{v:g}" if _is_number(v) else str(v) for v in xs], rotation=45, ha="right")
    ax.set_yticks(range(len(ys)), [f"{v:g}" if _is_number(v) else str(v) for v in ys])
    ax.set_xlabel(axis_label(kx, units))
    ax.set_ylabel(axis_label(ky, units))
    ax.set_title(f"{sweep.name}: {LABELS[METRIC]} (div. = diverged)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _scatter(keys: list[str], rows: list[dict], path: Path, units=None) -> Path:
    import matplotlib.pyplot as plt

    n = max(1, len(keys))
    fig, axes = plt.subplots(1, n, figsize=(4 * n, 3.6), squeeze=False)
    for ax, key in zip(axes[0], keys):
        ok = [r for r in rows if r["status"] == "ok" and _finite(r[METRIC])]
        ax.plot([r[key] for r in ok], [r[METRIC] for r in ok], ".", color="C0", label="ok")
        _mark_bad(ax, rows, key, None)
        ax.set_xlabel(axis_label(key, units))
        ax.set_ylabel(LABELS[METRIC])
        ax.grid(alpha=0.3)
    axes[0][0].legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _histograms(rows: list[dict], path: Path) -> Path:
    import matplotlib.pyplot as plt

    metrics = (METRIC, "rms_path_deviation_mm", "velocity_ratio")
    fig, axes = plt.subplots(1, len(metrics), figsize=(4 * len(metrics), 3.4))
    ok = [r for r in rows if r["status"] == "ok"]
    for ax, metric in zip(axes, metrics):
        values = [r[metric] for r in ok if _finite(r[metric])]
        ax.hist(values, bins=max(5, min(40, len(ok) // 5 or 5)), color="C0", edgecolor="0.15", linewidth=0.7)
        if not values:
            ax.text(0.5, 0.5, "no value in any run\n(e.g. runs shorter than the tracking window)",
                    transform=ax.transAxes, ha="center", va="center", fontsize=8)
        ax.set_xlabel(LABELS[metric])
        ax.set_ylabel("runs [count]")
        ax.grid(axis="y", alpha=0.3)
    bad = len(rows) - len(ok)
    fig.suptitle(f"{len(ok)} runs ok" + (f", {bad} diverged or failed (not shown)" if bad else ""))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
