"""CkcPlant FMU: the manipulator's nonlinear dynamics (thin adapter over ckc_fmu.core.dynamics/integrator).

Forces F1, F2 [N] in (held over each communication step), link lengths, rates and the
gripper position out. Each communication step h is integrated by RK4 in
ceil(h / max_step) equal sub-steps. The complete state is (l1, l2, l1_dot, l2_dot): the
integrator keeps nothing else, so a saved and restored FMU state repeats a step bit for bit.
"""
from fmu_glue import TableSlave

from ckc_fmu.core.dynamics import plant_from_parameters
from ckc_fmu.core.integrator import stepper, substeps
from ckc_fmu.core.interfaces import CKC_PLANT
from ckc_fmu.core.kinematics import forward


class CkcPlant(TableSlave):
    interface = CKC_PLANT
    preview_outputs = True  # initialize() is pure: outputs readable in Initialization Mode

    def initialize(self):
        substeps(0.0, self.values["max_step"])           # ParameterError for a bad max_step
        self.robot, self.rhs, self.z = plant_from_parameters(self.values)
        self.integrate = stepper(self.rhs, self.values["max_step"])
        self.stroke = (self.robot.l_min, self.robot.l_max)
        self.publish()

    def step(self, t, h):
        v = self.values
        self.z = self.integrate(self.z, v["F1"], v["F2"], h)
        self.time = t + h  # the state is at t + h (named by publish's stroke warning)
        self.publish()

    def publish(self):
        l1, l2, v1, v2 = z = self.z
        x, y = forward(l1, l2, self.robot, stroke=False)
        out = self.out  # item by item: an update(**kwargs) builds a dict per step
        out["l1"], out["l2"], out["l1_dot"], out["l2_dot"], out["x"], out["y"] = z + (x, y)
        lo, hi = self.stroke
        if not (lo <= l1 <= hi and lo <= l2 <= hi):
            self.warn(f"link lengths l1={l1:.6g} m, l2={l2:.6g} m left the actuator stroke "
                      f"[{lo:g}, {hi:g}] m at t={self.time:.9g} s (the model has no end stops)",
                      once_key="stroke")

    def core_state(self):
        return list(self.z)

    def set_core_state(self, state):
        self.z = tuple(float(s) for s in state)
