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
with the co-simulation's column names (every output of every role of
:mod:`ckc_fmu.core.roles`), so the two can be compared column by column.

The controller is built as the CartesianPD FMU builds it
(:func:`~ckc_fmu.analysis.models.controller_of`), so every controller parameter is
honoured; the plant honours every CkcPlant parameter but ``max_step`` (the FMU's RK4
sub-step), which the integrator's tolerances replace. Components of another model, or
parameters their table lacks, are bad input (InputError), never silently dropped.
"""
from __future__ import annotations

import time
from typing import Optional

import numpy as np

from ..core.dynamics import make_rhs
from ..core.errors import InputError
from ..core.interfaces import CKC_PLANT, PATH_GENERATOR
from ..core.kinematics import forward
from ..core.roles import CONTROLLER, GRIPPER, PATH, PLANT, ROLES
from ..cosim.master import Result
from ..cosim.scenario import Scenario
from .models import column, component, controller_of, has_roles, parameter_values, robot_of, trajectory_of

#: the plant's state z in the order of :func:`~ckc_fmu.core.dynamics.make_rhs`: lengths [m], rates [m/s]
STATE = ("l1", "l2", "l1_dot", "l2_dot")


class Plant:
    """CkcPlant's equations of motion from a CkcPlant component, integrated by solve_ivp.

    rtol, atol : DOP853 tolerances (atol in m and m/s) in place of the FMU's RK4 sub-step max_step.
    """

    def __init__(self, comp, rtol: float, atol: float) -> None:
        v = parameter_values(comp, CKC_PLANT)
        self.robot = robot_of(comp)
        self.rhs = make_rhs(self.robot, bool(v["coriolis"]))
        self.z = [float(v[f"{n}_0"]) for n in STATE]
        self.rtol, self.atol = rtol, atol

    def outputs(self) -> dict[str, float]:
        """The plant role's outputs by port: state and gripper position (forward kinematics)."""
        out = dict(zip(STATE, self.z))
        out.update(zip(GRIPPER, forward(self.z[0], self.z[1], self.robot, stroke=False)))
        return out

    def advance(self, t: float, h: float, f1: float, f2: float) -> None:
        """Integrate from t to t + h [s] with the forces f1, f2 [N] held."""
        from scipy.integrate import solve_ivp

        sol = solve_ivp(lambda _t, s: self.rhs(s[0], s[1], s[2], s[3], f1, f2), (t, t + h), self.z,
                        method="DOP853", rtol=self.rtol, atol=self.atol)
        if not sol.success:
            raise RuntimeError(f"reference integration failed at t = {t:g} s: {sol.message}")
        self.z = list(sol.y[:, -1])


def simulate(scenario: Scenario, rtol: float = 1e-10, atol: float = 1e-13,
             stop: Optional[float] = None, delay: bool = False) -> Result:
    """Monolithic closed loop of the scenario's path, controller and plant [SI units].

    rtol, atol : solve_ivp tolerances (atol in m and m/s); stop : [s] overrides the stop time;
    delay : the controller sees the set-point and measurement of the previous communication
    point (one step of delay, what the Jacobi algorithm does); default: the same instant.
    """

    if not has_roles(scenario):
        raise InputError(f"{scenario.file}: the reference needs metrics.path, .controller and .plant")
    ex = scenario.experiment
    path = component(scenario, PATH)
    parameter_values(path, PATH_GENERATOR)  # a PathGenerator: the trajectory reads all its parameters
    traj = trajectory_of(path)
    law = controller_of(component(scenario, CONTROLLER), t0=ex.start)
    plant = Plant(component(scenario, PLANT), rtol, atol)
    t0, h = ex.start, ex.step
    n_steps = ex.steps if stop is None else int(round((stop - t0) / h))
    ports = [(role, port) for role in ROLES.values() for port in role.outputs]
    data = np.empty((n_steps + 1, 1 + len(ports)))
    previous = None
    w0 = time.perf_counter()
    for k in range(n_steps + 1):
        t = t0 + k * h
        out = dict(zip(PATH.outputs, traj.evaluate(t - t0)), **plant.outputs())
        seen = tuple(out[n] for n in CONTROLLER.inputs)
        out.update(zip(CONTROLLER.outputs, law.output(t, *(previous if delay and k > 0 else seen))))
        previous = seen
        data[k] = (t, *(out[port] for _, port in ports))
        if k < n_steps:
            plant.advance(t, h, *(out[n] for n in PLANT.inputs))
    cols = ("time",) + tuple(column(scenario, role, port) for role, port in ports)
    return Result(cols, data, True, steps=n_steps, wall_time=time.perf_counter() - w0)
