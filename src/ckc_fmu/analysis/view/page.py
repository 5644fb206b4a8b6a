"""The data and the HTML of the run page (``ckc-fmu view``, ``ckc-fmu run --live``).

The page is one HTML document: Plotly's JavaScript (from the ``plotly`` Python package, never
a CDN), the page's own glue (``view.js``, ``view.css`` beside this module) and the run as JSON.
Everything the page draws is computed here, in Python, with the functions the PNG figures
and ``animate`` use, so the page shows the same numbers:

* ``series(...)``: per recorded row, the gripper and set-point [mm], the distance to the
  desired curve and to the set-point [mm], the actual and desired velocity components [mm/s],
  the forces [N] and the mechanism's pose (:func:`ckc_fmu.analysis.animate.geometry`, the core
  forward kinematics of the recorded l1, l2 with the run's robot constants) [mm];
* ``run_page(run)``: those series for a whole run folder, every recorded column (SI) for the
  free plot, the desired curve, the metrics table;
* ``html(data)``: the page itself. A live page (``data["live"]``) starts from the rows so far
  and appends what the server pushes (:mod:`.server`).
"""
from __future__ import annotations

import json
import math
from importlib import resources
from typing import Mapping, Optional, Sequence

import numpy as np

from ...core.errors import CkcError, InputError
from ...core.roles import CONTROLLER, GRIPPER, PATH, PLANT, SETPOINT
from ...core.units import MM
from ..animate import geometry
from ..metrics import cartesian_velocity_of, extended

#: points of the desired curve drawn
CURVE_POINTS = 1500


def _col(columns: Sequence[str], data: np.ndarray, roles: Mapping, role, name: str) -> Optional[np.ndarray]:
    inst = roles.get(role.name)
    key = f"{inst}.{name}"
    return data[:, columns.index(key)] if inst is not None and key in columns else None


def json_floats(a) -> list:
    """A JSON list of floats (non-finite values as null, which Plotly draws as gaps)."""
    a = np.asarray(a, dtype=float)
    if np.isfinite(a).all():
        return a.tolist()
    return [v if math.isfinite(v) else None for v in a.tolist()]


def _nested(a, digits: int) -> list:
    """Nested JSON lists of an array rounded to ``digits`` decimals (non-finite values as null)."""
    a = np.asarray(a, dtype=float)
    out = np.round(a, digits).astype(object)
    out[~np.isfinite(a)] = None
    return out.tolist()


def series(columns: Sequence[str], data: np.ndarray, roles: Mapping, robot, trajectory, curve=None) -> dict:
    """What the page draws of recorded rows ``data`` (rows, columns) [SI], as JSON-able lists.

    Works on any slice of rows (the live page gets them in batches): every value of a row
    depends on that row only. Keys: t [s]; x, y (gripper) and xd, yd (set-point) [mm]; dev
    (distance to the desired curve) and err (to the set-point) [mm]; vx, vy, vxd, vyd [mm/s];
    F1, F2 [N]; grip (n, 2), bodies (n, 2, 2) [mm] and stroke (n, 2) [1] of the mechanism.
    Series whose columns the run did not record are left out. ``curve``: the trajectory the
    deviation is measured to (:func:`ckc_fmu.analysis.metrics.extended`; made here if not given:
    a caller that asks for many batches makes it once)."""
    t = data[:, 0]
    out: dict = {"t": json_floats(t)}
    x, y, l1, l2, l1d, l2d = (_col(columns, data, roles, PLANT, n) for n in ("x", "y", "l1", "l2", "l1_dot", "l2_dot"))
    out["x"], out["y"] = json_floats(x / MM), json_floats(y / MM)
    curve = extended(trajectory) if curve is None else curve
    out["dev"] = json_floats(np.asarray(curve.distance_to_curve(x, y)) / MM)
    xd, yd = (_col(columns, data, roles, PATH, n) for n in SETPOINT)
    if xd is not None and yd is not None:
        out["xd"], out["yd"] = json_floats(xd / MM), json_floats(yd / MM)
        out["err"] = json_floats(np.hypot(x - xd, y - yd) / MM)
    try:
        vx, vy = cartesian_velocity_of(l1, l2, l1d, l2d, robot)
        out["vx"], out["vy"] = json_floats(vx / MM), json_floats(vy / MM)
    except CkcError:  # a configuration the Jacobian refuses (a run that fell apart): no velocity
        pass
    for name in ("vx_d", "vy_d"):
        v = _col(columns, data, roles, PATH, name)
        if v is not None:
            out[name.replace("_", "")] = json_floats(v / MM)
    for name in CONTROLLER.outputs:
        f = _col(columns, data, roles, CONTROLLER, name)
        if f is not None:
            out[name] = json_floats(f)
    g = geometry(l1, l2, robot, np.column_stack([x, y]))
    out["grip"] = _nested(g.gripper / MM, 9)
    out["bodies"] = _nested(g.body_ends / MM, 9)
    out["stroke"] = _nested(g.stroke, 6)
    return out


def static_part(robot, trajectory, roles: Mapping) -> dict:
    """What does not change during a run: the pivots [mm], the desired curve [mm], the robot's
    stroke limits [mm] and the names of the plant's and controller's columns."""
    cx, cy = trajectory.curve_points(CURVE_POINTS)
    return {"pivots": [[0.0, 0.0], [robot.d / MM, 0.0]],
            "curve": [json_floats(np.asarray(cx) / MM), json_floats(np.asarray(cy) / MM)],
            "l_min": robot.l_min / MM, "l_max": robot.l_max / MM, "lm": robot.lm / MM,
            "roles": dict(roles), "gripper_names": [f"{roles.get(PLANT.name)}.{n}" for n in GRIPPER]}


def metrics_rows(info: Mapping) -> list[list[str]]:
    """The metrics table of a run's metrics.json as (name, value) rows of text."""
    m = info.get("metrics") or {}
    rows = [["scenario", str(info.get("scenario", ""))],
            ["completed", "yes" if info.get("completed", True) else f"no: {info.get('error', 'stopped')}"]]
    if info.get("real_time_factor"):
        rows.append(["real-time factor", f"{info['real_time_factor']:.3g}"])
    w = m.get("window")
    if w:
        rows.append(["tracking window", f"{w[0]:.3f} .. {w[1]:.3f} s"])
    for key, label, unit in (("max_path_deviation_mm", "max path deviation", "mm"),
                             ("rms_path_deviation_mm", "rms path deviation", "mm"),
                             ("max_tracking_error_mm", "max tracking error", "mm"),
                             ("peak_F1_N", "peak F1", "N"), ("peak_F2_N", "peak F2", "N")):
        if isinstance(m.get(key), (int, float)):
            rows.append([label, f"{m[key]:.3f} {unit}"])
    if isinstance(m.get("velocity_ratio"), (int, float)) and math.isfinite(m["velocity_ratio"]):
        rows.append(["velocity ratio", f"{100 * m['velocity_ratio']:.1f} % of the desired speed"])
    timing = info.get("timing") or {}
    if "deadline_misses" in timing:
        rows.append(["deadline misses", str(timing["deadline_misses"])])
    rows += [["note", n] for n in m.get("notes", [])]
    return rows


def run_page(run) -> dict:
    """The page data of a :class:`~ckc_fmu.analysis.rundir.Run` (a finished run folder)."""
    data = {"title": f"{run.label}: {run.info.get('scenario', '')}", "live": False,
            "source": run.source, "metrics": metrics_rows(run.info),
            "window": (run.info.get("metrics") or {}).get("window"),
            "columns": list(run.columns[1:]),
            "values": [json_floats(run.data[:, k]) for k in range(1, len(run.columns))]}
    data.update(static_part(run.robot, run.trajectory, run.roles))
    data["rows"] = series(run.columns, run.data, run.roles, run.robot, run.trajectory)
    return data


def _asset(name: str) -> str:
    return resources.files(__package__).joinpath(name).read_text(encoding="utf-8")


def plotly_js() -> str:
    """Plotly's JavaScript, as the plotly Python package ships it (no network)."""
    try:
        from plotly.offline import get_plotlyjs
    except ImportError:  # a dependency of ckc-fmu: an environment that lost it
        raise InputError("the run page needs the plotly package, which is not installed here "
                         "(pip install plotly, or reinstall ckc-fmu)") from None
    return get_plotlyjs()


def html(data: Mapping) -> str:
    """The whole page as one document: every script and style inlined, the data as JSON."""
    blob = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    title = str(data.get("title", "ckc-fmu")).replace("&", "&amp;").replace("<", "&lt;")
    return (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>{title}</title><style>{_asset('view.css')}</style>"
            f"<script>{plotly_js()}</script></head><body>\n{_asset('view.html')}\n"
            f"<script id=\"ckc-data\" type=\"application/json\">{blob}</script>\n"
            f"<script>{_asset('view.js')}</script></body></html>\n")
