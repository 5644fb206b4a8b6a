"""The desired trajectory along a :class:`~.spec.PathSpec`: the approach from the start
point, constant path speed along the curve, the hold at its end.

Approach and timing
-------------------

The robot starts at rest at the start point P0 (home by default) which is generally off
the path (6 cm above the sinusoid, 2 cm inside the circle). Over ``approach_time`` T the
desired point blends onto the path:

    p(t) = c(sigma(t)) + (P0 - c(0)) * (1 - b(t/T)),   0 <= t <= T,

where c(s) is the path by arc length, sigma(t) ramps the path speed from 0 to ``speed``
v with the smoothstep profile sigma' = v (3u^2 - 2u^3) (u = t/T, so sigma(T) = v T / 2),
and b(u) = 10u^3 - 15u^4 + 6u^5 removes the offset. Position, velocity and acceleration
are continuous everywhere: p(0) = P0 at rest with zero acceleration; at t = T the point is
on the path at arc length s_a = v T / 2 with the path's velocity and the path's
(centripetal) acceleration. With the defaults T = 2 s and s_a = 1.7 cm. Both profiles are
monotone, so the approach does not overshoot: the desired point advances monotonically from
P0 to the hand-over point, except where the path at the hand-over heads back towards P0
(the default sinusoid rises from its zero crossing towards home: the desired point dips
3.2 mm below the hand-over point before turning up along the path). A quintic per axis
from P0 straight to c(0) would end at c(0) with speed v too but, when P0 already lies on
the path start as for the line, it has to back up by 0.2 v T = 6.7 mm first; the blend
above never moves backwards along the path.

After T the desired point moves at constant speed v until the arc length reaches the path
length (time ``t_end``), then holds at the path end with zero velocity. ``approach_time``
= 0 is allowed only when P0 lies on the path start (within 1 mm): the speed then steps
from 0 to v at t = 0, as in the report. For t < 0 the desired point is P0 at rest.
"""
from __future__ import annotations

import math

from ..errors import ConfigurationError, ParameterError
from ..kinematics import forward, inverse
from ..params import RobotParams
from .curve import finite
from .spec import _CURVES, KINDS, PathSpec

#: [m] largest distance between the start point and the path start allowed with approach_time = 0.
START_TOLERANCE = 1e-3
#: [m] spacing of the samples checked against the robot's stroke along the path (at least 200 samples).
_CHECK_SPACING = 5e-4
_APPROACH_CHECKS = 400


def _smooth(u: float) -> tuple[float, float, float, float, float, float]:
    """(sigma-profile, its derivative, its 2nd derivative, b, b', b'') at u in [0, 1].

    sigma-profile P(u) = u^3 - u^4/2 (P' = 3u^2 - 2u^3, P(1) = 1/2, P'(1) = 1, P''(0) = P''(1) = 0);
    b(u) = 10u^3 - 15u^4 + 6u^5 (b(0) = 0, b(1) = 1, b' = b'' = 0 at both ends).
    """
    u2 = u * u
    u3 = u2 * u
    return (u3 - 0.5 * u3 * u, 3.0 * u2 - 2.0 * u3, 6.0 * u - 6.0 * u2,
            u3 * (10.0 - 15.0 * u + 6.0 * u2), 30.0 * u2 * (1.0 - u) * (1.0 - u),
            60.0 * u * (1.0 - u) * (1.0 - 2.0 * u))


class Trajectory:
    """A validated, precomputed desired trajectory (see the module docstring).

    Attributes (SI): ``t_approach`` [s] end of the approach (start of constant-speed tracking);
    ``t_end`` [s] arrival at the path end; ``speed`` [m/s]; ``length`` [m] path arc length;
    ``s_approach`` [m] arc length at which the approach joins the path (v T / 2);
    ``start_point`` (x, y) [m] the robot's start P0; ``path_start``, ``path_end`` (x, y) [m];
    ``link_range`` ((l1_min, l1_max), (l2_min, l2_max)) [m] over the approach and the path;
    ``kind`` and ``curve`` the spec's curve (:class:`~.curve.Curve`: ``curve.closed`` ...);
    ``shape`` that curve placed (:class:`~.curve.Shape`).

    Raises :class:`ParameterError` for an invalid spec (naming the field) and
    :class:`ConfigurationError` (a subclass such as StrokeLimitError) naming the point when
    the start point, the approach or the path leaves the robot's reachable stroke.
    """

    def __init__(self, spec: PathSpec, p: RobotParams) -> None:
        if not isinstance(spec, PathSpec):
            raise ParameterError(f"spec must be a PathSpec, got {type(spec).__name__}")
        curve = spec.curve
        if _CURVES.get(getattr(curve, "kind", None)) is not type(curve):
            raise ParameterError(f"PathSpec.curve must be a curve of one of the kinds {', '.join(KINDS)} "
                                 f"(the registry's classes), got {type(curve).__name__}")
        self.spec, self.params = spec, p
        self.kind = spec.kind
        self.curve = curve
        v = finite(spec.speed, "speed", positive=True)
        if spec.direction not in (1, -1) or isinstance(spec.direction, bool):
            raise ParameterError(f"PathSpec.direction must be +1 or -1, got {spec.direction!r}")
        T = finite(spec.approach_time, "approach_time", nonneg=True)
        sx = finite(spec.start_x, "start_x", is_optional=True)
        sy = finite(spec.start_y, "start_y", is_optional=True)
        curve.check()  # units are validated by curve.place (ParameterError naming the field)
        if (sx is None) != (sy is None):
            raise ParameterError("PathSpec.start_x and PathSpec.start_y must be given together "
                                 f"(got start_x={spec.start_x!r}, start_y={spec.start_y!r})")
        if sx is None:
            sx, sy = forward(p.home_l1, p.home_l2, p, stroke=False)
        self.start_point = (sx, sy)
        self.shape = curve.place(spec.direction, self.start_point)
        self.speed = v
        self.length = self.shape.length
        self.s_approach = 0.5 * v * T
        self.t_approach = T
        if self.s_approach > self.length:
            raise ParameterError(
                f"PathSpec.approach_time = {T:g} s is too long for the path: the approach joins the path "
                f"at arc length speed*approach_time/2 = {self.s_approach:.6g} m, beyond the path length "
                f"{self.length:.6g} m (increase length/laps or shorten approach_time)")
        self.t_end = T + (self.length - self.s_approach) / v
        self.path_start = self.shape.geom(0.0)[:2]
        self.path_end = self.shape.geom(self.length)[:2]
        self._ex = sx - self.path_start[0]
        self._ey = sy - self.path_start[1]
        if T == 0.0 and math.hypot(self._ex, self._ey) > START_TOLERANCE:
            raise ParameterError(
                f"PathSpec.approach_time = 0 needs the start point on the path start, but the start "
                f"point ({sx:.6g}, {sy:.6g}) m is {math.hypot(self._ex, self._ey):.4g} m from the "
                f"{spec.kind} start ({self.path_start[0]:.6g}, {self.path_start[1]:.6g}) m "
                f"(more than {START_TOLERANCE:g} m): give an approach_time > 0")
        self._geom = self.shape.geom
        self._end = (self.path_end[0], self.path_end[1], 0.0, 0.0)
        self._start = (sx, sy, 0.0, 0.0)
        self._check_stroke()

    # ------------------------------------------------------------------ construction checks
    def _check_stroke(self) -> None:
        p = self.params
        lo1 = lo2 = math.inf
        hi1 = hi2 = -math.inf

        def check(x: float, y: float, what: str) -> None:
            nonlocal lo1, lo2, hi1, hi2
            try:
                l1, l2 = inverse(x, y, p)
            except ConfigurationError as exc:
                raise type(exc)(f"{self.kind} trajectory: {what} is outside the robot's reach: {exc}",
                                l1=exc.l1, l2=exc.l2, x=x, y=y) from None
            lo1, hi1, lo2, hi2 = min(lo1, l1), max(hi1, l1), min(lo2, l2), max(hi2, l2)

        check(*self.start_point, what="the start point")
        if self.t_approach > 0.0:
            for i in range(1, _APPROACH_CHECKS + 1):
                t = self.t_approach * i / _APPROACH_CHECKS
                x, y = self.evaluate(t)[:2]
                check(x, y, f"the approach point at t = {t:.4g} s")
        n = max(200, int(math.ceil(self.length / _CHECK_SPACING)))
        for i in range(n + 1):
            s = self.length * i / n
            x, y = self._geom(s)[:2]
            check(x, y, f"the path point at arc length s = {s:.6g} m")
        self.link_range = ((lo1, hi1), (lo2, hi2))

    # ------------------------------------------------------------------ per-step evaluation
    def evaluate(self, t: float) -> tuple[float, float, float, float]:
        """Desired (x_d, y_d) [m] and (vx_d, vy_d) [m/s] at time t [s] from the start of the run.

        t < 0: the start point at rest; t >= t_end: the path end at rest.
        """
        T = self.t_approach
        if t < T:
            if t < 0.0:
                return self._start
            u = t / T
            u2 = u * u
            u3 = u2 * u
            v = self.speed
            x, y, tx, ty = self._geom(v * T * (u3 - 0.5 * u3 * u))
            sd = v * (3.0 * u2 - 2.0 * u3)
            keep = 1.0 - u3 * (10.0 - 15.0 * u + 6.0 * u2)
            bd = 30.0 * u2 * (1.0 - u) * (1.0 - u) / T
            return (x + self._ex * keep, y + self._ey * keep,
                    tx * sd - self._ex * bd, ty * sd - self._ey * bd)
        if t < self.t_end:
            v = self.speed
            x, y, tx, ty = self._geom(self.s_approach + v * (t - T))
            return (x, y, v * tx, v * ty)
        return self._end

    def acceleration(self, t: float) -> tuple[float, float]:
        """Desired acceleration (ax, ay) [m/s^2] at time t [s] (not a port; for analysis)."""
        T, v = self.t_approach, self.speed
        if t < 0.0 or t >= self.t_end:
            return (0.0, 0.0)
        if t < T:
            u = t / T
            P, Pd, Pdd, b, bd, bdd = _smooth(u)
            x, y, tx, ty, kx, ky = self.shape.geom2(v * T * P)
            sd, sdd = v * Pd, v * Pdd / T
            return (kx * sd * sd + tx * sdd - self._ex * bdd / (T * T),
                    ky * sd * sd + ty * sdd - self._ey * bdd / (T * T))
        x, y, tx, ty, kx, ky = self.shape.geom2(self.s_approach + v * (t - T))
        return (kx * v * v, ky * v * v)

    # ------------------------------------------------------------------ geometry
    def point_at(self, s: float) -> tuple[float, float]:
        """Point (x, y) [m] at arc length s [m] from the path start (s outside [0, length]:
        the curve's continuation)."""
        return self._geom(s)[:2]

    def tangent_at(self, s: float) -> tuple[float, float]:
        """Unit tangent (dx/ds, dy/ds) [1] in the direction of travel at arc length s [m]."""
        return self._geom(s)[2:]

    def curve_points(self, n: int = 500) -> tuple[list, list]:
        """n points [m] of the desired curve from s = 0 to s = length, evenly spaced in arc length."""
        if n < 2:
            raise ParameterError(f"curve_points needs n >= 2, got {n!r}")
        xs, ys = [], []
        for i in range(n):
            x, y = self._geom(self.length * i / (n - 1))[:2]
            xs.append(x)
            ys.append(y)
        return xs, ys

    def distance_to_curve(self, x, y):
        """Geometric distance [m] from point(s) (x, y) [m] to the traversed desired curve
        (arc length 0 .. length).

        x, y : float or array-like [m] (broadcast together). Returns a float for scalar
        input, else an ndarray of the broadcast shape. Needs numpy.
        """
        import numpy as np

        px, py = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        shape = px.shape
        d = self.shape.distance(px.ravel().copy(), py.ravel().copy(), np)
        if shape == ():
            return float(d[0]) if np.ndim(d) else float(d)
        return np.asarray(d).reshape(shape)
