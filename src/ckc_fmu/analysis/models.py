"""What a scenario's roles stand for: the core objects their components describe, and the
columns a run records for them.

A scenario names FMU instances and their parameter values; ``[metrics]`` says which
instance plays which role of :mod:`ckc_fmu.core.roles` (path, controller, plant). The
metrics, the plots, the reference simulation and the studies rebuild from those values
the core objects the FMUs build in their ``initialize``:

==================  =========================================  ===============================
function            gives                                      from
==================  =========================================  ===============================
robot_of            :class:`~ckc_fmu.core.params.RobotParams`   any component's robot constants
path_spec_of        :class:`~ckc_fmu.core.paths.PathSpec`       a path component's parameters
trajectory_of       :class:`~ckc_fmu.core.paths.Trajectory`     a path component
controller_of       :class:`~ckc_fmu.core.control.CartesianPD`  a CartesianPD component
parameter_values    every parameter of an FMU's interface       a component of that FMU
==================  =========================================  ===============================

Values: the scenario's, else the built FMU's start value, else the interface table's start.
Columns are ``f"{instance}.{port}"`` (:func:`column`, :func:`outputs`).
"""
from __future__ import annotations

from typing import Any, Optional

from ..core.control import CartesianPD
from ..core.errors import InputError
from ..core.interfaces import CARTESIAN_PD, Interface
from ..core.params import REPORT, RobotParams
from ..core.paths import PathSpec, Trajectory
from ..core.roles import ROLES, Role

# ---------------------------------------------------------------------------------------
# roles: instance, component, recorded columns

def instance(scenario, role: Role) -> str:
    """The instance that plays ``role`` in the scenario's ``[metrics]``; InputError if none does."""
    name = getattr(scenario.metrics, role.name)
    if name is None:
        raise InputError(f"{scenario.file}: metrics.{role.name} names no {role.name} instance")
    return name


def component(scenario, role: Role):
    """The component that plays ``role`` (:func:`instance`)."""
    return scenario.component(instance(scenario, role))


def has_roles(scenario) -> bool:
    """True when ``[metrics]`` names an instance for every role."""
    return all(getattr(scenario.metrics, name) is not None for name in ROLES)


def column(scenario, role: Role, port: str) -> str:
    """The result column ``instance.port`` of a role's port."""
    return f"{instance(scenario, role)}.{port}"


def outputs(result, scenario, role: Role) -> dict:
    """The recorded outputs of a role: port -> column of ``result`` (a master or reference Result)."""
    return {port: result.column(column(scenario, role, port)) for port in role.outputs}


# ---------------------------------------------------------------------------------------
# core objects

def robot_of(component) -> RobotParams:
    """The robot constants of a component (a plant without them, e.g. HardwarePlant: the report's)."""
    return RobotParams.from_parameters(component.parameter_values(), REPORT)


def path_spec_of(component) -> PathSpec:
    """The PathSpec of a path component, as the FMU builds it (:meth:`PathSpec.from_parameters`)."""
    return PathSpec.from_parameters(component.parameter_values())


def trajectory_of(component, robot: Optional[RobotParams] = None) -> Trajectory:
    """The desired trajectory of a path component (robot: default the component's own constants)."""
    return Trajectory(path_spec_of(component), robot if robot is not None else robot_of(component))


def controller_of(component, t0: float = 0.0) -> CartesianPD:
    """The sampled law of a CartesianPD component, first sample at t0 [s], built as the FMU
    builds it (:meth:`CartesianPD.from_parameters` of every parameter of its table)."""
    return CartesianPD.from_parameters(parameter_values(component, CARTESIAN_PD), t0)


def parameter_values(component, interface: Interface) -> dict[str, Any]:
    """Every parameter of ``interface``: name -> the component's value.

    InputError naming the component when it is not an instance of that FMU, or when the
    scenario sets a parameter the table does not have (a value nothing would honour).
    """
    where = f"components.{component.name}"
    if component.model != interface.model_name:
        raise InputError(f"{where}: expected a {interface.model_name} (the core model this analysis "
                         f"rebuilds), got a {component.model}")
    table = interface.of("parameter")
    known = {v.name for v in table}
    for name, _ in component.parameters:
        if name not in known:
            raise InputError(f"{where}.parameters.{name}: {interface.model_name} has no such parameter")
    return {v.name: component.parameter(v.name, v.start) for v in table}
