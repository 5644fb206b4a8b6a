"""The report's line y = -x - 42 (cm by default: y = -x - 0.42 m), by arc length.

Path start: the point of the line nearest the robot's start point (home by default, which
lies 0.33 mm off the line vertically, 0.23 mm normally), or the point with x =
``path_start_x``. ``direction`` +1 travels towards increasing x. ``length`` [m] is the arc
length travelled (default 0.10 m).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

from ..units import length_factor
from .curve import finite, optional

#: y = -x + LINE_INTERCEPT, in the printed unit
LINE_INTERCEPT = -42.0


@dataclass(frozen=True)
class Line:
    """The line, plain data (validated by :class:`~ckc_fmu.core.paths.Trajectory`).

    line_unit : str, length unit the printed equation is read in: m | cm | mm | in (default cm).
    length : float [m], arc length travelled (default 0.10 m).
    path_start_x : float [m] or None, x of the path start (None or NaN: the point of the line
        nearest the start point).
    """

    kind = "line"
    closed = False

    line_unit: str = "cm"
    length: float = 0.10
    path_start_x: float | None = None

    def check(self) -> None:
        finite(self.length, "length", positive=True)
        finite(self.path_start_x, "path_start_x", is_optional=True)

    def place(self, direction: int, start: tuple[float, float]) -> "_LineShape":
        return _LineShape(self, direction, start)

    def continued(self, by: float) -> "Line":
        return replace(self, length=self.length + by)


class _LineShape:
    def __init__(self, line: Line, direction: int, p0: tuple[float, float]) -> None:
        u = length_factor(line.line_unit, "PathSpec.line_unit")
        self.intercept = LINE_INTERCEPT * u  # y = -x + intercept
        x0 = optional(line.path_start_x)
        if x0 is None:
            # foot of the perpendicular from p0 onto x + y - intercept = 0
            x0 = 0.5 * (p0[0] - p0[1] + self.intercept)
        self.x0, self.y0 = x0, -x0 + self.intercept
        r = 1.0 / math.sqrt(2.0)
        self.tx, self.ty = direction * r, -direction * r
        self.length = line.length

    def geom(self, s: float) -> tuple[float, float, float, float]:
        return (self.x0 + s * self.tx, self.y0 + s * self.ty, self.tx, self.ty)

    def geom2(self, s: float):
        return self.geom(s) + (0.0, 0.0)

    def distance(self, px, py, np):
        # distance to the segment from s = 0 to s = length
        s = np.clip((px - self.x0) * self.tx + (py - self.y0) * self.ty, 0.0, self.length)
        return np.hypot(px - (self.x0 + s * self.tx), py - (self.y0 + s * self.ty))
