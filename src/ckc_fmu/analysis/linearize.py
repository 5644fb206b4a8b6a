"""Linearization of the plant (eqs. 12-15) and the PD closed loop (eq. 18).

About an equilibrium configuration l0 held still by F0 = G(l0):

    zdot = A z + B F,   W = C z,   z = (l1, l2, l1dot, l2dot) - (l0, 0)

with ``A = [[0, I], [-(1/m1) dG/dl, 0]]``, ``B = [[0], [I/m1]]``, ``C = [I, 0]``. H is
quadratic in the velocities and drops out. ``dG/dl`` is the Hessian of the gravity
potential ``V = g y(l) S(l)`` (see :func:`ckc_fmu.core.dynamics.potential`), computed in
closed form from the derivatives of ``q^2`` (:func:`ckc_fmu.core.dynamics.gravity_stiffness`);
the tests check it against finite differences of G. The Hessian is symmetric, so A(3,2) = A(4,1): the report's printed A(3,2) = 17.97 is a
typo (its own equations give 33.54 at home).
"""
from __future__ import annotations

import numpy as np

from ..core.dynamics import gravity_stiffness
from ..core.params import RobotParams


def gravity_jacobian(l1: float, l2: float, p: RobotParams) -> np.ndarray:
    """dG/dl [N/m], (2, 2) symmetric ndarray: the Hessian of the gravity potential
    (:func:`ckc_fmu.core.dynamics.gravity_stiffness`, closed form from the derivatives of q^2)."""
    k11, k22, k12 = gravity_stiffness(l1, l2, p)
    return np.array([[k11, k12], [k12, k22]])


def linearize(l1: float, l2: float, p: RobotParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A (4, 4) [1/s^2, 1], B (4, 2) [1/kg], C (2, 4) [1] of eqs. (12)-(15) at l = (l1, l2) [m]."""
    a = np.zeros((4, 4))
    a[0, 2] = a[1, 3] = 1.0
    a[2:, :2] = -gravity_jacobian(l1, l2, p) / p.m1
    b = np.zeros((4, 2))
    b[2, 0] = b[3, 1] = 1.0 / p.m1
    c = np.zeros((2, 4))
    c[0, 0] = c[1, 1] = 1.0
    return a, b, c


def closed_loop(a: np.ndarray, b: np.ndarray, c: np.ndarray, kp: tuple[float, float],
                kd: tuple[float, float]) -> np.ndarray:
    """Closed-loop matrix ``(I + B D C)^-1 (A - B P C)`` of eq. (18), P = diag(kp) [N/m], D = diag(kd) [N s/m].

    The derivative term acts on the output rate ``C zdot``; with ``C = [I, 0]`` that is the
    joint velocity, so eq. (18) is solved for zdot.
    """
    pm = np.diag(np.asarray(kp, dtype=float))
    dm = np.diag(np.asarray(kd, dtype=float))
    n = a.shape[0]
    return np.linalg.solve(np.eye(n) + b @ dm @ c, a - b @ pm @ c)


def closed_loop_eigenvalues(l1: float, l2: float, p: RobotParams, kp: tuple[float, float],
                            kd: tuple[float, float]) -> np.ndarray:
    """Eigenvalues [1/s] of the continuous PD closed loop at l = (l1, l2) [m], sorted by imaginary part."""
    ev = np.linalg.eigvals(closed_loop(*linearize(l1, l2, p), kp, kd))
    return ev[np.argsort(ev.imag)]
