"""FMI floor: a plant with the CkcPlant ports and trivial maths (one explicit Euler step)."""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class FloorPlant(Fmi2Slave):
    """l_dot += F h, l += l_dot h: no robot, no sub-steps."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.F1 = self.F2 = 0.0
        self.l1, self.l2 = 0.838, 0.859
        self.l1_dot = self.l2_dot = 0.0
        self.x, self.y = 0.34432, -0.76399
        for name in ("F1", "F2"):
            self.register_variable(Real(name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous))
        for name in ("l1", "l2", "l1_dot", "l2_dot", "x", "y"):
            self.register_variable(Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous))

    def do_step(self, current_time, step_size):
        self.l1_dot += 1e-3 * self.F1 * step_size
        self.l2_dot += 1e-3 * self.F2 * step_size
        self.l1 += self.l1_dot * step_size
        self.l2 += self.l2_dot * step_size
        self.x, self.y = self.l1 - 0.49, -self.l2
        return True
