"""PathGenerator FMU: desired position and velocity (thin adapter over ckc_fmu.core.paths.Trajectory).

The outputs at communication point t are Trajectory.evaluate(t - t_start); they depend on
no input. Optional parameters (start point, path start) use NaN for "default".
"""
from fmu_glue import TableSlave

from ckc_fmu.core.interfaces import PATH_GENERATOR
from ckc_fmu.core.params import NAMES, RobotParams
from ckc_fmu.core.paths import PathSpec, Trajectory

_SPEC_FIELDS = ("kind", "speed", "direction", "length", "laps", "line_unit", "sinusoid_unit",
                "sinusoid_angle_unit", "circle_unit", "start_x", "start_y", "approach_time",
                "path_start_x", "circle_start_angle")


class PathGenerator(TableSlave):
    interface = PATH_GENERATOR
    preview_outputs = True  # initialize() is pure: outputs readable in Initialization Mode

    def initialize(self):
        v = self.values
        robot = RobotParams(**{n: v[n] for n in NAMES})
        self.trajectory = Trajectory(PathSpec(**{f: v[f] for f in _SPEC_FIELDS}), robot)
        self.publish()

    def step(self, t, h):
        self.time = t + h
        self.publish()

    def publish(self):
        x, y, vx, vy = self.trajectory.evaluate(self.time - self.start_time)
        self.out.update(x_d=x, y_d=y, vx_d=vx, vy_d=vy)
