"""Dynamics of the manipulator (eqs. 3-10): ``M(l) l'' + H(l, l') + G(l) = F``.

State ``z = (l1, l2, l1dot, l2dot)`` [m, m, m/s, m/s], forces ``F = (F1, F2)`` [N].

* ``M = m1 I``: only the sliding part of each link accelerates along it (the report's
  B = 1.7 ~ 1/m1).
* ``G`` exactly as printed in eqs. (6)-(7); this reading is the gradient of the gravity
  potential :func:`potential` (MODEL.md), so it is conservative.
* ``H`` is garbled in the print. It is read as quadratic in the velocities, so that it
  vanishes in the linearization as the report's A shows: ``H1 = c l2dot^2``,
  ``H2 = -c l1dot^2``, ``c = m1 lm (l2 - l1) / (3 q)``. It is tiny (|c| ~ 1e-3 at home) and
  switchable (``coriolis=False`` drops it).

The functions work on plain floats: on 2x2 problems float arithmetic is several times
faster than numpy (``benchmarks/bench_dynamics.py`` measures it), and :func:`make_rhs`
binds the constants once so that the integrator's inner loop does no attribute look-ups.
"""
from __future__ import annotations

import math
from typing import Callable, Mapping

from .errors import ConfigurationError, ParameterError
from .kinematics import check_lengths
from .params import RobotParams

Rhs = Callable[[float, float, float, float, float, float], tuple[float, float, float, float]]


def mass_matrix(p: RobotParams) -> tuple[float, float, float, float]:
    """M = m1 I, row-major [kg]."""
    return (p.m1, 0.0, 0.0, p.m1)


def gravity(l1: float, l2: float, p: RobotParams) -> tuple[float, float]:
    """G(l) [N] of eqs. (6)-(7): the forces the actuators must supply to hold the arm still."""
    q = check_lengths(l1, l2, p, stroke=False)
    return _gravity(l1, l2, q, p.d, p.m1, p.m, p.lm, p.g)


def _gravity(l1: float, l2: float, q: float, d: float, m1: float, m: float, lm: float, g: float
             ) -> tuple[float, float]:
    l1s, l2s, qq = l1 * l1, l2 * l2, q * q
    b1 = l2s - l1s + d * d
    b2 = l1s - l2s + d * d
    s = l1 * lm + l2 * lm + 2.0 * l1 * l2
    g1 = (-m1 * g * (2.0 * b1 * l1s * s - l2 * lm * qq)
          - m * g * lm * (2.0 * l1s * b1 * (l1 + l2) - l2 * qq)) / (4.0 * d * l1s * l2 * q)
    g2 = (-m1 * g * (2.0 * b2 * l2s * s - l1 * lm * qq)
          - m * g * lm * (2.0 * l2s * b2 * (l1 + l2) - l1 * qq)) / (4.0 * d * l1 * l2s * q)
    return (g1, g2)


def potential(l1: float, l2: float, p: RobotParams) -> float:
    """Gravity potential V(l) [J] whose gradient is G (MODEL.md).

    ``V = g y(l) * sum_i [(m + m1) lm / 2 + m1 li / 2] / li``: each link's centre of mass sits
    at a fraction of the gripper depth y that depends on its extension.
    """
    q = check_lengths(l1, l2, p, stroke=False)
    y = -q / (2.0 * p.d)
    a = 0.5 * (p.m + p.m1) * p.lm
    return p.g * y * ((a + 0.5 * p.m1 * l1) / l1 + (a + 0.5 * p.m1 * l2) / l2)


def gravity_stiffness(l1: float, l2: float, p: RobotParams) -> tuple[float, float, float]:
    """Gravity stiffness K = dG/dl at (l1, l2) [m] as plain floats (K11, K22, K12) [N/m].

    The Hessian of the gravity potential ``V = g y(l) S(l)`` (``y = -sqrt(Q)/(2d)``,
    ``Q = q^2``, ``S = m1 + a (1/l1 + 1/l2)``, ``a = (m + m1) lm / 2``), written out in floats
    (:func:`ckc_fmu.analysis.linearize.gravity_jacobian` is the same as a (2, 2) ndarray).
    """
    q = check_lengths(l1, l2, p, stroke=False)
    d, g = p.d, p.g
    qq = q * q
    b1 = l2 * l2 - l1 * l1 + d * d
    b2 = l1 * l1 - l2 * l2 + d * d
    dq1, dq2 = 4.0 * l1 * b1, 4.0 * l2 * b2                       # dQ/dl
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


def coriolis(l1: float, l2: float, v1: float, v2: float, p: RobotParams) -> tuple[float, float]:
    """H(l, ldot) [N] as read above: (c l2dot^2, -c l1dot^2), c = m1 lm (l2 - l1) / (3 q)."""
    q = check_lengths(l1, l2, p, stroke=False)
    c = p.m1 * p.lm * (l2 - l1) / (3.0 * q)
    return (c * v2 * v2, -c * v1 * v1)


def make_rhs(p: RobotParams, coriolis: bool = True) -> Rhs:
    """The state derivative ``zdot = f(z, F)`` as a closure over the constants of ``p``.

    ``rhs(l1, l2, l1dot, l2dot, F1, F2) -> (l1dot, l2dot, l1ddot, l2ddot)``. Raises the
    typed :class:`~ckc_fmu.core.errors.ConfigurationError` when the state leaves the region where
    the model is defined (links that cannot meet, q -> 0).
    """
    d, m1, m, lm, g = p.d, p.m1, p.m, p.lm, p.g
    dd = d * d
    dd4, d4 = 4.0 * dd, 4.0 * d
    inv_m1 = 1.0 / m1
    qq_min = (2.0 * d * p.min_depth) ** 2
    nm1g, nmglm = -(m1 * g), -(m * g * lm)
    c0 = m1 * lm / 3.0
    with_h = bool(coriolis)
    sqrt = math.sqrt

    # The hot path of every plant step, its rounding pinned by the studies' stored results
    # (G is eqs. (6)-(7) as in _gravity, with s = (l1 + l2) lm + 2 l1 l2): constant factors
    # that lead a product are bound once, a - b is written a + (-b), and 2 b1 l1^2 (an exact
    # doubling, which commutes with the rounding) is shared by G1's two terms; any other
    # regrouping would change the last bits of every study (tests/test_dynamics.py checks G).
    def rhs(l1: float, l2: float, v1: float, v2: float, f1: float, f2: float
            ) -> tuple[float, float, float, float]:
        l1s = l1 * l1
        l2s = l2 * l2
        b1 = l2s - l1s + dd
        b2 = l1s - l2s + dd
        qq = dd4 * l1s - b2 * b2
        if not qq > qq_min or not (l1 > 0.0 and l2 > 0.0):
            check_lengths(l1, l2, p, stroke=False)  # raises the precise, typed error
        q = sqrt(qq)
        l12 = l1 + l2
        s = l12 * lm + 2.0 * l1 * l2
        t1 = 2.0 * b1 * l1s
        t2 = 2.0 * b2 * l2s
        g1 = (nm1g * (t1 * s - l2 * lm * qq) + nmglm * (t1 * l12 - l2 * qq)) / (d4 * l1s * l2 * q)
        g2 = (nm1g * (t2 * s - l1 * lm * qq) + nmglm * (t2 * l12 - l1 * qq)) / (d4 * l1 * l2s * q)
        if with_h:
            c = c0 * (l2 - l1) / q
            f1 -= c * v2 * v2
            f2 += c * v1 * v1
        return (v1, v2, (f1 - g1) * inv_m1, (f2 - g2) * inv_m1)

    return rhs


def derivative(z: tuple[float, float, float, float], f: tuple[float, float], p: RobotParams,
               coriolis: bool = True) -> tuple[float, float, float, float]:
    """zdot [m/s, m/s, m/s^2, m/s^2] of state z under forces f [N] (convenience form of :func:`make_rhs`)."""
    return make_rhs(p, coriolis)(z[0], z[1], z[2], z[3], f[0], f[1])


def plant_from_parameters(values: Mapping) -> tuple[RobotParams, Rhs, tuple[float, float, float, float]]:
    """(robot, state derivative, initial state (l1, l2, l1_dot, l2_dot) [m, m/s]) of a plant's
    parameter values by their table names (the robot constants, coriolis, l1_0 .. l2_dot_0),
    as the co-simulation and model-exchange plants both start; ParameterError (the FMUs'
    "invalid parameter") for a start outside the stroke or a non-finite start."""
    robot = RobotParams.from_parameters(values)
    try:
        check_lengths(values["l1_0"], values["l2_0"], robot)  # the start must lie inside the stroke
    except ConfigurationError as exc:
        raise ParameterError(f"initial lengths l1_0={values['l1_0']!r} m, l2_0={values['l2_0']!r} m: "
                             f"{exc}") from None
    rhs = make_rhs(robot, values["coriolis"])
    z = (values["l1_0"], values["l2_0"], values["l1_dot_0"], values["l2_dot_0"])
    rhs(*z, 0.0, 0.0)  # a finite, well-defined start state (NonFiniteError otherwise)
    return robot, rhs, z
