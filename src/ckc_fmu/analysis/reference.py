"""The independent reference: the same closed loop as one monolithic Python/scipy simulation.

No FMI and no co-simulation master: the path (:class:`~ckc_fmu.core.paths.Trajectory`) and
the sampled controller (:class:`~ckc_fmu.core.control.CartesianPD`) are called directly at
every communication point t_k = t0 + k h, and the plant's equations of motion
(:func:`~ckc_fmu.core.dynamics.make_rhs`) are integrated from t_k to t_{k+1} with the force
held, by ``scipy.integrate.solve_ivp`` (DOP853) at a tight tolerance instead of the
plant FMU's fixed-step RK4. Zero delay: the controller samples the plant state and the
set-point of time t_k, as the Gauss-Seidel master arranges it.

:func:`simulate` reads the same scenario (parameters of the path, controller and plant
instances named in its ``[metrics]`` roles) and returns a :class:`~ckc_fmu.cosim.master.Result`
with the co-simulation's column names, so the two can be compared column by column.
"""
from __future__ import annotations

import math
import time
from typing import Optional

import numpy as np

from ..core.control import CartesianPD, PDGains
from ..core.dynamics import make_rhs
from ..core.errors import InputError
from ..core.kinematics import forward
from ..core.params import NAMES, RobotParams
from ..core.paths import PathSpec, Trajectory
from ..cosim.scenario import Component, Scenario

_NAN_FIELDS = ("start_x", "start_y", "path_start_x", "circle_start_angle")


def robot_of(comp: Component) -> RobotParams:
    """RobotParams from a component's robot parameters (scenario values, else its start values)."""
    return RobotParams(**{n: float(comp.parameter(n, getattr(RobotParams(), n))) for n in NAMES})


def path_spec_of(comp: Component) -> PathSpec:
    """The PathSpec of a path component (its parameters named like PathSpec's fields; NaN = None)."""
    from dataclasses import fields

    kw = {}
    for f in fields(PathSpec):
        v = comp.parameter(f.name, getattr(PathSpec(), f.name))
        if f.name in _NAN_FIELDS and isinstance(v, float) and math.isnan(v):
            v = None
        if f.name == "direction" and v is not None:
            v = int(v)
        kw[f.name] = v
    return PathSpec(**kw)


def trajectory_of(scenario: Scenario) -> Trajectory:
    """The desired trajectory of the scenario's path instance (metrics role ``path``)."""
    r = scenario.metrics
    if r.path is None:
        raise InputError(f"{scenario.file}: metrics.path names no path instance")
    comp = scenario.component(r.path)
    return Trajectory(path_spec_of(comp), robot_of(comp))


def simulate(scenario: Scenario, rtol: float = 1e-10, atol: float = 1e-13,
             stop: Optional[float] = None, delay: bool = False) -> "Result":
    """Monolithic closed loop of the scenario's path, controller and plant [SI units].

    rtol, atol : solve_ivp tolerances (atol in m and m/s); stop : [s] overrides the stop time;
    delay : the controller sees the set-point and measurement of the previous communication
    point (one step of delay, what the Jacobi algorithm does); default: the same instant.
    """
    from scipy.integrate import solve_ivp

    from ..cosim.master import Result

    r = scenario.metrics
    if None in (r.path, r.controller, r.plant):
        raise InputError(f"{scenario.file}: the reference needs metrics.path, .controller and .plant")
    ex = scenario.experiment
    traj = trajectory_of(scenario)
    ctl_c, plant_c = scenario.component(r.controller), scenario.component(r.plant)
    gains = PDGains(*(float(ctl_c.parameter(n)) for n in ("kp1", "kp2", "kd1", "kd2")))
    law = CartesianPD(robot_of(ctl_c), gains, float(ctl_c.parameter("sample_period")),
                      float(ctl_c.parameter("force_limit", 0.0)),
                      bool(ctl_c.parameter("gravity_feedforward", False)), t0=ex.start)
    robot = robot_of(plant_c)
    rhs = make_rhs(robot, bool(plant_c.parameter("coriolis", True)))
    z = [float(plant_c.parameter(n)) for n in ("l1_0", "l2_0", "l1_dot_0", "l2_dot_0")]
    t0, h = ex.start, ex.step
    n_steps = ex.steps if stop is None else int(round((stop - t0) / h))
    cols = ("time", f"{r.path}.x_d", f"{r.path}.y_d", f"{r.path}.vx_d", f"{r.path}.vy_d",
            f"{r.controller}.F1", f"{r.controller}.F2", f"{r.plant}.l1", f"{r.plant}.l2",
            f"{r.plant}.l1_dot", f"{r.plant}.l2_dot", f"{r.plant}.x", f"{r.plant}.y")
    data = np.empty((n_steps + 1, len(cols)))
    w0 = time.perf_counter()
    for k in range(n_steps + 1):
        t = t0 + k * h
        xd, yd, vxd, vyd = traj.evaluate(t - t0)
        seen = (xd, yd, vxd, vyd, z[0], z[1])
        if delay and k > 0:
            f1, f2 = law.output(t, *previous)
        else:
            f1, f2 = law.output(t, *seen)
        previous = seen
        x, y = forward(z[0], z[1], robot, stroke=False)
        data[k] = (t, xd, yd, vxd, vyd, f1, f2, z[0], z[1], z[2], z[3], x, y)
        if k == n_steps:
            break
        sol = solve_ivp(lambda _t, s: rhs(s[0], s[1], s[2], s[3], f1, f2), (t, t + h), z,
                        method="DOP853", rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(f"reference integration failed at t = {t:g} s: {sol.message}")
        z = list(sol.y[:, -1])
    return Result(cols, data, True, steps=n_steps, wall_time=time.perf_counter() - w0)
