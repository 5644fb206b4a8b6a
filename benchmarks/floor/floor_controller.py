"""FMI floor: a controller with the CartesianPD ports and trivial maths (a gain on the errors)."""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class FloorController(Fmi2Slave):
    """F1, F2 [N] = k * (set-point - measurement), computed when read (direct feedthrough)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.x_d = self.y_d = self.vx_d = self.vy_d = 0.0
        self.l1, self.l2 = 0.838, 0.859
        for name in ("x_d", "y_d", "vx_d", "vy_d", "l1", "l2"):
            self.register_variable(Real(name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous))
        self.register_variable(Real("F1", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    getter=lambda: 10.0 * (self.x_d - self.l1)))
        self.register_variable(Real("F2", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    getter=lambda: 10.0 * (self.y_d - self.l2)))
        self.register_variable(Real("x", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    getter=lambda: self.l1))
        self.register_variable(Real("y", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    getter=lambda: self.l2))

    def do_step(self, current_time, step_size):
        return True
