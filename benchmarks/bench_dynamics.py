"""Plain-float state derivative against a numpy implementation of the same equations.

Prints the time per call of each and their ratio, measured in one run (the machine is
shared and noisy, so only the ratio is meaningful). Run: ``python benchmarks/bench_dynamics.py``.
"""
from __future__ import annotations

import math
import timeit

import numpy as np

from ckc_fmu.core.dynamics import make_rhs
from ckc_fmu.core.params import REPORT as P


def numpy_rhs(z: np.ndarray, f: np.ndarray) -> np.ndarray:
    """The same model written with numpy 2-vectors and a 2x2 solve (the obvious alternative)."""
    d, m1, m, lm, g = P.d, P.m1, P.m, P.lm, P.g
    l, v = z[:2], z[2:]
    l1, l2 = l
    b = np.array([l2 ** 2 - l1 ** 2 + d ** 2, l1 ** 2 - l2 ** 2 + d ** 2])
    qq = 4 * d * d * l1 * l1 - b[1] ** 2
    q = math.sqrt(qq)
    s = (l1 + l2) * lm + 2 * l1 * l2
    ls = l * l
    other = l[::-1]
    grav = (-m1 * g * (2 * b * ls * s - other * lm * qq) - m * g * lm * (2 * ls * b * (l1 + l2) - other * qq)) \
        / (4 * d * ls * other * q)
    c = m1 * lm * (l2 - l1) / (3 * q)
    h = np.array([c * v[1] ** 2, -c * v[0] ** 2])
    acc = np.linalg.solve(np.diag([m1, m1]), f - h - grav)
    return np.concatenate([v, acc])


def main() -> None:
    rhs = make_rhs(P)
    z = (0.84, 0.86, 0.01, -0.02)
    f = (-5.0, -4.0)
    zn, fn = np.array(z), np.array(f)
    assert np.allclose(numpy_rhs(zn, fn), rhs(*z, *f), rtol=1e-12)
    n = 20000
    t_float = min(timeit.repeat(lambda: rhs(*z, *f), number=n, repeat=5)) / n
    t_numpy = min(timeit.repeat(lambda: numpy_rhs(zn, fn), number=n, repeat=5)) / n
    print(f"state derivative, plain floats: {t_float * 1e6:8.2f} us/call")
    print(f"state derivative, numpy       : {t_numpy * 1e6:8.2f} us/call")
    print(f"numpy / floats                : {t_numpy / t_float:8.1f}x")


if __name__ == "__main__":
    main()
