"""Fixed-step integration of the plant over one co-simulation communication step.

Classical fourth-order Runge-Kutta with internal sub-steps: a communication step of size
``h`` is cut into ``n = ceil(h / max_step)`` equal sub-steps, and the force is held
constant over the step (the controller's zero-order hold). The method is explicit and its
result depends only on (z, F, h, max_step), so a plant that saves its state (z) can repeat
a step bit for bit.
"""
from __future__ import annotations

import math
from typing import Callable

from .dynamics import Rhs
from .errors import NonFiniteError, ParameterError

State = tuple[float, float, float, float]
_isfinite = math.isfinite


def substeps(h: float, max_step: float) -> int:
    """Number of equal RK4 sub-steps for a communication step h [s] with sub-steps <= max_step [s]."""
    if not (max_step > 0.0) or math.isinf(max_step):
        raise ParameterError(f"max_step must be a positive finite time in s, got {max_step!r}")
    if not (h >= 0.0) or math.isinf(h):
        raise ParameterError(f"step size must be a non-negative finite time in s, got {h!r}")
    # a small relative slack so that h = k * max_step does not round up to k + 1
    return max(1, math.ceil(h / max_step * (1.0 - 1e-12)))


def rk4(rhs: Rhs, z: State, f1: float, f2: float, h: float, n: int) -> State:
    """Advance state z by time h [s] in n RK4 sub-steps under constant forces f1, f2 [N]."""
    l1, l2, v1, v2 = z
    dt = h / n
    half = 0.5 * dt
    sixth = dt / 6.0
    for _ in range(n):
        a1, b1, c1, d1 = rhs(l1, l2, v1, v2, f1, f2)
        a2, b2, c2, d2 = rhs(l1 + half * a1, l2 + half * b1, v1 + half * c1, v2 + half * d1, f1, f2)
        a3, b3, c3, d3 = rhs(l1 + half * a2, l2 + half * b2, v1 + half * c2, v2 + half * d2, f1, f2)
        a4, b4, c4, d4 = rhs(l1 + dt * a3, l2 + dt * b3, v1 + dt * c3, v2 + dt * d3, f1, f2)
        l1 += sixth * (a1 + 2.0 * (a2 + a3) + a4)
        l2 += sixth * (b1 + 2.0 * (b2 + b3) + b4)
        v1 += sixth * (c1 + 2.0 * (c2 + c3) + c4)
        v2 += sixth * (d1 + 2.0 * (d2 + d3) + d4)
    if not (_isfinite(l1) and _isfinite(l2) and _isfinite(v1) and _isfinite(v2)):
        raise NonFiniteError(f"integration produced a non-finite state l={l1!r}, {l2!r} m, "
                             f"ldot={v1!r}, {v2!r} m/s")
    return (l1, l2, v1, v2)


def advance(rhs: Rhs, z: State, f1: float, f2: float, h: float, max_step: float) -> State:
    """Advance z by one communication step h [s] with sub-steps no longer than max_step [s]."""
    if not (_isfinite(f1) and _isfinite(f2)):
        raise _nonfinite_force(f1, f2)
    return rk4(rhs, z, f1, f2, h, substeps(h, max_step))


def stepper(rhs: Rhs, max_step: float) -> Callable[[State, float, float, float], State]:
    """:func:`advance` bound to one plant's rhs and max_step [s]: ``step(z, f1, f2, h)``, the
    same result bit for bit. A fixed-step master asks the same h at every step, so the
    sub-step count of the latest h is kept, not worked out anew (ParameterError for a bad
    max_step here, for a bad h at its first step)."""
    substeps(0.0, max_step)
    last_h, last_n = math.nan, 0

    def step(z: State, f1: float, f2: float, h: float) -> State:
        nonlocal last_h, last_n
        if not (_isfinite(f1) and _isfinite(f2)):
            raise _nonfinite_force(f1, f2)
        if h != last_h:
            last_n = substeps(h, max_step)
            last_h = h
        return rk4(rhs, z, f1, f2, h, last_n)

    return step


def _nonfinite_force(f1: float, f2: float) -> NonFiniteError:
    return NonFiniteError(f"force must be finite, got F1={f1!r} N, F2={f2!r} N")
