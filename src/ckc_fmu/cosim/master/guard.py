"""The guard on every recorded row: non-finite values, and the tracking-error limit if set."""
from __future__ import annotations

import math
from typing import Callable, Optional

import numpy as np

from ...core.errors import RunError
from ...core.roles import GRIPPER, SETPOINT
from ...core.units import MM
from ..scenario import Scenario
from .plan import Plan


class DivergenceError(RunError):
    """The run left its guard (tracking error) or produced non-finite values."""


def guard(scenario: Scenario, plan: Plan) -> Optional[Callable[[float, np.ndarray], None]]:
    """A check ``check(t, row)`` of every recorded row (DivergenceError): non-finite values, and
    the tracking-error guard if set (from the row, or from the value slots when not recorded)."""
    limit = scenario.guard.max_tracking_error
    cols = [f"{i}.{v}" for i, v in scenario.record]
    idx = None
    if limit > 0:
        r = scenario.metrics
        want = [(r.plant, v) for v in GRIPPER] + [(r.path, v) for v in SETPOINT]  # x, y, x_d, y_d
        if all(f"{i}.{v}" in cols for i, v in want):
            idx = [1 + cols.index(f"{i}.{v}") for i, v in want]
        else:  # not recorded: read the slots directly
            idx = None
            slots = [plan.slot[w] for w in want]
    isfinite = math.isfinite
    values = plan.np_values
    lim2 = limit * limit

    i0, i1, i2, i3 = idx if idx is not None else (0, 0, 0, 0)

    def check(t: float, row: np.ndarray) -> None:
        # as Python floats: on a row of twenty values, numpy's reduction and scalar indexing
        # cost more than the conversion
        r = row.tolist()
        if not isfinite(sum(r)):  # one sum: a NaN or an infinity anywhere makes it non-finite
            bad = [cols[i - 1] for i in range(1, len(r)) if not isfinite(r[i])]
            if bad:  # (else finite values too large to add up)
                raise DivergenceError(f"diverged at t = {t:.6g} s: non-finite values in {', '.join(bad[:6])}")
        if limit > 0:
            if idx is not None:
                x, y, xd, yd = r[i0], r[i1], r[i2], r[i3]
            else:
                x, y, xd, yd = (float(values[s]) for s in slots)
            e2 = (x - xd) ** 2 + (y - yd) ** 2
            if e2 > lim2:
                raise DivergenceError(
                    f"diverged at t = {t:.6g} s: the gripper is {math.sqrt(e2) / MM:.1f} mm from the "
                    f"set-point, beyond guard.max_tracking_error_mm = {limit / MM:g} mm "
                    f"(gripper at x = {x:.4f} m, y = {y:.4f} m)")

    return check
