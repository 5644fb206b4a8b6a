"""PathGenerator FMU: desired position and velocity (thin adapter over ckc_fmu.core.paths.Trajectory).

The outputs at communication point t are Trajectory.evaluate(t - t_start); they depend on
no input. Optional parameters (start point, path start) use NaN for "default"; ``kind``
picks the curve, which reads only its own parameters.
"""
from fmu_glue import TableSlave

from ckc_fmu.core.interfaces import PATH_GENERATOR
from ckc_fmu.core.params import RobotParams
from ckc_fmu.core.paths import PathSpec, Trajectory


class PathGenerator(TableSlave):
    interface = PATH_GENERATOR
    preview_outputs = True  # initialize() is pure: outputs readable in Initialization Mode

    def initialize(self):
        robot = RobotParams.from_parameters(self.values)
        self.trajectory = Trajectory(PathSpec.from_parameters(self.values), robot)
        self.publish()

    def step(self, t, h):
        self.time = t + h
        self.publish()

    def publish(self):
        x, y, vx, vy = self.trajectory.evaluate(self.time - self.start_time)
        self.out.update(x_d=x, y_d=y, vx_d=vx, vy_d=vy)
