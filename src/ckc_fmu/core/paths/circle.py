"""The report's circle (x - 13.5)^2 + (y + 33)^2 = 14, by arc length.

Read in inches by default: centre (0.3429, -0.8382) m, radius sqrt(14) in = 0.09504 m (in
cm it lies outside the default stroke). Path start: the circle point nearest the robot's
start point, or the point at ``circle_start_angle`` (rad, about the centre, from the +x
axis). ``direction`` +1 travels counter-clockwise. ``laps`` full turns are travelled
(default 1: 0.597 m).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..units import length_factor
from .curve import finite, optional

#: (x - cx)^2 + (y - cy)^2 = r2  ->  (cx, cy, r2), in the printed unit
CIRCLE = (13.5, -33.0, 14.0)


@dataclass(frozen=True)
class Circle:
    """The circle, plain data (validated by :class:`~ckc_fmu.core.paths.Trajectory`).

    circle_unit : str, length unit the printed equation is read in: m | cm | mm | in (default in).
    laps : float [1], number of turns (default 1; fractions allowed).
    circle_start_angle : float [rad] or None, angle of the path start about the centre, from
        the +x axis (None or NaN: the circle point nearest the start point).
    """

    kind = "circle"
    closed = True

    circle_unit: str = "in"
    laps: float = 1.0
    circle_start_angle: float | None = None

    def check(self) -> None:
        finite(self.laps, "laps", positive=True)
        finite(self.circle_start_angle, "circle_start_angle", is_optional=True)

    def place(self, direction: int, start: tuple[float, float]) -> "_CircleShape":
        return _CircleShape(self, direction, start)

    def continued(self, by: float) -> "Circle":
        return self


class _CircleShape:
    def __init__(self, circle: Circle, direction: int, p0: tuple[float, float]) -> None:
        u = length_factor(circle.circle_unit, "PathSpec.circle_unit")
        self.cx, self.cy = CIRCLE[0] * u, CIRCLE[1] * u
        self.r = math.sqrt(CIRCLE[2]) * u
        a0 = optional(circle.circle_start_angle)
        if a0 is None:
            a0 = math.atan2(p0[1] - self.cy, p0[0] - self.cx)
        self.a0 = a0
        self.dir = direction
        self.w = direction / self.r     # d(angle)/ds [rad/m]
        self.length = circle.laps * 2.0 * math.pi * self.r
        self.laps = circle.laps

    def geom(self, s: float) -> tuple[float, float, float, float]:
        a = self.a0 + self.w * s
        c, sn = math.cos(a), math.sin(a)
        r = self.r
        return (self.cx + r * c, self.cy + r * sn, -self.dir * sn, self.dir * c)

    def geom2(self, s: float):
        a = self.a0 + self.w * s
        c, sn = math.cos(a), math.sin(a)
        r = self.r
        return (self.cx + r * c, self.cy + r * sn, -self.dir * sn, self.dir * c, -c / r, -sn / r)

    def distance(self, px, py, np):
        dx, dy = px - self.cx, py - self.cy
        radial = np.abs(np.hypot(dx, dy) - self.r)
        if self.laps >= 1.0:
            return radial
        span = self.length / self.r                      # traversed angle [rad]
        phi = np.mod(self.dir * (np.arctan2(dy, dx) - self.a0), 2.0 * math.pi)
        xs, ys = self.geom(0.0)[:2]
        xe, ye = self.geom(self.length)[:2]
        ends = np.minimum(np.hypot(px - xs, py - ys), np.hypot(px - xe, py - ye))
        return np.where(phi <= span, radial, ends)
