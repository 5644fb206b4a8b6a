"""Kinematics of the closed chain: link lengths (l1, l2) <-> gripper position (x, y).

Actuator 1 hangs from the pin at (0, 0), actuator 2 from the pin at (d, 0); y < 0 below
the platform. Shorthands (MODEL.md): ``B1 = l2^2 - l1^2 + d^2``, ``B2 = l1^2 - l2^2 + d^2``,
``q = sqrt(4 d^2 l1^2 - B2^2)`` [m^2].

Departures from the printed report:

* eq. (2) lacks the factor 1/(2d): here ``y = -q / (2d)``;
* eq. (8) drops the square on B2: here ``q^2 = 4 d^2 l1^2 - B2^2``;
* eq. (11) has the opposite sign on its second row (it differentiates the depth |y|):
  here ``J`` is the derivative of this module's own forward kinematics.

All functions take and return plain floats (they run inside every FMU step).
"""
from __future__ import annotations

import math

from .errors import SingularConfigurationError, StrokeLimitError, UnreachableError
from .params import RobotParams


def q_squared(l1: float, l2: float, d: float) -> float:
    """q^2 = 4 d^2 l1^2 - B2^2 [m^4] (eq. 8, corrected), B2 = l1^2 - l2^2 + d^2; positive
    where the links meet. Plain arithmetic: works elementwise on arrays too."""
    b2 = l1 * l1 - l2 * l2 + d * d
    return 4.0 * d * d * l1 * l1 - b2 * b2


def check_lengths(l1: float, l2: float, p: RobotParams, stroke: bool = True) -> float:
    """Validate a configuration and return q [m^2].

    l1, l2 : float [m]. Raises :class:`UnreachableError` when the links cannot meet,
    :class:`SingularConfigurationError` when the depth |y| < ``p.min_depth`` (q -> 0) and,
    with ``stroke``, :class:`StrokeLimitError` outside ``[p.l_min, p.l_max]``.
    """
    if not (l1 > 0.0 and l2 > 0.0):  # also catches NaN
        raise UnreachableError(f"link lengths must be positive, got l1={l1!r} m, l2={l2!r} m", l1=l1, l2=l2)
    qq = q_squared(l1, l2, p.d)
    if qq <= 0.0:
        raise UnreachableError(
            f"configuration l1={l1:.6g} m, l2={l2:.6g} m is unreachable: the links cannot meet "
            f"across the pin distance d={p.d:g} m", l1=l1, l2=l2)
    q = math.sqrt(qq)
    depth = q / (2.0 * p.d)
    if depth < p.min_depth:
        raise SingularConfigurationError(
            f"configuration l1={l1:.6g} m, l2={l2:.6g} m is near-singular: gripper depth "
            f"{depth:.4g} m is below min_depth={p.min_depth:g} m (q -> 0)", l1=l1, l2=l2)
    if stroke:
        for name, li in (("l1", l1), ("l2", l2)):
            if li < p.l_min or li > p.l_max:
                raise StrokeLimitError(
                    f"{name} = {li:.6g} m is outside the actuator stroke [{p.l_min:g}, {p.l_max:g}] m "
                    f"(configuration l1={l1:.6g} m, l2={l2:.6g} m)", l1=l1, l2=l2)
    return q


def forward(l1: float, l2: float, p: RobotParams, stroke: bool = True) -> tuple[float, float]:
    """Gripper position (x, y) [m] of link lengths l1, l2 [m] (eqs. 1-2, corrected)."""
    return forward_checked(l1, l2, check_lengths(l1, l2, p, stroke), p.d)


def forward_checked(l1: float, l2: float, q: float, d: float) -> tuple[float, float]:
    """:func:`forward` of a configuration already checked: l1, l2 [m], its q [m^2]
    (:func:`check_lengths`), pin distance d [m] -> (x, y) [m]. No checks (hot paths)."""
    return ((l1 * l1 - l2 * l2 + d * d) / (2.0 * d), -q / (2.0 * d))


def inverse(x: float, y: float, p: RobotParams, stroke: bool = True) -> tuple[float, float]:
    """Link lengths (l1, l2) [m] that put the gripper at (x, y) [m]; y must be below the platform."""
    if not (y < 0.0):
        raise UnreachableError(f"point x={x!r} m, y={y!r} m is not below the platform (y must be < 0)", x=x, y=y)
    l1 = math.hypot(x, y)
    l2 = math.hypot(x - p.d, y)
    try:
        check_lengths(l1, l2, p, stroke)
    except (StrokeLimitError, SingularConfigurationError) as exc:
        raise type(exc)(f"point x={x:.6g} m, y={y:.6g} m: {exc}", l1=l1, l2=l2, x=x, y=y) from None
    return (l1, l2)


def jacobian(l1: float, l2: float, p: RobotParams, stroke: bool = True) -> tuple[float, float, float, float]:
    """J with (xdot, ydot) = J (l1dot, l2dot), returned row-major (J11, J12, J21, J22) [1].

    ``J = [[l1/d, -l2/d], [-l1 B1/(q d), -l2 B2/(q d)]]``, the derivative of :func:`forward`.
    """
    return jacobian_checked(l1, l2, check_lengths(l1, l2, p, stroke), p.d)


def jacobian_checked(l1: float, l2: float, q: float, d: float) -> tuple[float, float, float, float]:
    """:func:`jacobian` of a configuration already checked: l1, l2 [m], its q [m^2]
    (:func:`check_lengths`), pin distance d [m] -> (J11, J12, J21, J22) [1]. No checks (hot paths)."""
    b1 = l2 * l2 - l1 * l1 + d * d
    b2 = l1 * l1 - l2 * l2 + d * d
    qd = q * d
    return (l1 / d, -l2 / d, -l1 * b1 / qd, -l2 * b2 / qd)


def jacobian_inverse(l1: float, l2: float, p: RobotParams, stroke: bool = True) -> tuple[float, float, float, float]:
    """J^-1 with (l1dot, l2dot) = J^-1 (xdot, ydot), row-major [1].

    det J = -2 l1 l2 / q, so J^-1 = (1/det) [[J22, -J12], [-J21, J11]] in closed form.
    """
    j11, j12, j21, j22 = jacobian(l1, l2, p, stroke)
    det = j11 * j22 - j12 * j21
    return (j22 / det, -j12 / det, -j21 / det, j11 / det)
