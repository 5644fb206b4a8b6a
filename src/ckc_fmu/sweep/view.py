"""A sweep folder as a page (``ckc-fmu view SWEEP_DIR``): the runs table, the metric over the
swept parameters (a heat map for a two-parameter grid, else against the first parameter),
and, for a run kept with ``--keep-results`` (``runs/<id>/results.csv``), a link to its run
page, built when opened from the sweep's own definition: its scenario with that run's values.
"""
from __future__ import annotations

import functools
import json
import math
from pathlib import Path

import numpy as np

from ..analysis import rundir
from ..analysis.view import page
from ..core.errors import InputError
from ..core.fmitypes import major
from ..core.roles import ROLES
from . import table as runs_table
from .plots import LABELS, METRIC


def _text(v) -> str:
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.6g}"
    return "" if v is None else str(v)


def _plot(keys: list[str], rows: list[dict], mode: str) -> dict | None:
    numeric = [k for k in keys if all(isinstance(r.get(k), (int, float)) and not isinstance(r.get(k), bool)
                                      for r in rows)]
    if not numeric or not rows:
        return None
    zname = LABELS.get(METRIC, METRIC)
    z = [r.get(METRIC) if isinstance(r.get(METRIC), float) and math.isfinite(r[METRIC]) else None for r in rows]
    if mode == "grid" and len(keys) == 2 and len(numeric) == 2:
        xs, ys = sorted({r[numeric[0]] for r in rows}), sorted({r[numeric[1]] for r in rows})
        grid = [[None] * len(xs) for _ in ys]
        for r, v in zip(rows, z):
            grid[ys.index(r[numeric[1]])][xs.index(r[numeric[0]])] = v
        return {"kind": "heatmap", "x": xs, "y": ys, "z": grid, "xname": numeric[0], "yname": numeric[1],
                "zname": zname}
    order = sorted(range(len(rows)), key=lambda i: rows[i][numeric[0]])
    return {"kind": "scatter", "x": [rows[i][numeric[0]] for i in order], "z": [z[i] for i in order],
            "xname": numeric[0], "zname": zname}


def pages(folder: Path, resolve_model=None) -> dict:
    """URL path -> callable returning HTML: ``/`` the sweep, ``/runs/<id>/`` each kept run."""
    try:
        definition = json.loads((folder / "sweep.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError(f"{folder / 'sweep.json'}: not readable ({exc})") from None
    rows = runs_table.read(folder / "runs.csv")
    keys = [a["key"] for a in definition.get("axes", [])]
    head = ["run"] + keys + ["status", METRIC, "error"]
    kept = {r["run"]: folder / "runs" / f"{r['run']:05d}" for r in rows
            if (folder / "runs" / f"{r['run']:05d}" / "results.csv").is_file()}
    data = {"title": f"sweep {definition.get('name', folder.name)}: {len(rows)} runs", "live": False,
            "rows": None, "source": str(folder / "sweep.json"),
            "metrics": [["scenario", str(definition.get("scenario", ""))], ["mode", str(definition.get("mode", ""))],
                        ["runs", f"{len(rows)} recorded of {definition.get('runs', '?')}"],
                        ["runs kept (--keep-results)", str(len(kept))]],
            "sweep": {"head": head, "rows": [[_text(r.get(k)) for k in head] for r in rows],
                      "links": [f"runs/{r['run']}/" if r["run"] in kept else None for r in rows],
                      "plot": _plot(keys, rows, definition.get("mode", ""))}}
    out = {"/": lambda: page.html(data)}
    for run_id, where in kept.items():
        out[f"/runs/{run_id}/"] = (lambda run_id=run_id, where=where:
                                   page.html(page.run_page(kept_run(folder, definition, run_id, where, resolve_model))))
    return out


def _sweep_file(folder: Path, definition: dict) -> Path | None:
    """The sweep file sweep.json names: as recorded (absolute, or relative to the current folder),
    else relative to the folder the sweep was started from (``results/<name>``: two levels up).
    Which one it is matters not: :func:`kept_run` compares its definition and base digest."""
    recorded = Path(definition.get("sweep_file") or "")
    if not recorded.name:
        return None
    above = [] if recorded.is_absolute() else [p / recorded for p in folder.resolve().parents[:2]]
    return next((p for p in (recorded, *above) if p.is_file()), None)


def kept_run(folder: Path, definition: dict, run_id: int, where: Path, resolve_model) -> rundir.Run:
    """A run kept by the sweep, read back with the components its run had (the sweep's scenario
    with that run's parameter values); InputError if the sweep file is gone or changed."""
    from ..cosim import scenario as scen
    from . import spec

    sweep_file = _sweep_file(folder, definition)
    if sweep_file is None:
        raise InputError(f"{folder / 'sweep.json'}: its sweep file {definition.get('sweep_file', '')} is gone: "
                         f"the kept run {run_id} cannot be drawn with its own parameters")
    ran = (definition.get("experiment") or {}).get("fmi")
    if ran and resolve_model is not None:  # the builds of the FMI version it ran (sweep --fmi 3)
        resolve_model = functools.partial(resolve_model, fmi=major(ran.split(",")[0]))
    sweep = spec.load(sweep_file, resolve_model)
    now = sweep.definition()
    if now.get("axes") != definition.get("axes") or run_id >= len(sweep.runs):
        raise InputError(f"{sweep_file}: changed since the sweep ran (its axes differ from sweep.json)")
    if now.get("base") != definition.get("base"):
        what = ("its FMUs are not the files the sweep ran (rebuilt since)" if now.get("fmus") != definition.get("fmus")
                else f"its scenario {sweep.scenario_file} or experiment changed since the sweep ran")
        raise InputError(f"{sweep_file}: {what}: the base digest differs from {folder / 'sweep.json'}'s, so the "
                         f"kept run {run_id} cannot be drawn with its own parameters (run the sweep again to see "
                         f"its runs)")
    s = scen.load(sweep.scenario_file, sweep.run_overrides(run_id), resolve_model=resolve_model)
    components = {c.name: {"model": c.model, "parameters": c.parameter_values()} for c in s.components}
    roles = {r: getattr(s.metrics, r) for r in ROLES}
    columns, data = rundir.read_csv(where / "results.csv")
    robot, trajectory = rundir.robot_and_path(where, components, roles)
    info = {"scenario": f"{definition.get('name', '')} run {run_id}", "completed": bool(np.isfinite(data).all())}
    values = ", ".join(f"{k}={v!r}" for k, v in sweep.runs[run_id])
    return rundir.Run(where, info, columns, data, roles, components, robot, trajectory,
                      f"{sweep_file} run {run_id} ({values})")
