"""Exact diagonal PD pole placement and the gain schedule, in pure Python (vendorable into FMUs).

This module holds the part of the controller design that must run inside the CartesianPD
FMU, where neither scipy nor (by convention) numpy is imported: plain floats and the
standard library only. :mod:`ckc_fmu.analysis.design` builds the analysis tools (eigenvalues over
the workspace, the sampled loop, least-squares fits, plots) on top of it.

The loop of eq. (18) linearized about l0, with ``F = G(l0) - P dl - D dl'``, is
``m1 dl'' + D dl' + (K + P) dl = 0`` with ``K = dG/dl`` (symmetric gravity stiffness), so

    det(m1 s^2 I + D s + K + P) = (m1 s^2 + kd1 s + a1)(m1 s^2 + kd2 s + a2) - K12^2,
    a_i = K_ii + kp_i.

Matching it to ``m1^2 (s^4 + c3 s^3 + c2 s^2 + c1 s + c0)`` of the requested poles:

    kd1 + kd2 = m1 c3 = S,            kd1 kd2 + m1 (a1 + a2) = m1^2 c2,
    kd1 a2 + kd2 a1 = m1^2 c1 = R,    a1 a2 = m1^2 c0 + K12^2 = Pi.

With ``kd1,2 = S/2 +- delta`` and ``a1,2 = sigma/2 +- eps``: ``delta^2 = alpha + m1 sigma``
(``alpha = S^2/4 - m1^2 c2``), ``eps^2 = sigma^2/4 - Pi`` and ``delta eps = (S sigma/2 - R)/2``.
Squaring the last and substituting gives the cubic resolvent in sigma = a1 + a2

    -m1 sigma^3 + m1^2 c2 sigma^2 + (4 Pi m1 - S R) sigma + R^2 + 4 Pi alpha = 0.

Each real root with ``delta^2 >= 0`` and ``eps^2 >= 0`` gives exact gains (two sign
choices: the two ways of assigning the modes to the axes). Only K12^2 enters the
equations for (kd1, kd2, a1, a2); K11 and K22 are subtracted afterwards. That is what
makes the schedule cheap: per call one K(l) and one Newton solve of the cubic.

Units: lengths [m], kp [N/m], kd [N s/m], poles [1/s], K [N/m].
"""
from __future__ import annotations

import math
from typing import Iterable, Optional, Sequence

from .dynamics import gravity_stiffness as stiffness  # K = dG/dl as floats (K11, K22, K12) [N/m]
from .errors import ParameterError
from .params import RobotParams

Gains = tuple[float, float, float, float]



# ---------------------------------------------------------------------------------------
# poles

def fmt_pole(v: complex) -> str:
    return f"{v.real:.4g}{v.imag:+.4g}j"


def axis_poles(wn: Sequence[float], zeta: Sequence[float]) -> list[complex]:
    """Poles [1/s] of two second-order axes: wn (2,) [rad/s], zeta (2,) [1]; axis 1 first."""
    if len(wn) != 2 or len(zeta) != 2:
        raise ParameterError(f"need two natural frequencies and two damping ratios, got wn={list(wn)!r}, "
                             f"zeta={list(zeta)!r}")
    out: list[complex] = []
    for w, z in zip(wn, zeta):
        if not (math.isfinite(w) and w > 0.0):
            raise ParameterError(f"natural frequency must be a positive finite number in rad/s, got {w!r}")
        if not (math.isfinite(z) and z > 0.0):
            raise ParameterError(f"damping ratio must be a positive finite number (left half-plane poles), got {z!r}")
        if z < 1.0:
            wd = w * math.sqrt(1.0 - z * z)
            out += [complex(-z * w, wd), complex(-z * w, -wd)]
        else:
            r = w * math.sqrt(z * z - 1.0)
            out += [complex(-z * w + r, 0.0), complex(-z * w - r, 0.0)]
    return out


def check_poles(poles: Iterable[complex]) -> list[complex]:
    """Four finite poles [1/s], strictly in the left half-plane, closed under conjugation."""
    ps = [complex(v) for v in poles]
    if len(ps) != 4:
        raise ParameterError(f"the PD loop of two axes has 4 closed-loop poles, got {len(ps)}: "
                             f"{[fmt_pole(v) for v in ps]}")
    for v in ps:
        if not (math.isfinite(v.real) and math.isfinite(v.imag)):
            raise ParameterError(f"pole {v!r} is not finite")
        if not v.real < 0.0:
            raise ParameterError(f"pole {fmt_pole(v)} is not in the open left half-plane (real part must be < 0)")
    scale = max(abs(v) for v in ps)
    for v in ps:
        if abs(v.imag) > 1e-12 * scale and min(abs(w - v.conjugate()) for w in ps) > 1e-9 * scale:
            raise ParameterError(f"pole {fmt_pole(v)} has no complex conjugate in the set: the gains are real, "
                                 f"so complex poles come in pairs")
    return ps


def pair_poles(poles: Sequence[complex]) -> list[tuple[complex, complex]]:
    """Split four poles into two axis pairs in the order listed (conjugate pairs; real poles consecutively)."""
    ps = check_poles(poles)
    scale = max(abs(v) for v in ps)
    used = [False] * 4
    pairs: list[tuple[int, tuple[complex, complex]]] = []
    reals: list[int] = []
    for i, v in enumerate(ps):
        if used[i]:
            continue
        if abs(v.imag) > 1e-12 * scale:
            j = min((k for k in range(4) if not used[k] and k != i), key=lambda k: abs(ps[k] - v.conjugate()))
            used[i] = used[j] = True
            pairs.append((i, (v, ps[j])))
        else:
            used[i] = True
            reals.append(i)
    for k in range(0, len(reals), 2):
        pairs.append((reals[k], (ps[reals[k]], ps[reals[k + 1]])))
    pairs.sort(key=lambda t: t[0])
    return [pr for _, pr in pairs]


def poly_coefficients(poles: Sequence[complex]) -> tuple[float, float, float, float]:
    """(c3, c2, c1, c0) [1/s^k] of the monic polynomial prod (s - pole) (real: conjugate-closed poles)."""
    c = [complex(1.0)]
    for r in poles:
        c = [a - r * b for a, b in zip(c + [0j], [0j] + c)]
    return (c[1].real, c[2].real, c[3].real, c[4].real)


# ---------------------------------------------------------------------------------------
# the linearized loop

def coefficients_of_gains(gains: Sequence[float], m1: float, k: tuple[float, float, float]
                          ) -> tuple[float, float, float, float]:
    """(c3, c2, c1, c0) of the loop's monic characteristic polynomial for gains (kp1, kp2, kd1, kd2)."""
    kp1, kp2, kd1, kd2 = gains
    k11, k22, k12 = k
    a1, a2 = k11 + kp1, k22 + kp2
    mm = m1 * m1
    return ((kd1 + kd2) / m1, (kd1 * kd2 + m1 * (a1 + a2)) / mm,
            (kd1 * a2 + kd2 * a1) / mm, (a1 * a2 - k12 * k12) / mm)


def _newton_cubic(a: float, b: float, c: float, d: float, x: float, iterations: int = 30) -> float:
    for _ in range(iterations):
        f = ((a * x + b) * x + c) * x + d
        df = (3.0 * a * x + 2.0 * b) * x + c
        if df == 0.0 or not math.isfinite(f):
            break
        step = f / df
        x -= step
        if abs(step) <= 1e-14 * max(abs(x), 1e-300):
            break
    return x


def cubic_real_roots(a: float, b: float, c: float, d: float) -> list[float]:
    """Real roots of a x^3 + b x^2 + c x + d (a != 0): closed form (Cardano / trigonometric), Newton-polished."""
    b, c, d = b / a, c / a, d / a
    sh = b / 3.0
    p = c - b * b / 3.0
    q = 2.0 * b * b * b / 27.0 - b * c / 3.0 + d
    disc = 0.25 * q * q + p * p * p / 27.0
    scale = max(abs(0.25 * q * q), abs(p * p * p / 27.0), 1e-300)
    if disc > 1e-12 * scale:
        r = math.sqrt(disc)
        ts = [math.copysign(abs(-0.5 * q + r) ** (1.0 / 3.0), -0.5 * q + r)
              + math.copysign(abs(-0.5 * q - r) ** (1.0 / 3.0), -0.5 * q - r)]
    elif p == 0.0:
        ts = [0.0]
    else:
        m = 2.0 * math.sqrt(-p / 3.0)
        arg = max(-1.0, min(1.0, 3.0 * q / (p * m)))
        th = math.acos(arg) / 3.0
        ts = [m * math.cos(th - 2.0 * math.pi * k / 3.0) for k in range(3)]
    return [_newton_cubic(1.0, b, c, d, t - sh) for t in ts]


def exact_gains(m1: float, k: tuple[float, float, float], c: Sequence[float]) -> list[Gains]:
    """Every real gain set (kp1, kp2, kd1, kd2) placing the poles of coefficients c exactly (module docstring)."""
    c3, c2, c1, c0 = c
    k11, k22, k12 = k
    s = m1 * c3
    r = m1 * m1 * c1
    pi = m1 * m1 * c0 + k12 * k12
    alpha = 0.25 * s * s - m1 * m1 * c2
    out: list[Gains] = []
    for sigma in cubic_real_roots(-m1, m1 * m1 * c2, 4.0 * pi * m1 - s * r, r * r + 4.0 * pi * alpha):
        dd = alpha + m1 * sigma
        ee = 0.25 * sigma * sigma - pi
        sd2, se2 = 0.25 * s * s, 0.25 * sigma * sigma   # scales of delta^2 and eps^2
        if dd < -1e-9 * sd2 or ee < -1e-9 * se2:
            continue
        prod = 0.5 * (0.5 * s * sigma - r)
        for sign in (1.0, -1.0):
            # square root of the better-conditioned one, the other one from delta eps = prod
            if dd / sd2 >= ee / se2:
                dlt = sign * math.sqrt(max(dd, 0.0))
                eps = prod / dlt if dlt != 0.0 else 0.0
            else:
                eps = sign * math.sqrt(max(ee, 0.0))
                dlt = prod / eps if eps != 0.0 else 0.0
            if abs(dlt * dlt - dd) > 1e-6 * sd2 or abs(eps * eps - ee) > 1e-6 * se2:
                continue
            g = (0.5 * sigma + eps - k11, 0.5 * sigma - eps - k22, 0.5 * s + dlt, 0.5 * s - dlt)
            if all(max(abs(x - y) for x, y in zip(g, h)) > 1e-9 * max(map(abs, g)) for h in out):
                out.append(g)
    return out


def decoupled_gains(poles: Sequence[complex], l1: float, l2: float, p: RobotParams) -> Gains:
    """The design that ignores the coupling K12: axis i gets pole pair i (as listed) exactly."""
    k11, k22, _ = stiffness(l1, l2, p)
    (p1, q1), (p2, q2) = pair_poles(poles)
    m1 = p.m1
    kd1, kd2 = -m1 * (p1 + q1).real, -m1 * (p2 + q2).real
    a1, a2 = m1 * (p1 * q1).real, m1 * (p2 * q2).real
    return (a1 - k11, a2 - k22, kd1, kd2)


def nearest(candidates: Sequence[Gains], ref: Sequence[float]) -> Optional[Gains]:
    """The non-negative candidate nearest to ref (relative distance per gain kind), or None."""
    sp = max(abs(ref[0]), abs(ref[1]), 1e-9)
    sd = max(abs(ref[2]), abs(ref[3]), 1e-9)

    def dist(g: Gains) -> float:
        return (((g[0] - ref[0]) / sp) ** 2 + ((g[1] - ref[1]) / sp) ** 2
                + ((g[2] - ref[2]) / sd) ** 2 + ((g[3] - ref[3]) / sd) ** 2)

    good = [g for g in candidates if min(g) >= 0.0]
    return min(good, key=dist) if good else None


def exact_design(poles: Sequence[complex], l1: float, l2: float, p: RobotParams,
                 prefer: Optional[Sequence[float]] = None) -> tuple[Optional[Gains], list[Gains]]:
    """(chosen exact non-negative gains or None, all exact real solutions) for the poles at (l1, l2) [m].

    prefer : gains to stay near among several solutions (default: the decoupled design of
    the poles as listed, first pair -> axis 1).
    """
    ps = check_poles(poles)
    k = stiffness(l1, l2, p)
    cands = exact_gains(p.m1, k, poly_coefficients(ps))
    ref = tuple(prefer) if prefer is not None else decoupled_gains(ps, l1, l2, p)
    return nearest(cands, ref), cands


# ---------------------------------------------------------------------------------------
# the schedule

class GainSchedule:
    """gains(l1, l2) -> (kp1, kp2, kd1, kd2) keeping the closed-loop poles at the design poles.

    poles : the design poles [1/s] (4, conjugate-closed, left half-plane); p : RobotParams;
    reference : the gains at the design configuration (default: the exact design there),
    which fixes the choice among the exact solutions (continuity along the path);
    at : the design configuration (l1, l2) [m] (default home).

    Each call computes K(l) of the measured configuration (:func:`stiffness`) and solves
    the cubic for sigma = a1 + a2 by Newton's method from the design configuration's root,
    in plain floats. Where no real solution exists (never on the three paths with the
    report's poles) it keeps the design's a_i and damping gains, ``kp_i = a_i - K_ii(l)``,
    and counts the call in ``fallbacks``.
    """

    def __init__(self, poles: Sequence[complex], p: RobotParams, reference: Optional[Sequence[float]] = None,
                 at: Optional[tuple[float, float]] = None) -> None:
        ps = check_poles(poles)
        at = (float(at[0]), float(at[1])) if at is not None else p.home
        if reference is None:
            reference, _ = exact_design(ps, at[0], at[1], p)
            if reference is None:
                raise ParameterError(f"poles {[fmt_pole(v) for v in ps]} cannot be placed exactly with non-negative "
                                     f"diagonal gains at l = {at}: no gain schedule for them")
        self._setup(poly_coefficients(ps), reference, p, at, [fmt_pole(v) for v in ps])
        self.poles: Optional[tuple[complex, ...]] = tuple(ps)

    @classmethod
    def from_gains(cls, gains: Sequence[float], p: RobotParams,
                   at: Optional[tuple[float, float]] = None) -> "GainSchedule":
        """The schedule that keeps the closed-loop poles the given gains have at ``at`` (default home).

        gains : (kp1, kp2, kd1, kd2) [N/m, N/m, N s/m, N s/m]; at the design configuration the
        schedule returns exactly these gains. Needs no eigenvalue solver (pure Python).
        """
        at = (float(at[0]), float(at[1])) if at is not None else p.home
        self = cls.__new__(cls)
        ref = tuple(float(v) for v in gains)
        if len(ref) != 4 or not all(math.isfinite(v) and v >= 0.0 for v in ref):
            raise ParameterError(f"gains must be four finite non-negative numbers (kp1, kp2, kd1, kd2), got {gains!r}")
        c = coefficients_of_gains(ref, p.m1, stiffness(at[0], at[1], p))
        self._setup(c, ref, p, at, f"of gains {ref}")
        self.poles = None
        return self

    def _setup(self, c: Sequence[float], reference: Sequence[float], p: RobotParams, at: tuple[float, float],
               what: object) -> None:
        self.p = p
        self.at = at
        self.coefficients = tuple(float(v) for v in c)
        c3, c2, c1, c0 = self.coefficients
        m1 = p.m1
        self._m1 = m1
        self._s = m1 * c3
        self._r = m1 * m1 * c1
        self._pc0 = m1 * m1 * c0
        self._c2m = m1 * m1 * c2
        self._alpha = 0.25 * self._s * self._s - self._c2m
        k11, k22, k12 = stiffness(at[0], at[1], p)
        kp1, kp2, kd1, kd2 = (float(v) for v in reference)
        self.reference: Gains = (kp1, kp2, kd1, kd2)
        got = coefficients_of_gains(self.reference, m1, (k11, k22, k12))
        if max(abs(x - y) / max(abs(y), 1e-300) for x, y in zip(got, self.coefficients)) > 1e-6:
            raise ParameterError(f"reference gains {self.reference} do not place poles {what} at l = {at}")
        if not (self._s > 0.0):
            raise ParameterError(f"no gain schedule for poles {what}: the damping gains sum to {self._s!r} N s/m "
                                 f"(need > 0 for left half-plane poles)")
        a1, a2 = kp1 + k11, kp2 + k22
        self._a_at = (a1, a2)
        self._sigma0 = a1 + a2
        # take the sign from the better-conditioned of eps = (a1 - a2)/2 and delta = (kd1 - kd2)/2
        self._use_eps = abs(a1 - a2) / abs(self._sigma0) >= abs(kd1 - kd2) / abs(self._s)
        self._sign = math.copysign(1.0, (a1 - a2) if self._use_eps else (kd1 - kd2))
        self.fallbacks = 0

    def __call__(self, l1: float, l2: float) -> Gains:
        k11, k22, k12 = stiffness(l1, l2, self.p)
        m1, s, r, alpha = self._m1, self._s, self._r, self._alpha
        pi = self._pc0 + k12 * k12
        a3, a2, a1, a0 = -m1, self._c2m, 4.0 * pi * m1 - s * r, r * r + 4.0 * pi * alpha
        x = self._sigma0
        for _ in range(20):
            f = ((a3 * x + a2) * x + a1) * x + a0
            df = (3.0 * a3 * x + 2.0 * a2) * x + a1
            if df == 0.0:
                break
            step = f / df
            x -= step
            if abs(step) <= 1e-13 * abs(x):
                break
        dd = alpha + m1 * x
        ee = 0.25 * x * x - pi
        if not (math.isfinite(x) and dd >= -1e-9 * s * s and ee >= -1e-9 * x * x):
            self.fallbacks += 1
            kp1, kp2, kd1, kd2 = self.reference
            return (self._a_at[0] - k11, self._a_at[1] - k22, kd1, kd2)
        prod = 0.5 * (0.5 * s * x - r)
        if self._use_eps:
            eps = self._sign * math.sqrt(max(ee, 0.0))
            dlt = prod / eps if eps != 0.0 else 0.0
        else:
            dlt = self._sign * math.sqrt(max(dd, 0.0))
            eps = prod / dlt if dlt != 0.0 else 0.0
        return (0.5 * x + eps - k11, 0.5 * x - eps - k22, 0.5 * s + dlt, 0.5 * s - dlt)


def schedule_from_parameters(p: RobotParams, gains: Sequence[float], wn1: float = math.nan, wn2: float = math.nan,
                             zeta1: float = math.nan, zeta2: float = math.nan) -> GainSchedule:
    """The CartesianPD FMU's schedule from its parameters (the design configuration is p's home).

    gains : the fixed gains (kp1, kp2, kd1, kd2); wn1, wn2 [rad/s], zeta1, zeta2 [1]: the
    per-axis design poles. All four NaN (the default): keep the poles the fixed gains have at
    home, so that the schedule returns exactly the fixed gains there. Partly NaN: ParameterError.
    """
    vals = (wn1, wn2, zeta1, zeta2)
    nan = [v != v for v in vals]
    if all(nan):
        return GainSchedule.from_gains(gains, p)
    if any(nan):
        raise ParameterError(f"schedule_wn1, schedule_wn2, schedule_zeta1, schedule_zeta2 must be given together "
                             f"(all NaN = the poles of the fixed gains at home), got {vals}")
    return GainSchedule(axis_poles((wn1, wn2), (zeta1, zeta2)), p)
