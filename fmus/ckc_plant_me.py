"""CkcPlantME FMU: the manipulator's dynamics for model exchange (FMI 3.0 only; thin adapter over ckc_fmu.core.dynamics).

The continuous states are (l1, l2, l1_dot, l2_dot), published as the outputs of the same
names; der_l1 .. der_l2_dot are their derivatives ``make_rhs(z, F1, F2)``, evaluated at the
time, states and forces the importer set last. The importer's solver integrates them (no
RK4 inside, no communication step, no events). Built by ``ckc-fmu build --fmi 3`` only:
pythonfmu 0.7.0 (FMI 2.0) builds co-simulation FMUs only.
"""
from fmu_glue import TableSlave
from pythonfmu3 import ModelExchange

from ckc_fmu.core.dynamics import plant_from_parameters
from ckc_fmu.core.interfaces import CKC_PLANT_ME, DERIVATIVES
from ckc_fmu.core.kinematics import forward

_PAIRS = DERIVATIVES[CKC_PLANT_ME.model_name]


class CkcPlantME(TableSlave, ModelExchange):
    interface = CKC_PLANT_ME
    preview_outputs = True  # initialize() is pure: outputs readable in Initialization Mode

    def initialize(self):
        self.robot, self.rhs, self.z = plant_from_parameters(self.values)
        self.refresh()
        self._der_vrs = [self._vr[d] for d, _s in _PAIRS]

    def refresh(self):
        l1, l2, v1, v2 = self.z
        x, y = forward(l1, l2, self.robot, stroke=False)
        d = self.rhs(l1, l2, v1, v2, self.values["F1"], self.values["F2"])
        self.out.update(l1=l1, l2=l2, l1_dot=v1, l2_dot=v2, x=x, y=y,
                        **{name: value for (name, _s), value in zip(_PAIRS, d)})
        p = self.robot
        if not (p.l_min <= l1 <= p.l_max and p.l_min <= l2 <= p.l_max):
            self.warn(f"link lengths l1={l1:.6g} m, l2={l2:.6g} m left the actuator stroke "
                      f"[{p.l_min:g}, {p.l_max:g}] m at t={self.time:.9g} s (the model has no end stops)",
                      once_key="stroke")

    @property
    def _vr(self):
        return {var.name: vr for vr, var in self.vars.items()}

    # ------------------------------------------------------------------ model exchange
    def get_number_of_continuous_states(self):
        return len(_PAIRS)

    def get_continuous_states(self):
        return list(self.z)

    def set_continuous_states(self, values):
        self.z = tuple(float(s) for s in values)
        self._stale = True

    def set_time(self, time):
        self.time = float(time)
        self._stale = True

    def get_continuous_state_derivatives(self):
        """The der_* outputs (through their getters: a failure is an FMI error, NaN derivatives)."""
        return self.get_float64(self._der_vrs)

    def core_state(self):
        return list(self.z)

    def set_core_state(self, state):
        self.z = tuple(float(s) for s in state)
