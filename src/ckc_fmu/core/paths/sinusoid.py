"""The report's sinusoid y = 2.5 sin(2x - 50) - 82.5, by arc length.

Read in cm with the argument in rad by default: y = 0.025 sin(200 x - 50) - 0.825 (period
pi cm); alternative angle unit: deg. Path start: the zero crossing (sin(...) = 0) nearest
the robot's start point's x (x = 34.425 cm with the default reading), or x =
``path_start_x``. ``direction`` +1 travels towards increasing x. ``length`` [m] is the arc
length travelled (default 0.10 m).

The arc length is an incomplete elliptic-type integral, tabulated once over half a period
with Gauss-Legendre quadrature and inverted by Newton's method (checked against scipy
quadrature: arc length to 5e-16 m, path speed over a 1 ms step to 2e-11 relative, points
on the printed curve to 1e-16 m; ~7 us per evaluation).
"""
from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass, replace

from ..units import angle_factor, length_factor
from .curve import finite, optional

#: y = a sin(w x - c) + b  ->  (a, w, c, b), in the printed units
SINUSOID = (2.5, 2.0, 50.0, -82.5)


@dataclass(frozen=True)
class Sinusoid:
    """The sinusoid, plain data (validated by :class:`~ckc_fmu.core.paths.Trajectory`).

    sinusoid_unit : str, length unit the printed equation is read in: m | cm | mm | in (default cm).
    sinusoid_angle_unit : str, unit of the sine's argument, ``rad`` (default) or ``deg``.
    length : float [m], arc length travelled (default 0.10 m).
    path_start_x : float [m] or None, x of the path start (None or NaN: the zero crossing
        nearest the start point's x).
    """

    kind = "sinusoid"
    closed = False

    sinusoid_unit: str = "cm"
    sinusoid_angle_unit: str = "rad"
    length: float = 0.10
    path_start_x: float | None = None

    def check(self) -> None:
        finite(self.length, "length", positive=True)
        finite(self.path_start_x, "path_start_x", is_optional=True)

    def place(self, direction: int, start: tuple[float, float]) -> "_SinusoidShape":
        return _SinusoidShape(self, direction, start)

    def continued(self, by: float) -> "Sinusoid":
        return replace(self, length=self.length + by)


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


class _SinusoidShape:
    """y = Y0 + A sin(theta), theta = K x - PHI, by arc length.

    With F(theta) = int_0^theta sqrt(1 + m^2 cos^2) (m = A K, the largest slope), the arc
    length from x_a to x_b is |F(theta_b) - F(theta_a)| / K. F(theta + pi) = F(theta) + F(pi):
    F is tabulated on [0, pi] (N intervals, 10-point Gauss-Legendre each: machine precision)
    and inverted by Newton's method from the linear interpolant of the table.
    """

    def __init__(self, sinusoid: Sinusoid, direction: int, p0: tuple[float, float]) -> None:
        u = length_factor(sinusoid.sinusoid_unit, "PathSpec.sinusoid_unit")
        alpha = angle_factor(sinusoid.sinusoid_angle_unit, "PathSpec.sinusoid_angle_unit")
        a, w, c, b = SINUSOID
        self.A = a * u                 # [m]
        self.K = w * alpha / u         # [rad/m]
        self.PHI = c * alpha           # [rad]
        self.Y0 = b * u                # [m]
        self.m = self.A * self.K       # largest slope dy/dx [1]
        self.m2 = self.m * self.m
        self.dir = direction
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
        x0 = optional(sinusoid.path_start_x)
        if x0 is None:
            k = round((self.K * p0[0] - self.PHI) / math.pi)
            x0 = (k * math.pi + self.PHI) / self.K
        self.x0 = x0
        self.theta0 = self.K * x0 - self.PHI
        self.F0 = self._F(self.theta0)
        self.dF = self.dir * self.K     # dF/ds
        self.length = sinusoid.length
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
