"""Controller design for the PD output-feedback loop of eq. (18).

Linearized about a configuration l0 (see :mod:`ckc_fmu.linearize`), the loop with
``F = G(l0) - P dl - D dl'`` is

    m1 dl'' + D dl' + (K + P) dl = 0,    K = dG/dl (symmetric, the gravity stiffness),

so its characteristic polynomial is, with ``a_i = K_ii + kp_i``,

    det(m1 s^2 I + D s + K + P) = (m1 s^2 + kd1 s + a1)(m1 s^2 + kd2 s + a2) - K12^2.

Pole placement (the method of this module, derived here; it is the diagonal-gain
special case of output-feedback PD pole placement): matching this polynomial to
``m1^2 (s^4 + c3 s^3 + c2 s^2 + c1 s + c0)`` of the requested poles gives four equations

    kd1 + kd2 = m1 c3 = S,            kd1 kd2 + m1 (a1 + a2) = m1^2 c2,
    kd1 a2 + kd2 a1 = m1^2 c1 = R,    a1 a2 = m1^2 c0 + K12^2 = Pi

in the four gains. Write ``kd1,2 = S/2 +- delta``, ``a1,2 = sigma/2 +- eps``. Then
``delta^2 = S^2/4 - m1^2 c2 + m1 sigma``, ``eps^2 = sigma^2/4 - Pi`` and
``delta eps = (S sigma/2 - R)/2``; squaring the last and substituting the first two gives
a cubic in sigma = a1 + a2:

    -m1 sigma^3 + m1^2 c2 sigma^2 + (4 Pi m1 - S R) sigma + R^2 + 4 Pi alpha = 0,
    alpha = S^2/4 - m1^2 c2.

Every real root with ``delta^2 >= 0`` and ``eps^2 >= 0`` is an exact placement (two sign
choices each, the two ways of assigning the modes to the axes). :func:`place` takes the
candidate nearest to the decoupled design of the poles as listed (first conjugate pair
-> axis 1), and when no exact real solution exists it fits the four gains by least squares
to the polynomial coefficients and reports the poles actually achieved.

Sampled loop (:func:`sampled_loop_matrix`): the law of :class:`ckc_fmu.control.CartesianPD`
(force held over a sample, velocity the backward difference over one sample), linearized:
at the linearization point J^-1 maps cartesian differences to joint differences to first
order, so the loop is ``u_k = -P dl_k - D (dl_k - dl_(k-1)) / T`` on the exact ZOH
discretization of the plant.

Gain scheduling (:class:`GainSchedule`): only K12^2 enters the equations for
(kd1, kd2, a1, a2), and ``kp_i = a_i - K_ii``; the schedule computes K(l) of the measured
configuration in plain floats and solves the cubic by Newton's method from the home
solution, in pure Python (no scipy: it runs inside the CartesianPD FMU).

Units: lengths [m], kp [N/m], kd [N s/m], poles [1/s], rates [Hz], periods [s].
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, Optional, Sequence

import numpy as np

from .errors import ParameterError
from .kinematics import check_lengths
from .linearize import closed_loop, gravity_jacobian, linearize
from .params import RobotParams

Gains = tuple[float, float, float, float]

#: The report's gains kp1, kp2 [N/m], kd1, kd2 [N s/m].
REPORT_GAINS: Gains = (2400.0, 2600.0, 20.0, 20.0)


# ---------------------------------------------------------------------------------------
# poles
# ---------------------------------------------------------------------------------------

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
        raise ParameterError(f"the PD loop of two axes has 4 closed-loop poles, got {len(ps)}: {ps!r}")
    for v in ps:
        if not (math.isfinite(v.real) and math.isfinite(v.imag)):
            raise ParameterError(f"pole {v!r} is not finite")
        if not v.real < 0.0:
            raise ParameterError(f"pole {_fmt(v)} is not in the open left half-plane (real part must be < 0)")
    scale = max(abs(v) for v in ps)
    for v in ps:
        if abs(v.imag) > 1e-12 * scale:
            if min(abs(w - v.conjugate()) for w in ps) > 1e-9 * scale:
                raise ParameterError(f"pole {_fmt(v)} has no complex conjugate in the set: the gains are real, "
                                     f"so complex poles come in pairs")
    return ps


def pair_poles(poles: Sequence[complex]) -> list[tuple[complex, complex]]:
    """Split four poles into two axis pairs, in the order listed: conjugate pairs first-appearance, reals consecutive."""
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
    """(c3, c2, c1, c0) of the monic polynomial prod (s - pole) [1/s^k]."""
    c = np.real(np.poly(np.asarray(poles, dtype=complex)))
    return (float(c[1]), float(c[2]), float(c[3]), float(c[4]))


def _fmt(v: complex) -> str:
    return f"{v.real:.4g}{v.imag:+.4g}j"


def modes(eigenvalues: Sequence[complex]) -> list[dict]:
    """Group eigenvalues [1/s] into modes, slowest natural frequency first: wn = |lambda| [rad/s], zeta = -Re/|lambda|."""
    ev = sorted((complex(v) for v in eigenvalues), key=lambda v: (abs(v), v.imag))
    out = []
    seen = [False] * len(ev)
    for i, v in enumerate(ev):
        if seen[i]:
            continue
        seen[i] = True
        if abs(v.imag) > 1e-9 * max(abs(v), 1e-300):
            j = min((k for k in range(len(ev)) if not seen[k]), key=lambda k: abs(ev[k] - v.conjugate()))
            seen[j] = True
        wn = abs(v)
        out.append({"wn": wn, "zeta": -v.real / wn if wn > 0.0 else math.nan,
                    "poles": [v.real, abs(v.imag)]})
    return out


# ---------------------------------------------------------------------------------------
# continuous-time loop
# ---------------------------------------------------------------------------------------

def stiffness(l1: float, l2: float, p: RobotParams) -> tuple[float, float, float]:
    """Gravity stiffness K = dG/dl at (l1, l2) [m] as plain floats (K11, K22, K12) [N/m].

    The closed form of :func:`ckc_fmu.linearize.gravity_jacobian` written out in floats
    (no numpy), so that the gain schedule costs a few microseconds inside a controller step.
    """
    q = check_lengths(l1, l2, p, stroke=False)
    d, g = p.d, p.g
    qq = q * q
    b1 = l2 * l2 - l1 * l1 + d * d
    b2 = l1 * l1 - l2 * l2 + d * d
    dq1, dq2 = 4.0 * l1 * b1, 4.0 * l2 * b2                       # dQ/dl, Q = q^2
    h11, h22, h12 = 4.0 * b1 - 8.0 * l1 * l1, 4.0 * b2 - 8.0 * l2 * l2, 8.0 * l1 * l2
    e1 = 1.0 / (4.0 * d * q)
    e2 = 1.0 / (8.0 * d * q * qq)
    y = -q / (2.0 * d)
    y1, y2 = -dq1 * e1, -dq2 * e1
    y11 = -(h11 * e1 - dq1 * dq1 * e2)
    y22 = -(h22 * e1 - dq2 * dq2 * e2)
    y12 = -(h12 * e1 - dq1 * dq2 * e2)
    a = 0.5 * (p.m + p.m1) * p.lm
    s = p.m1 + a * (1.0 / l1 + 1.0 / l2)
    s1, s2 = -a / (l1 * l1), -a / (l2 * l2)
    s11, s22 = 2.0 * a / (l1 * l1 * l1), 2.0 * a / (l2 * l2 * l2)
    return (g * (y11 * s + 2.0 * y1 * s1 + y * s11),
            g * (y22 * s + 2.0 * y2 * s2 + y * s22),
            g * (y12 * s + y1 * s2 + y2 * s1))


def eigenvalues(gains: Sequence[float], l1: float, l2: float, p: RobotParams) -> np.ndarray:
    """Closed-loop eigenvalues [1/s] of eq. (18) with gains (kp1, kp2, kd1, kd2) at (l1, l2) [m], by |lambda| then Im."""
    kp1, kp2, kd1, kd2 = gains
    ev = np.linalg.eigvals(closed_loop(*linearize(l1, l2, p), (kp1, kp2), (kd1, kd2)))
    return np.array(sorted(ev, key=lambda v: (abs(v), v.imag)))


def _coefficients_of_gains(gains: Sequence[float], m1: float, k: tuple[float, float, float]) -> np.ndarray:
    """(c3, c2, c1, c0) of the loop's monic characteristic polynomial."""
    kp1, kp2, kd1, kd2 = gains
    k11, k22, k12 = k
    a1, a2 = k11 + kp1, k22 + kp2
    mm = m1 * m1
    return np.array([(kd1 + kd2) / m1, (kd1 * kd2 + m1 * (a1 + a2)) / mm,
                     (kd1 * a2 + kd2 * a1) / mm, (a1 * a2 - k12 * k12) / mm])


def _exact_candidates(m1: float, k: tuple[float, float, float], c: Sequence[float]) -> list[Gains]:
    """Every real gain set placing the poles of coefficients c exactly (see the module docstring)."""
    c3, c2, c1, c0 = c
    k11, k22, k12 = k
    s = m1 * c3
    r = m1 * m1 * c1
    pi = m1 * m1 * c0 + k12 * k12
    alpha = 0.25 * s * s - m1 * m1 * c2
    cubic = [-m1, m1 * m1 * c2, 4.0 * pi * m1 - s * r, r * r + 4.0 * pi * alpha]
    out: list[Gains] = []
    for root in np.roots(cubic):
        if abs(root.imag) > 1e-6 * max(abs(root), 1.0):
            continue
        sigma = _newton_cubic(cubic, float(root.real))
        dd = alpha + m1 * sigma
        ee = 0.25 * sigma * sigma - pi
        tol_d, tol_e = 1e-9 * (s * s + 1.0), 1e-9 * sigma * sigma
        if dd < -tol_d or ee < -tol_e:
            continue
        prod = 0.5 * (0.5 * s * sigma - r)
        sd2, se2 = 0.25 * s * s, 0.25 * sigma * sigma  # scales of delta^2 and eps^2
        for sign in (1.0, -1.0):
            # take the square root of the better-conditioned one, the other from delta eps = prod
            if dd / sd2 >= ee / se2:
                dlt = sign * math.sqrt(max(dd, 0.0))
                eps = prod / dlt if dlt != 0.0 else 0.0
            else:
                eps = sign * math.sqrt(max(ee, 0.0))
                dlt = prod / eps if eps != 0.0 else 0.0
            if abs(dlt * dlt - dd) > 1e-6 * sd2 or abs(eps * eps - ee) > 1e-6 * se2:
                continue
            kd1, kd2 = 0.5 * s + dlt, 0.5 * s - dlt
            a1, a2 = 0.5 * sigma + eps, 0.5 * sigma - eps
            g = (a1 - k11, a2 - k22, kd1, kd2)
            if g not in out:
                out.append(g)
    return out


def _newton_cubic(cubic: Sequence[float], x: float, iterations: int = 8) -> float:
    a, b, c, d = cubic
    for _ in range(iterations):
        f = ((a * x + b) * x + c) * x + d
        df = (3.0 * a * x + 2.0 * b) * x + c
        if df == 0.0:
            break
        step = f / df
        x -= step
        if abs(step) <= 1e-15 * abs(x):
            break
    return x


def decoupled_gains(poles: Sequence[complex], l1: float, l2: float, p: RobotParams) -> Gains:
    """The design that ignores the coupling K12: axis i gets pole pair i (as listed) exactly."""
    k11, k22, _ = stiffness(l1, l2, p)
    (p1, q1), (p2, q2) = pair_poles(poles)
    m1 = p.m1
    kd1, kd2 = -m1 * (p1 + q1).real, -m1 * (p2 + q2).real
    a1, a2 = m1 * (p1 * q1).real, m1 * (p2 * q2).real
    return (a1 - k11, a2 - k22, kd1, kd2)


@dataclass(frozen=True)
class Design:
    """Result of :func:`place`.

    gains : (kp1, kp2, kd1, kd2) [N/m, N/m, N s/m, N s/m]; requested, achieved : poles [1/s];
    exact : True when the poles are placed exactly (to rounding); at : (l1, l2) [m];
    candidates : every exact real gain set found (the chosen one among them).
    """

    gains: Gains
    requested: tuple[complex, ...]
    achieved: tuple[complex, ...]
    exact: bool
    at: tuple[float, float]
    method: str
    candidates: tuple[Gains, ...] = field(default=())

    @property
    def max_pole_error(self) -> float:
        """max over requested poles of the distance to the nearest achieved pole, relative to |pole|."""
        return max(min(abs(a - r) for a in self.achieved) / abs(r) for r in self.requested)


def place(poles: Sequence[complex], l1: float, l2: float, p: RobotParams,
          prefer: Optional[Sequence[float]] = None) -> Design:
    """Diagonal PD gains placing the closed-loop poles [1/s] of eq. (18) at (l1, l2) [m].

    prefer : gains to stay near when several exact solutions exist (default: the
    decoupled design of the poles as listed, first pair -> axis 1).
    """
    ps = check_poles(poles)
    check_lengths(l1, l2, p)
    k = stiffness(l1, l2, p)
    c = poly_coefficients(ps)
    ref = tuple(prefer) if prefer is not None else decoupled_gains(ps, l1, l2, p)
    scale = np.array([max(abs(ref[0]), abs(ref[1]), 1e-9)] * 2 + [max(abs(ref[2]), abs(ref[3]), 1e-9)] * 2)

    def dist(g: Sequence[float]) -> float:
        return float(np.sum(((np.asarray(g) - np.asarray(ref)) / scale) ** 2))

    cands = _exact_candidates(p.m1, k, c)
    good = [g for g in cands if min(g) >= 0.0]
    if good:
        gains = min(good, key=dist)
        ach = eigenvalues(gains, l1, l2, p)
        return Design(tuple(float(v) for v in gains), tuple(ps), tuple(complex(v) for v in ach), True, (l1, l2),
                      "exact: cubic resolvent of the characteristic-polynomial coefficients", tuple(cands))
    gains = _least_squares(p.m1, k, c, ref)
    ach = eigenvalues(gains, l1, l2, p)
    return Design(gains, tuple(ps), tuple(complex(v) for v in ach), False, (l1, l2),
                  "least squares on the characteristic-polynomial coefficients (no exact non-negative diagonal gains)",
                  tuple(cands))


def _least_squares(m1: float, k: tuple[float, float, float], c: Sequence[float], ref: Sequence[float]) -> Gains:
    from scipy.optimize import least_squares

    w0 = abs(c[3]) ** 0.25  # frequency scale: coefficient c_j ~ w0^(4-j)
    wts = np.array([w0, w0 ** 2, w0 ** 3, w0 ** 4])
    target = np.asarray(c)
    x0 = np.maximum(np.asarray(ref, dtype=float), 1e-6)

    def res(x: np.ndarray) -> np.ndarray:
        return (_coefficients_of_gains(x, m1, k) - target) / wts

    sol = least_squares(res, x0, bounds=(0.0, np.inf), x_scale=np.maximum(x0, 1e-3), xtol=1e-14, ftol=1e-14,
                        gtol=1e-14, max_nfev=2000)
    return tuple(float(v) for v in sol.x)


# ---------------------------------------------------------------------------------------
# workspace
# ---------------------------------------------------------------------------------------

def workspace_configurations(p: RobotParams, n: int = 60) -> dict[str, list[tuple[float, float]]]:
    """Configurations (l1, l2) [m] along each of the three paths (default path parameters), n points each."""
    from .kinematics import inverse
    from .paths import PathSpec, Trajectory

    out = {}
    for kind in ("line", "sinusoid", "circle"):
        xs, ys = Trajectory(PathSpec(kind=kind), p).curve_points(n)
        out[kind] = [inverse(float(x), float(y), p) for x, y in zip(xs, ys)]
    return out


def workspace_modes(gains: Sequence[float], p: RobotParams, n: int = 60,
                    configurations: Optional[dict[str, list[tuple[float, float]]]] = None) -> dict:
    """min/max over the path configurations of each mode's wn [rad/s] and zeta [1], and the largest real part [1/s]."""
    confs = configurations if configurations is not None else workspace_configurations(p, n)
    rows = []
    for pts in confs.values():
        for l1, l2 in pts:
            rows.append(modes(eigenvalues(gains, l1, l2, p)))
    nm = min(len(r) for r in rows)
    out = {"configurations": sum(len(v) for v in confs.values()), "paths": list(confs),
           "l1_range": [min(l[0] for v in confs.values() for l in v), max(l[0] for v in confs.values() for l in v)],
           "l2_range": [min(l[1] for v in confs.values() for l in v), max(l[1] for v in confs.values() for l in v)],
           "modes": []}
    for i in range(nm):
        wn = [r[i]["wn"] for r in rows]
        ze = [r[i]["zeta"] for r in rows]
        out["modes"].append({"wn_min": min(wn), "wn_max": max(wn), "zeta_min": min(ze), "zeta_max": max(ze)})
    out["max_real_part"] = max(-r[i]["zeta"] * r[i]["wn"] for r in rows for i in range(nm))
    return out


# ---------------------------------------------------------------------------------------
# sampled loop
# ---------------------------------------------------------------------------------------

def sampled_loop_matrix(gains: Sequence[float], period: float, l1: float, l2: float, p: RobotParams) -> np.ndarray:
    """Transition matrix (6, 6) of the sampled loop at (l1, l2) [m] with sample period [s].

    State ``X_k = (dl_k, dl'_k, dl_(k-1))``: the plant's exact zero-order-hold
    discretization (``expm`` of the augmented matrix ``[[A, B], [0, 0]] T``) and the
    controller's memory of the previous measured position; the force over
    ``[kT, (k+1)T)`` is ``u_k = -P dl_k - D (dl_k - dl_(k-1)) / T``.
    """
    from scipy.linalg import expm

    if not (period > 0.0 and math.isfinite(period)):
        raise ParameterError(f"sample period must be a positive finite time in s, got {period!r}")
    a, b, c = linearize(l1, l2, p)
    aug = np.zeros((6, 6))
    aug[:4, :4] = a * period
    aug[:4, 4:] = b * period
    e = expm(aug)
    ad, bd = e[:4, :4], e[:4, 4:]
    pm = np.diag(gains[:2])
    dm = np.diag(gains[2:]) / period
    phi = np.zeros((6, 6))
    phi[:4, :4] = ad - bd @ (pm + dm) @ c
    phi[:4, 4:] = bd @ dm
    phi[4:, :4] = c
    return phi


def spectral_radius(gains: Sequence[float], rate: float, l1: float, l2: float, p: RobotParams) -> float:
    """Spectral radius [1] of the sampled loop at sample rate [Hz]; < 1 means asymptotically stable."""
    if not (rate > 0.0 and math.isfinite(rate)):
        raise ParameterError(f"sample rate must be a positive finite number in Hz, got {rate!r}")
    return float(max(abs(np.linalg.eigvals(sampled_loop_matrix(gains, 1.0 / rate, l1, l2, p)))))


def slowest_stable_rate(gains: Sequence[float], l1: float, l2: float, p: RobotParams,
                        f_min: float = 0.5, f_max: float = 1e5, n: int = 241) -> Optional[float]:
    """The smallest rate f* [Hz] such that the sampled loop is stable for all scanned rates in [f*, f_max].

    Scans a log grid (n points) and refines the last crossing by bisection on rho = 1
    (relative bracket width 1e-9). None when the loop is unstable at f_max; f_min when stable everywhere scanned.
    """
    from scipy.optimize import brentq

    fs = np.geomspace(f_min, f_max, n)
    rho = [spectral_radius(gains, f, l1, l2, p) for f in fs]
    if rho[-1] >= 1.0:
        return None
    i = len(fs) - 1
    while i > 0 and rho[i - 1] < 1.0:
        i -= 1
    if i == 0:
        return float(fs[0])
    return float(brentq(lambda f: spectral_radius(gains, f, l1, l2, p) - 1.0, fs[i - 1], fs[i], rtol=1e-9))


def plot_spectral_radius(rates: Sequence[float], rho: Sequence[float], path: str, f_star: Optional[float],
                         title: str) -> None:
    """Write a log-log plot of spectral radius against sample rate to a PNG file."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.loglog(rates, rho, "-", lw=1.5, label="spectral radius of the sampled loop")
    ax.axhline(1.0, color="k", lw=0.8, ls="--", label="stability limit")
    if f_star is not None:
        ax.axvline(f_star, color="C3", lw=0.8, ls=":", label=f"slowest stable rate {f_star:.1f} Hz")
    ax.axvline(3.0, color="C2", lw=0.8, ls="-.", label="report's hardware, 3 samples/s")
    ax.set_xlabel("controller sample rate [Hz]")
    ax.set_ylabel("spectral radius [1]")
    ax.set_title(title, fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ---------------------------------------------------------------------------------------
# gain schedule
# ---------------------------------------------------------------------------------------

class GainSchedule:
    """gains(l1, l2) -> (kp1, kp2, kd1, kd2) keeping the closed-loop poles at the design poles.

    poles : the design poles [1/s] (4, conjugate-closed, left half-plane); p : RobotParams;
    reference : gains the schedule must reproduce at the design configuration (default: the
    exact design there by :func:`place`), which fixes the choice among the exact solutions.
    at : the design configuration (l1, l2) [m] (default home).

    Each call computes K(l) of the measured configuration (:func:`stiffness`) and solves
    the cubic for sigma = a1 + a2 by Newton's method from the design configuration's root
    (pure Python floats; no scipy, no numpy). Where no real solution exists (never on the
    three paths with the report's poles) it falls back to the design's (a1 - K11, a2 - K22)
    with the design's damping gains, and counts the call in ``fallbacks``.
    """

    def __init__(self, poles: Sequence[complex], p: RobotParams, reference: Optional[Sequence[float]] = None,
                 at: Optional[tuple[float, float]] = None) -> None:
        ps = check_poles(poles)
        self.p = p
        self.poles = tuple(ps)
        self.at = tuple(at) if at is not None else p.home
        c3, c2, c1, c0 = poly_coefficients(ps)
        m1 = p.m1
        self._m1 = m1
        self._s = m1 * c3
        self._r = m1 * m1 * c1
        self._pc0 = m1 * m1 * c0
        self._c2m = m1 * m1 * c2
        self._alpha = 0.25 * self._s * self._s - self._c2m
        if reference is None:
            design = place(ps, self.at[0], self.at[1], p)
            if not design.exact:
                raise ParameterError(f"poles {[_fmt(v) for v in ps]} cannot be placed exactly with non-negative "
                                     f"diagonal gains at l = {self.at}: no gain schedule for them")
            reference = design.gains
        kp1, kp2, kd1, kd2 = (float(v) for v in reference)
        k11, k22, k12 = stiffness(self.at[0], self.at[1], p)
        self.reference: Gains = (kp1, kp2, kd1, kd2)
        self._sigma0 = kp1 + k11 + kp2 + k22
        self._sign_d = 1.0 if kd1 - kd2 >= 0.0 else -1.0
        self._sign_e = 1.0 if (kp1 + k11) - (kp2 + k22) >= 0.0 else -1.0
        # which of delta, eps is the better-conditioned one to take the sign from (at the design point)
        self._use_eps = abs(kp1 + k11 - kp2 - k22) / max(abs(self._sigma0), 1e-300) >= abs(kd1 - kd2) / max(abs(self._s), 1e-300)
        self._k_at = (k11, k22)
        self.fallbacks = 0
        # gain errors of the reference at its own configuration reveal a reference that does not place the poles
        res = _coefficients_of_gains(self.reference, m1, (k11, k22, k12)) - np.asarray((c3, c2, c1, c0))
        if np.max(np.abs(res) / np.maximum(np.abs((c3, c2, c1, c0)), 1e-300)) > 1e-6:
            raise ParameterError(f"reference gains {self.reference} do not place poles {[_fmt(v) for v in ps]} "
                                 f"at l = {self.at}")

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
        prod = 0.5 * (0.5 * s * x - r)
        if dd < -1e-9 * (s * s + 1.0) or ee < -1e-9 * x * x or not math.isfinite(x):
            self.fallbacks += 1
            kp1, kp2, kd1, kd2 = self.reference
            return (kp1 + self._k_at[0] - k11, kp2 + self._k_at[1] - k22, kd1, kd2)
        if self._use_eps:
            eps = self._sign_e * math.sqrt(max(ee, 0.0))
            dlt = prod / eps if eps != 0.0 else 0.0
        else:
            dlt = self._sign_d * math.sqrt(max(dd, 0.0))
            eps = prod / dlt if dlt != 0.0 else 0.0
        return (0.5 * x + eps - k11, 0.5 * x - eps - k22, 0.5 * s + dlt, 0.5 * s - dlt)


def report_poles(p: RobotParams, gains: Sequence[float] = REPORT_GAINS,
                 at: Optional[tuple[float, float]] = None) -> list[complex]:
    """The closed-loop poles [1/s] of given gains (default the report's) at a configuration (default home)."""
    l1, l2 = at if at is not None else p.home
    return [complex(v) for v in eigenvalues(gains, l1, l2, p)]
