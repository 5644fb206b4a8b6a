"""The roles of the report's Fig. 2 loop and the ports each one needs.

A scenario's components play roles: the **path** (trajectory generator) produces the
set-point, the **controller** turns set-point and measurement into forces, the **plant**
(simulated or hardware-backed) turns forces into link lengths and the gripper position.
The scenario checker, the master's divergence guard, the metrics, the plots and the
reference simulation all ask this table which ports a role has; no other module lists them.

==========  ==========================================  ===========================
role        outputs it must have                        inputs it is fed
==========  ==========================================  ===========================
path        x_d, y_d [m], vx_d, vy_d [m/s]              --
controller  F1, F2 [N]                                  x_d, y_d, vx_d, vy_d, l1, l2
plant       x, y, l1, l2 [m], l1_dot, l2_dot [m/s]      F1, F2
==========  ==========================================  ===========================
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Role:
    """name : the role (also the default instance name in the standard scenarios);
    outputs : the outputs an instance must have to play it; inputs : the inputs the
    standard wiring feeds it (output of another role of the same name)."""

    name: str
    outputs: tuple[str, ...]
    inputs: tuple[str, ...]
    description: str


PATH = Role("path", ("x_d", "y_d", "vx_d", "vy_d"), (),
            "the desired trajectory: set-point position [m] and velocity [m/s]")
CONTROLLER = Role("controller", ("F1", "F2"), ("x_d", "y_d", "vx_d", "vy_d", "l1", "l2"),
                  "the cartesian PD controller: forces [N] from set-point and measured lengths")
PLANT = Role("plant", ("x", "y", "l1", "l2", "l1_dot", "l2_dot"), ("F1", "F2"),
             "the manipulator: link lengths [m], rates [m/s] and gripper position [m] from forces")

#: the roles by name, in the order of the signal flow of Fig. 2
ROLES: dict[str, Role] = {r.name: r for r in (PATH, CONTROLLER, PLANT)}

#: the set-point (x_d, y_d) and the gripper position (x, y) the tracking error compares
SETPOINT = ("x_d", "y_d")
GRIPPER = ("x", "y")


def wiring() -> tuple[tuple[tuple[str, str], tuple[str, str]], ...]:
    """The standard connections ((source role, output), (target role, input)) of Fig. 2:
    each input of a role is fed by the output of the same name of the role that has it."""
    out = []
    for target in ROLES.values():
        for name in target.inputs:
            source = next(r for r in ROLES.values() if name in r.outputs)
            out.append(((source.name, name), (target.name, name)))
    return tuple(out)
