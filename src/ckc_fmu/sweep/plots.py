"""Figures of a sweep: the metric against one swept parameter, a heat map over two, and
scatter plots and histograms for random / latin-hypercube samples (and grids of more axes).

Diverged runs are drawn as red crosses (in a heat map: the cell marked "div."), failed runs
as grey crosses ("fail"): they have no metric, but where they are is the answer to a
stability question.
"""
from __future__ import annotations

import math
from pathlib import Path

from .spec import Sweep

METRIC = "max_path_deviation_mm"
LABELS = {"max_path_deviation_mm": "max path deviation [mm]", "rms_path_deviation_mm": "rms path deviation [mm]",
          "velocity_ratio": "velocity ratio", "max_tracking_error_mm": "max tracking error [mm]"}


def plot_sweep(sweep: Sweep, rows: list[dict], out: Path) -> list[Path]:
    """Write the sweep's figures into ``out``; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    if not rows:
        return []
    numeric = [a.key for a in sweep.axes if all(_is_number(r[a.key]) for r in rows)]
    if sweep.mode == "grid" and len(sweep.axes) == 1:
        return [_line(sweep.axes[0].key, rows, out / "sweep_metric.png")]
    if sweep.mode == "grid" and len(sweep.axes) == 2:
        return [_heatmap(sweep, rows, out / "sweep_heatmap.png")]
    return [_scatter(numeric, rows, out / "sweep_scatter.png"), _histograms(rows, out / "sweep_histograms.png")]


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _finite(v) -> bool:
    return isinstance(v, float) and math.isfinite(v)


def _line(key: str, rows: list[dict], path: Path) -> Path:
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
    axes[-1].set_xlabel(key)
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


def _heatmap(sweep: Sweep, rows: list[dict], path: Path) -> Path:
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
    im = ax.imshow(np.log10(grid), origin="lower", cmap="viridis", aspect="auto")
    fig.colorbar(im, ax=ax, label=f"log10 {LABELS[METRIC]}")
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
    ax.set_xlabel(kx)
    ax.set_ylabel(ky)
    ax.set_title(f"{sweep.name}: {LABELS[METRIC]} (div. = diverged)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _scatter(keys: list[str], rows: list[dict], path: Path) -> Path:
    import matplotlib.pyplot as plt

    n = max(1, len(keys))
    fig, axes = plt.subplots(1, n, figsize=(4 * n, 3.6), squeeze=False)
    for ax, key in zip(axes[0], keys):
        ok = [r for r in rows if r["status"] == "ok" and _finite(r[METRIC])]
        ax.plot([r[key] for r in ok], [r[METRIC] for r in ok], ".", color="C0", label="ok")
        _mark_bad(ax, rows, key, None)
        ax.set_xlabel(key)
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
        ax.hist([r[metric] for r in ok if _finite(r[metric])], bins=max(5, min(40, len(ok) // 5 or 5)), color="C0")
        ax.set_xlabel(LABELS[metric])
        ax.set_ylabel("runs")
    bad = len(rows) - len(ok)
    fig.suptitle(f"{len(ok)} runs ok" + (f", {bad} diverged or failed (not shown)" if bad else ""))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
