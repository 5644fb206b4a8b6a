"""CkcPlant FMU: the manipulator's nonlinear dynamics (thin adapter over ckc_fmu.core.dynamics/integrator).

Forces F1, F2 [N] in (held over each communication step), link lengths, rates and the
gripper position out. Each communication step h is integrated by RK4 in
ceil(h / max_step) equal sub-steps. The complete state is (l1, l2, l1_dot, l2_dot): the
integrator keeps nothing else, so a saved and restored FMU state repeats a step bit for bit.
"""
from fmu_glue import TableSlave

from ckc_fmu.core.dynamics import plant_from_parameters
from ckc_fmu.core.integrator import advance, substeps
from ckc_fmu.core.interfaces import CKC_PLANT
from ckc_fmu.core.kinematics import forward


class CkcPlant(TableSlave):
    interface = CKC_PLANT
    preview_outputs = True  # initialize() is pure: outputs readable in Initialization Mode

    def initialize(self):
        substeps(0.0, self.values["max_step"])           # ParameterError for a bad max_step
        self.robot, self.rhs, self.z = plant_from_parameters(self.values)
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
