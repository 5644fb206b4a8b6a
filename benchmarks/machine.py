"""The machine's state beside a measurement (shared by the benchmarks): CPU time counters,
the hypervisor's steal time between two readings, and the load average."""
from __future__ import annotations

import os


def cpu_ticks() -> list[int]:
    """The machine's CPU time counters (the ``cpu`` line of /proc/stat, in clock ticks:
    user nice system idle iowait irq softirq steal ...), or [] where there are none."""
    try:
        with open("/proc/stat") as f:
            return [int(x) for x in f.readline().split()[1:]]
    except (OSError, ValueError):
        return []


def steal_percent(before: list[int], after: list[int]) -> float:
    """Share [%] of all CPU time between two :func:`cpu_ticks` that the hypervisor gave to other
    guests (steal): time in which no process of this machine ran, whatever its priority."""
    if len(before) < 8 or len(after) < 8:
        return float("nan")
    d = [b - a for a, b in zip(before[:8], after[:8])]
    return 100.0 * d[7] / sum(d) if sum(d) > 0 else float("nan")


def busy_percent(before: list[int], after: list[int]) -> float:
    """Share [%] of all CPU time between two :func:`cpu_ticks` in which this machine's CPUs
    ran something (everything but idle, iowait and steal)."""
    if len(before) < 8 or len(after) < 8:
        return float("nan")
    d = [b - a for a, b in zip(before[:8], after[:8])]
    total = sum(d)
    return 100.0 * (total - d[3] - d[4] - d[7]) / total if total > 0 else float("nan")


def load_text() -> str:
    """``load average 0.71, 0.80, 0.62 (1, 5, 15 min) on 2 cores``."""
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f}, {five:.2f}, {fifteen:.2f} (1, 5, 15 min) on {os.cpu_count()} cores"
