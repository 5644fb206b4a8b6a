"""FMI floor: a path generator with the PathGenerator ports and trivial maths (a straight line)."""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class FloorPath(Fmi2Slave):
    """x_d, y_d [m] move along a straight line at vx_d, vy_d [m/s]: no path logic at all."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.x_d, self.y_d = 0.34432, -0.76399
        self.vx_d, self.vy_d = 0.012, -0.012
        for name in ("x_d", "y_d", "vx_d", "vy_d"):
            self.register_variable(Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous))

    def do_step(self, current_time, step_size):
        self.x_d += self.vx_d * step_size
        self.y_d += self.vy_d * step_size
        return True
