"""Cost of gain scheduling inside the controller step: on-line exact solve vs a precomputed table.

Measures, in one run, the time per :meth:`ckc_fmu.core.control.CartesianPD.sample` call with
fixed gains, with the on-line schedule (:class:`ckc_fmu.core.gain_schedule.GainSchedule`: K(l)
plus a Newton solve of the cubic) and with a bilinear table over (l1, l2) built from the
same schedule, and the table's worst pole error on the three paths. The machine is shared
and noisy: only the ratios are meaningful. Run: ``python benchmarks/bench_schedule.py``.
"""
from __future__ import annotations

import timeit

from ckc_fmu.analysis import design as D
from ckc_fmu.core.control import CartesianPD, PDGains
from ckc_fmu.core.gain_schedule import GainSchedule
from ckc_fmu.core.kinematics import forward
from ckc_fmu.core.params import REPORT as P


class TableSchedule:
    """Bilinear interpolation of a schedule on an n x n grid over [lo, hi]^2 (the alternative measured here)."""

    def __init__(self, sched, lo: float, hi: float, n: int) -> None:
        self.lo, self.h, self.n = lo, (hi - lo) / (n - 1), n
        self.tab = [[sched(lo + i * self.h, lo + j * self.h) for j in range(n)] for i in range(n)]

    def __call__(self, l1: float, l2: float):
        u, v = (l1 - self.lo) / self.h, (l2 - self.lo) / self.h
        i, j = min(max(int(u), 0), self.n - 2), min(max(int(v), 0), self.n - 2)
        fu, fv = u - i, v - j
        a, b, c, d = self.tab[i][j], self.tab[i + 1][j], self.tab[i][j + 1], self.tab[i + 1][j + 1]
        return tuple((1 - fu) * (1 - fv) * a[k] + fu * (1 - fv) * b[k] + (1 - fu) * fv * c[k] + fu * fv * d[k]
                     for k in range(4))


def per_call(law: CartesianPD, n: int = 20000) -> float:
    xd, yd = forward(*P.home, P)
    state = {"k": 0}

    def one() -> None:
        k = state["k"] = state["k"] + 1
        law.sample(k * 1e-3, xd, yd, 0.0, 0.0, 0.8381 + 1e-6 * (k % 7), 0.8589)

    return min(timeit.repeat(one, number=n, repeat=5)) / n


def main() -> None:
    poles = D.report_poles(P)
    online = GainSchedule(poles, P)
    table = TableSchedule(online, 0.78, 1.05, 28)          # 1 cm grid over the links' range on the paths
    confs = [l for pts in D.workspace_configurations(P, 60).values() for l in pts]

    def worst(s) -> float:
        return max(max(min(abs(a - r) for a in D.eigenvalues(s(*l), *l, P)) / abs(r) for r in poles) for l in confs)

    t_fixed = per_call(CartesianPD(P, PDGains()))
    t_online = per_call(CartesianPD(P, PDGains(), schedule=online))
    t_table = per_call(CartesianPD(P, PDGains(), schedule=table))
    n = 50000
    t_s_online = min(timeit.repeat(lambda: online(0.9, 0.91), number=n, repeat=5)) / n
    t_s_table = min(timeit.repeat(lambda: table(0.9, 0.91), number=n, repeat=5)) / n
    print(f"CartesianPD.sample, fixed gains     : {t_fixed * 1e6:7.2f} us/call")
    print(f"CartesianPD.sample, on-line schedule: {t_online * 1e6:7.2f} us/call  ({t_online / t_fixed:.2f}x fixed)")
    print(f"CartesianPD.sample, table schedule  : {t_table * 1e6:7.2f} us/call  ({t_table / t_fixed:.2f}x fixed)")
    print(f"schedule call alone: on-line {t_s_online * 1e6:.2f} us, table {t_s_table * 1e6:.2f} us "
          f"(table / on-line {t_s_table / t_s_online:.2f}x)")
    print(f"worst relative pole error over {len(confs)} path configurations: on-line {worst(online):.2e}, "
          f"table (28 x 28, 1 cm) {worst(table):.2e}")


if __name__ == "__main__":
    main()
