"""Real-time pacing of the loop to the wall clock, and its statistics."""
from __future__ import annotations

import os
import time
from typing import Callable

import numpy as np

#: real-time pacing: the last part of each wait [s] is spent spinning instead of sleeping
#: (os-level sleeps overshoot by tens of microseconds and the woken process runs cold)
PACING_SPIN = float(os.environ.get("CKC_FMU_PACING_SPIN", "3e-4"))

#: the wall clock [s] and the sleep of the loop and of the pacing (looked up at each run)
clock = time.perf_counter
sleep = time.sleep


class Pacing:
    """Real-time pacing and its statistics [s]: a step t_k -> t_k+1 (set inputs, get outputs, doStep)
    starts no earlier than wall time w0 + k h and misses its deadline when it ends after
    w0 + (k + 1) h; its latency is the time from its start to the end of its doSteps.

    Call order: :meth:`start` (returns the loop's ``wait`` and ``record``), then for each step
    ``ts = wait(k)`` ... ``record(k, ts)``, then :meth:`summary`.
    """

    def __init__(self, step: float, steps: int) -> None:
        self.h = step
        self.spin = min(PACING_SPIN, 0.5 * step)
        self.latencies = np.empty(steps + 1)
        self.misses = 0
        self.late_by_max = 0.0
        self.w0 = 0.0

    def start(self, w0: float) -> tuple[Callable[[int], float], Callable[[int, float], None]]:
        self.w0 = w0
        return self.wait, self.record

    def wait(self, k: int) -> float:
        """Wait for wall time w0 + k h; return the step's start. Sleep most of the wait, then spin:
        a sleeping process wakes up late and runs cold."""
        target = self.w0 + k * self.h
        now = clock()
        if now < target - self.spin:
            sleep(target - self.spin - now)
        while clock() < target:
            pass
        return clock()

    def record(self, k: int, ts: float) -> None:
        """The step t_k -> t_k+1, started at ts, is done now: its deadline is w0 + (k + 1) h."""
        te = clock()
        self.latencies[k] = te - ts
        late = te - (self.w0 + (k + 1) * self.h)
        if late > 0.0:
            self.misses += 1
            if late > self.late_by_max:
                self.late_by_max = late

    def summary(self, steps: int) -> dict:
        """The statistics of the first ``steps`` steps (those that were taken)."""
        lat = self.latencies[:steps]
        return {"realtime": True, "step_s": self.h, "steps": int(lat.size), "deadline_misses": int(self.misses),
                "max_lateness_s": float(self.late_by_max),
                "step_latency_p50_s": float(np.percentile(lat, 50)) if lat.size else 0.0,
                "step_latency_p99_s": float(np.percentile(lat, 99)) if lat.size else 0.0,
                "step_latency_max_s": float(lat.max()) if lat.size else 0.0}
