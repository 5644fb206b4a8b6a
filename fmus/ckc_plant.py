"""CkcPlant FMU: the manipulator's nonlinear dynamics (thin adapter over ckc_fmu.core.dynamics/integrator).

Forces F1, F2 [N] in (held over each communication step), link lengths, rates and the
gripper position out. Each communication step h is integrated by RK4 in
ceil(h / max_step) equal sub-steps. The complete state is (l1, l2, l1_dot, l2_dot): the
integrator keeps nothing else, so a saved and restored FMU state repeats a step bit for bit.
"""
from fmu_glue import TableSlave

from ckc_fmu.core.dynamics import make_rhs
from ckc_fmu.core.errors import ConfigurationError, ParameterError
from ckc_fmu.core.integrator import advance, substeps
from ckc_fmu.core.interfaces import CKC_PLANT
from ckc_fmu.core.kinematics import check_lengths, forward
from ckc_fmu.core.params import NAMES, RobotParams


class CkcPlant(TableSlave):
    interface = CKC_PLANT
    preview_outputs = True  # initialize() is pure: outputs readable in Initialization Mode

    def initialize(self):
        v = self.values
        self.robot = RobotParams(**{n: v[n] for n in NAMES})
        substeps(0.0, v["max_step"])                     # ParameterError for a bad max_step
        try:
            check_lengths(v["l1_0"], v["l2_0"], self.robot)  # the start must lie inside the stroke
        except ConfigurationError as exc:
            raise ParameterError(f"initial lengths l1_0={v['l1_0']!r} m, l2_0={v['l2_0']!r} m: {exc}") from None
        self.rhs = make_rhs(self.robot, v["coriolis"])
        self.z = (v["l1_0"], v["l2_0"], v["l1_dot_0"], v["l2_dot_0"])
        self.rhs(*self.z, 0.0, 0.0)                      # a finite, well-defined start state
        self.publish()

    def step(self, t, h):
        v = self.values
        self.z = advance(self.rhs, self.z, v["F1"], v["F2"], h, v["max_step"])
        self.time = t + h  # the state is at t + h (named by publish's stroke warning)
        self.publish()

    def publish(self):
        l1, l2, v1, v2 = self.z
        x, y = forward(l1, l2, self.robot, stroke=False)
        self.out.update(l1=l1, l2=l2, l1_dot=v1, l2_dot=v2, x=x, y=y)
        p = self.robot
        if not (p.l_min <= l1 <= p.l_max and p.l_min <= l2 <= p.l_max):
            self.warn(f"link lengths l1={l1:.6g} m, l2={l2:.6g} m left the actuator stroke "
                      f"[{p.l_min:g}, {p.l_max:g}] m at t={self.time:.9g} s (the model has no end stops)",
                      once_key="stroke")

    def core_state(self):
        return list(self.z)

    def set_core_state(self, state):
        self.z = tuple(float(s) for s in state)
