"""Controller design tools for the PD output-feedback loop of eq. (18).

* Pole placement (:func:`place`): the exact solution of the characteristic-polynomial
  equations for the four diagonal gains via a cubic resolvent (derived and implemented in
  :mod:`ckc_fmu.core.gain_schedule`, which is pure Python so that the FMU can vendor it); when
  no exact non-negative gains exist, a least-squares fit of the gains to the polynomial
  coefficients, reporting the poles actually achieved.
* Eigen-analysis (:func:`eigenvalues`, :func:`modes`, :func:`workspace_modes`) at a
  configuration and over the configurations the three paths cover.
* The sampled loop (:func:`sampled_loop_matrix`, :func:`spectral_radius`,
  :func:`slowest_stable_rate`): the law of :class:`ckc_fmu.core.control.CartesianPD` (force held
  over a sample, velocity the backward difference over one sample), linearized. At the
  linearization point J^-1 maps cartesian differences to joint differences to first order,
  so the loop is ``u_k = -P dl_k - D (dl_k - dl_(k-1)) / T`` on the exact zero-order-hold
  discretization of the plant.
* The gain schedule :class:`GainSchedule` (re-exported from :mod:`ckc_fmu.core.gain_schedule`) and the
  report's gains ``REPORT_GAINS`` (re-exported from :mod:`ckc_fmu.core.params`, their one place).

Units: lengths [m], kp [N/m], kd [N s/m], poles [1/s], rates [Hz], periods [s].
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

from ..core.errors import ParameterError
from ..core.gain_schedule import (GainSchedule, Gains, axis_poles, check_poles, coefficients_of_gains,
                                  decoupled_gains, exact_design, pair_poles, poly_coefficients, stiffness)
from ..core.kinematics import check_lengths
from ..core.params import REPORT_GAINS, RobotParams
from .linearize import closed_loop, linearize

__all__ = ["REPORT_GAINS", "GainSchedule", "Design", "axis_poles", "check_poles", "pair_poles", "poly_coefficients",
           "stiffness", "decoupled_gains", "modes", "eigenvalues", "place", "workspace_configurations",
           "workspace_modes", "sampled_loop_matrix", "spectral_radius", "slowest_stable_rate",
           "plot_spectral_radius", "report_poles"]


# ---------------------------------------------------------------------------------------
# modes
# ---------------------------------------------------------------------------------------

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

def eigenvalues(gains: Sequence[float], l1: float, l2: float, p: RobotParams) -> np.ndarray:
    """Closed-loop eigenvalues [1/s] of eq. (18) with gains (kp1, kp2, kd1, kd2) at (l1, l2) [m], by |lambda| then Im."""
    kp1, kp2, kd1, kd2 = gains
    ev = np.linalg.eigvals(closed_loop(*linearize(l1, l2, p), (kp1, kp2), (kd1, kd2)))
    return np.array(sorted(ev, key=lambda v: (abs(v), v.imag)))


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
    gains, cands = exact_design(ps, l1, l2, p, ref)
    if gains is not None:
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
        return (np.array(coefficients_of_gains(x, m1, k)) - target) / wts

    sol = least_squares(res, x0, bounds=(0.0, np.inf), x_scale=np.maximum(x0, 1e-3), xtol=1e-14, ftol=1e-14,
                        gtol=1e-14, max_nfev=2000)
    return tuple(float(v) for v in sol.x)


# ---------------------------------------------------------------------------------------
# workspace
# ---------------------------------------------------------------------------------------

def workspace_configurations(p: RobotParams, n: int = 60) -> dict[str, list[tuple[float, float]]]:
    """Configurations (l1, l2) [m] along each path kind (default path parameters), n points each."""
    from ..core.kinematics import inverse
    from ..core.paths import KINDS, PathSpec, Trajectory

    out = {}
    for kind in KINDS:
        xs, ys = Trajectory(PathSpec.of(kind), p).curve_points(n)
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

def sampled_loop_matrix(gains: Sequence[float], period: float, l1: float, l2: float, p: RobotParams,
                        gravity_feedforward: bool = False) -> np.ndarray:
    """Transition matrix (6, 6) of the sampled loop at (l1, l2) [m] with sample period [s].

    State ``X_k = (dl_k, dl'_k, dl_(k-1))``: the plant's exact zero-order-hold
    discretization (``expm`` of the augmented matrix ``[[A, B], [0, 0]] T``) and the
    controller's memory of the previous measured position; the force over
    ``[kT, (k+1)T)`` is ``u_k = -P dl_k - D (dl_k - dl_(k-1)) / T``. With gravity
    feed-forward the law adds G(l_k) = G(l0) + K dl_k + ..., i.e. P is replaced by P - K
    (the feed-forward cancels gravity's stiffness at the sample instants only).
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
    if gravity_feedforward:
        k11, k22, k12 = stiffness(l1, l2, p)
        pm = pm - np.array([[k11, k12], [k12, k22]])
    dm = np.diag(gains[2:]) / period
    phi = np.zeros((6, 6))
    phi[:4, :4] = ad - bd @ (pm + dm) @ c
    phi[:4, 4:] = bd @ dm
    phi[4:, :4] = c
    return phi


def spectral_radius(gains: Sequence[float], rate: float, l1: float, l2: float, p: RobotParams,
                    gravity_feedforward: bool = False) -> float:
    """Spectral radius [1] of the sampled loop at sample rate [Hz]; < 1 means asymptotically stable."""
    if not (rate > 0.0 and math.isfinite(rate)):
        raise ParameterError(f"sample rate must be a positive finite number in Hz, got {rate!r}")
    return float(max(abs(np.linalg.eigvals(sampled_loop_matrix(gains, 1.0 / rate, l1, l2, p, gravity_feedforward)))))


def slowest_stable_rate(gains: Sequence[float], l1: float, l2: float, p: RobotParams,
                        f_min: float = 0.5, f_max: float = 1e5, n: int = 241,
                        gravity_feedforward: bool = False) -> Optional[float]:
    """The smallest rate f* [Hz] such that the sampled loop is stable for all scanned rates in [f*, f_max].

    Scans a log grid (n points) and refines the last crossing by bisection on rho = 1
    (relative bracket width 1e-9). None when the loop is unstable at f_max; f_min when stable everywhere scanned.
    """
    from scipy.optimize import brentq

    fs = np.geomspace(f_min, f_max, n)
    rho = [spectral_radius(gains, f, l1, l2, p, gravity_feedforward) for f in fs]
    if rho[-1] >= 1.0:
        return None
    i = len(fs) - 1
    while i > 0 and rho[i - 1] < 1.0:
        i -= 1
    if i == 0:
        return float(fs[0])
    return float(brentq(lambda f: spectral_radius(gains, f, l1, l2, p, gravity_feedforward) - 1.0, fs[i - 1], fs[i],
                        rtol=1e-9))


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


def report_poles(p: RobotParams, gains: Sequence[float] = REPORT_GAINS,
                 at: Optional[tuple[float, float]] = None) -> list[complex]:
    """The closed-loop poles [1/s] of given gains (default the report's) at a configuration (default home)."""
    l1, l2 = at if at is not None else p.home
    return [complex(v) for v in eigenvalues(gains, l1, l2, p)]
