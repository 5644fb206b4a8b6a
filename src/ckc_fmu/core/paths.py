"""Desired cartesian trajectories: the report's line, sinusoid and circle at constant path speed.

A :class:`PathSpec` (plain data) describes the path; a :class:`Trajectory` validates it
against a robot (:class:`~ckc_fmu.core.params.RobotParams`), precomputes everything and then
answers :meth:`Trajectory.evaluate` (desired position and velocity at time t) with
pure-float maths, cheap enough to run every 1 ms communication step inside an FMU.

The three paths (MODEL.md, printed equations with their default unit readings)
------------------------------------------------------------------------------

=========  ==================================  =====================================================
kind       printed equation                    default reading (alternatives: ``*_unit`` fields)
=========  ==================================  =====================================================
line       y = -x - 42                         cm: the line y = -x - 0.42 m; the robot's home lies
                                               0.33 mm (vertically; 0.23 mm normally) off it
sinusoid   y = 2.5 sin(2x - 50) - 82.5         cm, argument in rad: y = 0.025 sin(200 x - 50) - 0.825
                                               (period pi cm); alternative angle unit: deg
circle     (x - 13.5)^2 + (y + 33)^2 = 14      in: centre (0.3429, -0.8382) m, radius sqrt(14) in
                                               = 0.09504 m; alternative: cm (out of the stroke)
=========  ==================================  =====================================================

Start of each path (the "path start", arc length s = 0):

* line: the point of the line nearest the robot's start point (home by default), or the
  point of the line with x = ``path_start_x``;
* sinusoid: the zero crossing (sin(...) = 0) nearest the start point's x (x = 34.425 cm
  with the default reading), or x = ``path_start_x``;
* circle: the circle point nearest the start point, or the point at ``circle_start_angle``
  (rad, about the centre, from the +x axis).

``direction`` = +1 travels towards increasing x (line, sinusoid) or counter-clockwise
(circle); -1 the other way. ``length`` [m] is the arc length travelled on the line and the
sinusoid (default 0.10 m, about 6.9 s with the default speed and approach); the circle
travels ``laps`` full turns (default 1: 0.597 m, about 36 s).

Constant path speed is an arc-length parametrisation: closed form for the line and the
circle; for the sinusoid the arc length is an incomplete elliptic-type integral, tabulated
once over half a period with Gauss-Legendre quadrature and inverted by Newton's method
(checked against scipy quadrature: arc length to 5e-16 m, path speed over a 1 ms step to
2e-11 relative, points on the printed curve to 1e-16 m; evaluate costs ~7 us per call for
the sinusoid, under 1 us for the line and the circle).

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

Imports only the standard library, numpy (only for the vectorised
:meth:`Trajectory.distance_to_curve` / plots) and package modules by relative import, so
that it can be vendored into FMUs under another package name.
"""
from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass

from .errors import ConfigurationError, ParameterError
from .kinematics import forward, inverse
from .params import RobotParams
from .units import angle_factor, length_factor

__all__ = ["PathSpec", "Trajectory", "KINDS", "START_TOLERANCE"]

#: The path kinds.
KINDS = ("line", "sinusoid", "circle")
#: [m] largest distance between the start point and the path start allowed with approach_time = 0.
START_TOLERANCE = 1e-3
#: [m] spacing of the samples checked against the robot's stroke along the path (at least 200 samples).
_CHECK_SPACING = 5e-4
_APPROACH_CHECKS = 400

# The printed equations' coefficients, in the printed units.
LINE_INTERCEPT = -42.0          # y = -x + LINE_INTERCEPT
SINUSOID = (2.5, 2.0, 50.0, -82.5)   # y = a sin(w x - c) + b  ->  (a, w, c, b)
CIRCLE = (13.5, -33.0, 14.0)    # (x - cx)^2 + (y - cy)^2 = r2  ->  (cx, cy, r2)


def _optional(value: object) -> float | None:
    """None or NaN -> None (NaN is how an FMU parameter says "use the default")."""
    if value is None:
        return None
    if isinstance(value, (int, float)) and not isinstance(value, bool) and value != value:
        return None
    return value  # type: ignore[return-value]


@dataclass(frozen=True)
class PathSpec:
    """Definition of a desired path (plain data; validated by :class:`Trajectory`).

    kind : str, ``"line"`` | ``"sinusoid"`` | ``"circle"``.
    speed : float [m/s], constant path speed along the curve (the report's 1.7 cm/s).
    direction : int, +1 / -1: line and sinusoid towards increasing / decreasing x; circle
        counter-clockwise / clockwise.
    length : float [m], arc length travelled on the line and the sinusoid (default 0.10 m).
    laps : float [1], circle: number of turns (default 1; fractions allowed).
    line_unit, sinusoid_unit, circle_unit : str, length unit in which the printed equation
        is read, one of ``m``, ``cm``, ``mm``, ``in`` (defaults cm, cm, in; MODEL.md).
    sinusoid_angle_unit : str, unit of the sine's argument, ``rad`` (default) or ``deg``.
    start_x, start_y : float [m] or None, the robot's start point (None or NaN: home, by
        forward kinematics of ``RobotParams.home``).
    approach_time : float [s], duration T of the approach blend (>= 0; 0 only when the start
        point lies on the path start).
    path_start_x : float [m] or None, line and sinusoid: x of the path start (None or NaN:
        the line point nearest the start point / the sinusoid zero crossing nearest the
        start point's x).
    circle_start_angle : float [rad] or None, circle: angle of the path start about the
        centre, from the +x axis (None or NaN: the circle point nearest the start point).
    """

    kind: str = "line"
    speed: float = 0.017
    direction: int = 1
    length: float = 0.10
    laps: float = 1.0
    line_unit: str = "cm"
    sinusoid_unit: str = "cm"
    sinusoid_angle_unit: str = "rad"
    circle_unit: str = "in"
    start_x: float | None = None
    start_y: float | None = None
    approach_time: float = 2.0
    path_start_x: float | None = None
    circle_start_angle: float | None = None


# ---------------------------------------------------------------------------------------
# validation helpers


def _finite(spec: PathSpec, name: str, positive: bool = False, nonneg: bool = False,
            optional: bool = False) -> float | None:
    value = getattr(spec, name)
    if optional:
        value = _optional(value)
        if value is None:
            return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ParameterError(f"PathSpec.{name} must be a finite number, got {value!r}")
    value = float(value)
    if positive and not value > 0.0:
        raise ParameterError(f"PathSpec.{name} must be positive, got {value!r}")
    if nonneg and value < 0.0:
        raise ParameterError(f"PathSpec.{name} must be non-negative, got {value!r}")
    return value


# ---------------------------------------------------------------------------------------
# Gauss-Legendre nodes (computed once, pure Python)


def _gauss_legendre(n: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
    nodes, weights = [], []
    for i in range(1, n + 1):
        z = math.cos(math.pi * (i - 0.25) / (n + 0.5))
        for _ in range(100):
            p0, p1 = 1.0, z
            for k in range(2, n + 1):
                p0, p1 = p1, ((2 * k - 1) * z * p1 - (k - 1) * p0) / k
            dp = n * (z * p1 - p0) / (z * z - 1.0)
            dz = p1 / dp
            z -= dz
            if abs(dz) < 1e-16:
                break
        p0, p1 = 1.0, z
        for k in range(2, n + 1):
            p0, p1 = p1, ((2 * k - 1) * z * p1 - (k - 1) * p0) / k
        dp = n * (z * p1 - p0) / (z * z - 1.0)
        nodes.append(z)
        weights.append(2.0 / ((1.0 - z * z) * dp * dp))
    return tuple(nodes), tuple(weights)


_GL_X, _GL_W = _gauss_legendre(10)
_GL = tuple(zip(_GL_X, _GL_W))


# ---------------------------------------------------------------------------------------
# The curves, parametrised by arc length s in [0, length] from the path start.
# geom(s) -> (x, y, tx, ty): position [m] and unit tangent dc/ds;
# geom2(s) -> (x, y, tx, ty, kx, ky): also d2c/ds2 [1/m].


class _Line:
    kind = "line"

    def __init__(self, spec: PathSpec, p0: tuple[float, float]) -> None:
        u = length_factor(spec.line_unit, "PathSpec.line_unit")
        self.intercept = LINE_INTERCEPT * u  # y = -x + intercept
        x0 = _optional(spec.path_start_x)
        if x0 is None:
            # foot of the perpendicular from p0 onto x + y - intercept = 0
            x0 = 0.5 * (p0[0] - p0[1] + self.intercept)
        self.x0, self.y0 = x0, -x0 + self.intercept
        r = 1.0 / math.sqrt(2.0)
        self.tx, self.ty = spec.direction * r, -spec.direction * r
        self.length = spec.length

    def geom(self, s: float) -> tuple[float, float, float, float]:
        return (self.x0 + s * self.tx, self.y0 + s * self.ty, self.tx, self.ty)

    def geom2(self, s: float):
        return self.geom(s) + (0.0, 0.0)

    def distance(self, px, py, np):
        # distance to the segment from s = 0 to s = length
        s = np.clip((px - self.x0) * self.tx + (py - self.y0) * self.ty, 0.0, self.length)
        return np.hypot(px - (self.x0 + s * self.tx), py - (self.y0 + s * self.ty))


class _Circle:
    kind = "circle"

    def __init__(self, spec: PathSpec, p0: tuple[float, float]) -> None:
        u = length_factor(spec.circle_unit, "PathSpec.circle_unit")
        self.cx, self.cy = CIRCLE[0] * u, CIRCLE[1] * u
        self.r = math.sqrt(CIRCLE[2]) * u
        a0 = _optional(spec.circle_start_angle)
        if a0 is None:
            a0 = math.atan2(p0[1] - self.cy, p0[0] - self.cx)
        self.a0 = a0
        self.dir = spec.direction
        self.w = spec.direction / self.r     # d(angle)/ds [rad/m]
        self.length = spec.laps * 2.0 * math.pi * self.r
        self.laps = spec.laps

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


class _Sinusoid:
    """y = Y0 + A sin(theta), theta = K x - PHI, by arc length.

    With F(theta) = int_0^theta sqrt(1 + m^2 cos^2) (m = A K, the largest slope), the arc
    length from x_a to x_b is |F(theta_b) - F(theta_a)| / K. F(theta + pi) = F(theta) + F(pi):
    F is tabulated on [0, pi] (N intervals, 10-point Gauss-Legendre each: machine precision)
    and inverted by Newton's method from the linear interpolant of the table.
    """

    kind = "sinusoid"

    def __init__(self, spec: PathSpec, p0: tuple[float, float]) -> None:
        u = length_factor(spec.sinusoid_unit, "PathSpec.sinusoid_unit")
        alpha = angle_factor(spec.sinusoid_angle_unit, "PathSpec.sinusoid_angle_unit")
        a, w, c, b = SINUSOID
        self.A = a * u                 # [m]
        self.K = w * alpha / u         # [rad/m]
        self.PHI = c * alpha           # [rad]
        self.Y0 = b * u                # [m]
        self.m = self.A * self.K       # largest slope dy/dx [1]
        self.m2 = self.m * self.m
        self.dir = spec.direction
        # table of F on [0, pi]; interval small against the distance asinh(1/m) of the
        # integrand's complex singularities from the real axis
        n = max(64, int(math.ceil(4.0 * math.pi / math.asinh(1.0 / max(self.m, 1e-12)))))
        n = min(n, 100000)
        self.h = math.pi / n
        self.n = n
        tab = [0.0]
        for i in range(n):
            tab.append(tab[-1] + self._segment(i * self.h, (i + 1) * self.h))
        self.F = tab
        self.Fpi = tab[-1]
        x0 = _optional(spec.path_start_x)
        if x0 is None:
            k = round((self.K * p0[0] - self.PHI) / math.pi)
            x0 = (k * math.pi + self.PHI) / self.K
        self.x0 = x0
        self.theta0 = self.K * x0 - self.PHI
        self.F0 = self._F(self.theta0)
        self.dF = self.dir * self.K     # dF/ds
        self.length = spec.length
        self._poly = None               # cached dense samples for distance()

    # --- arc-length function of theta
    def _segment(self, t0: float, t1: float) -> float:
        half, mid = 0.5 * (t1 - t0), 0.5 * (t1 + t0)
        m2 = self.m2
        acc = 0.0
        for z, wt in _GL:
            c = math.cos(mid + half * z)
            acc += wt * math.sqrt(1.0 + m2 * c * c)
        return half * acc

    def _F(self, theta: float) -> float:
        k = math.floor(theta / math.pi)
        r = theta - k * math.pi
        i = min(int(r / self.h), self.n - 1)
        return k * self.Fpi + self.F[i] + self._segment(i * self.h, r)

    def _theta(self, F: float) -> float:
        """Inverse of F: theta with F(theta) = F (Newton from the table's interpolant)."""
        Fpi = self.Fpi
        k = math.floor(F / Fpi)
        r = F - k * Fpi
        tab = self.F
        i = bisect_right(tab, r) - 1
        if i < 0:
            i = 0
        elif i >= self.n:
            i = self.n - 1
        h = self.h
        ti = i * h
        Fi = tab[i]
        t = ti + h * (r - Fi) / (tab[i + 1] - Fi)
        m2 = self.m2
        for _ in range(8):
            # F(t) - r on [ti, t] by Gauss-Legendre, derivative f(t)
            half, mid = 0.5 * (t - ti), 0.5 * (t + ti)
            acc = 0.0
            for z, wt in _GL:
                c = math.cos(mid + half * z)
                acc += wt * math.sqrt(1.0 + m2 * c * c)
            c = math.cos(t)
            dt = (Fi + half * acc - r) / math.sqrt(1.0 + m2 * c * c)
            t -= dt
            if abs(dt) < 1e-15:
                break
        return k * math.pi + t

    def x_at(self, s: float) -> float:
        return (self._theta(self.F0 + self.dF * s) + self.PHI) / self.K

    def geom(self, s: float) -> tuple[float, float, float, float]:
        th = self._theta(self.F0 + self.dF * s)
        sn, c = math.sin(th), math.cos(th)
        slope = self.m * c
        ig = self.dir / math.sqrt(1.0 + slope * slope)
        return ((th + self.PHI) / self.K, self.Y0 + self.A * sn, ig, slope * ig)

    def geom2(self, s: float):
        th = self._theta(self.F0 + self.dF * s)
        sn, c = math.sin(th), math.cos(th)
        slope = self.m * c
        g2 = 1.0 + slope * slope
        ig = self.dir / math.sqrt(g2)
        curv = -self.A * self.K * self.K * sn / (g2 * g2)     # y'' / g^4
        return ((th + self.PHI) / self.K, self.Y0 + self.A * sn, ig, slope * ig, -slope * curv, curv)

    def distance(self, px, py, np):
        """Distance to the traversed arc of the graph, exact to ~1e-15 m.

        The nearest vertex of a dense polyline (vertices 0.2 mm of arc apart) brackets the
        nearest curve point; golden-section search on the squared distance refines it. The
        nearest vertex is found coarse-to-fine: the distance to a vertex is 1-Lipschitz in
        arc length, so only the blocks of vertices around the few coarse vertices (every
        10th) within half a coarse spacing of the best coarse distance can hold it (points
        with more such blocks than searched fall back to searching every vertex).
        """
        M, KB = 10, 3
        if self._poly is None:
            n = M * max(20, int(math.ceil(self.length / (M * 2e-4))))
            xs = np.array([self.x_at(self.length * i / n) for i in range(n + 1)])
            ys = self.Y0 + self.A * np.sin(self.K * xs - self.PHI)
            self._poly = (xs, ys, self.length / n)
        xs, ys, ds = self._poly
        nv = len(xs)
        xlo, xhi = min(xs[0], xs[-1]), max(xs[0], xs[-1])
        A, K, PHI, Y0 = self.A, self.K, self.PHI, self.Y0
        sx, sy = px, py
        cx, cy = xs[::M], ys[::M]
        nc = len(cx)
        near = np.empty(px.shape, dtype=np.intp)
        best = np.empty(px.shape)
        offs = np.arange(-(M // 2), M // 2 + 1)
        start, chunk = 0, max(1, 400000 // nc)
        while start < sx.size:
            stop = min(start + chunk, sx.size)
            qx, qy = sx[start:stop], sy[start:stop]
            dc = (qx[:, None] - cx[None, :]) ** 2 + (qy[:, None] - cy[None, :]) ** 2
            rows = np.arange(len(qx))
            kb = min(KB, nc)
            cand = np.empty((len(qx), kb), dtype=np.intp)
            for r in range(kb):                      # the kb nearest coarse vertices
                cand[:, r] = np.argmin(dc, axis=1)
                if r == 0:
                    upper = (np.sqrt(dc[rows, cand[:, 0]]) + 0.5 * M * ds) ** 2
                dc[rows, cand[:, r]] = np.inf
            ok = dc.min(axis=1) > upper if kb < nc else np.ones(len(qx), dtype=bool)
            fi = np.clip(cand[:, :, None] * M + offs[None, None, :], 0, nv - 1).reshape(len(qx), -1)
            d2 = (qx[:, None] - xs[fi]) ** 2 + (qy[:, None] - ys[fi]) ** 2
            i = np.argmin(d2, axis=1)
            best[start:stop] = d2[rows, i]
            near[start:stop] = fi[rows, i]
            amb = np.nonzero(~ok)[0]
            if amb.size:                             # ambiguous: search every vertex
                full = (qx[amb, None] - xs[None, :]) ** 2 + (qy[amb, None] - ys[None, :]) ** 2
                k = np.argmin(full, axis=1)
                best[start + amb] = full[np.arange(amb.size), k]
                near[start + amb] = k
            start = stop

        def dist2(x):
            return (x - sx) ** 2 + (Y0 + A * np.sin(K * x - PHI) - sy) ** 2

        # golden-section refinement of the squared distance over the bracket x_{i-1}..x_{i+1}
        g = 0.5 * (math.sqrt(5.0) - 1.0)
        a = xs[np.maximum(near - 1, 0)]
        b = xs[np.minimum(near + 1, nv - 1)]
        c1 = b - g * (b - a)
        c2 = a + g * (b - a)
        f1, f2 = dist2(c1), dist2(c2)
        for _ in range(45):                          # bracket * 0.618^45 < 1e-13 m
            left = f1 < f2
            b = np.where(left, c2, b)
            a = np.where(left, a, c1)
            c = np.where(left, b - g * (b - a), a + g * (b - a))
            fc = dist2(c)
            c1, c2 = np.where(left, c, c2), np.where(left, c1, c)
            f1, f2 = np.where(left, fc, f2), np.where(left, f1, fc)
        xm = np.clip(0.5 * (a + b), xlo, xhi)
        res = np.sqrt(np.minimum(best, dist2(xm)))
        return res


_CURVES = {"line": _Line, "sinusoid": _Sinusoid, "circle": _Circle}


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
    ``link_range`` ((l1_min, l1_max), (l2_min, l2_max)) [m] over the approach and the path.

    Raises :class:`ParameterError` for an invalid spec (naming the field) and
    :class:`ConfigurationError` (a subclass such as StrokeLimitError) naming the point when
    the start point, the approach or the path leaves the robot's reachable stroke.
    """

    def __init__(self, spec: PathSpec, p: RobotParams) -> None:
        if not isinstance(spec, PathSpec):
            raise ParameterError(f"spec must be a PathSpec, got {type(spec).__name__}")
        if spec.kind not in KINDS:
            raise ParameterError(f"PathSpec.kind must be one of {', '.join(KINDS)}; got {spec.kind!r}")
        self.spec, self.params = spec, p
        self.kind = spec.kind
        v = _finite(spec, "speed", positive=True)
        if spec.direction not in (1, -1) or isinstance(spec.direction, bool):
            raise ParameterError(f"PathSpec.direction must be +1 or -1, got {spec.direction!r}")
        _finite(spec, "length", positive=True)
        _finite(spec, "laps", positive=True)
        T = _finite(spec, "approach_time", nonneg=True)
        sx = _finite(spec, "start_x", optional=True)
        sy = _finite(spec, "start_y", optional=True)
        _finite(spec, "path_start_x", optional=True)
        _finite(spec, "circle_start_angle", optional=True)
        # units are validated by the curve constructors (ParameterError naming the field)
        if (sx is None) != (sy is None):
            raise ParameterError("PathSpec.start_x and PathSpec.start_y must be given together "
                                 f"(got start_x={spec.start_x!r}, start_y={spec.start_y!r})")
        if sx is None:
            sx, sy = forward(p.home_l1, p.home_l2, p, stroke=False)
        self.start_point = (sx, sy)
        self.curve = _CURVES[spec.kind](spec, self.start_point)
        self.speed = v
        self.length = self.curve.length
        self.s_approach = 0.5 * v * T
        self.t_approach = T
        if self.s_approach > self.length:
            raise ParameterError(
                f"PathSpec.approach_time = {T:g} s is too long for the path: the approach joins the path "
                f"at arc length speed*approach_time/2 = {self.s_approach:.6g} m, beyond the path length "
                f"{self.length:.6g} m (increase length/laps or shorten approach_time)")
        self.t_end = T + (self.length - self.s_approach) / v
        self.path_start = self.curve.geom(0.0)[:2]
        self.path_end = self.curve.geom(self.length)[:2]
        self._ex = sx - self.path_start[0]
        self._ey = sy - self.path_start[1]
        if T == 0.0 and math.hypot(self._ex, self._ey) > START_TOLERANCE:
            raise ParameterError(
                f"PathSpec.approach_time = 0 needs the start point on the path start, but the start "
                f"point ({sx:.6g}, {sy:.6g}) m is {math.hypot(self._ex, self._ey):.4g} m from the "
                f"{spec.kind} start ({self.path_start[0]:.6g}, {self.path_start[1]:.6g}) m "
                f"(more than {START_TOLERANCE:g} m): give an approach_time > 0")
        self._geom = self.curve.geom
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
            x, y, tx, ty, kx, ky = self.curve.geom2(v * T * P)
            sd, sdd = v * Pd, v * Pdd / T
            return (kx * sd * sd + tx * sdd - self._ex * bdd / (T * T),
                    ky * sd * sd + ty * sdd - self._ey * bdd / (T * T))
        x, y, tx, ty, kx, ky = self.curve.geom2(self.s_approach + v * (t - T))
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
        d = self.curve.distance(px.ravel().copy(), py.ravel().copy(), np)
        if shape == ():
            return float(d[0]) if np.ndim(d) else float(d)
        return np.asarray(d).reshape(shape)
