"""CartesianPD FMU: the report's Fig. 2 controller (thin adapter over ckc_fmu.core.control.CartesianPD).

Outputs are direct feedthrough: reading an output (or calling fmi2DoStep) at a
communication point t at or after a due sample instant makes the law sample *then*, with
the inputs present at that moment; between samples the held force is returned. See
docs/fmus.md for the exact timing semantics.
"""
from fmu_glue import TableSlave

from ckc_fmu.core import control
from ckc_fmu.core.interfaces import CARTESIAN_PD


class CartesianPD(TableSlave):
    interface = CARTESIAN_PD

    def initialize(self):
        self.law = control.CartesianPD.from_parameters(self.values, self.start_time)

    def refresh(self):
        v = self.values
        law = self.law
        f1, f2 = law.output(self.time, v["x_d"], v["y_d"], v["vx_d"], v["vy_d"], v["l1"], v["l2"])
        out = self.out
        out["F1"], out["F2"], out["x"], out["y"] = f1, f2, law.x, law.y
        if law.missed_samples:
            self.warn(f"communication step longer than sample_period={law.sample_period:g} s: the "
                      f"controller samples only at communication points ({law.missed_samples} sample "
                      f"instants skipped by t={self.time:.9g} s)", once_key="missed")

    def step(self, t, h):
        if self._stale:  # take the sample due at t even if no output was read since the inputs changed
            self._stale = False
            self.refresh()

    def core_state(self):
        return list(self.law.get_state())

    def set_core_state(self, state):
        self.law.set_state(tuple(state))
        if self.law.samples:
            self.out.update(F1=self.law.f1, F2=self.law.f2, x=self.law.x, y=self.law.y)
