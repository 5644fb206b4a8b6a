"""Robot parameters of the two-link closed-kinematic-chain manipulator.

One immutable value, :class:`RobotParams`, carries every physical constant; every other
module receives it as an argument (no module-level magic numbers elsewhere).

==========  ============  =====================================================  ===========================
symbol      value         meaning                                                source
==========  ============  =====================================================  ===========================
d           0.737 m       distance between the two platform pins                 report, Numerical Values (c)
m1          0.59 kg       mass of the moving (sliding) part of one link          report, Numerical Values (c)
m           4.91 kg       total mass of one link                                 report, Numerical Values (c)
lm          0.2794 m      fixed length of the actuator (11.0 in)                 derived: A(3,1), A(4,1), A(4,2)
g           9.81 m/s^2    gravity                                                standard value
home        (0.8380,      linearization point l1, l2                             report, Numerical Values (a)
            0.8590) m
l_min       0.70 m        shortest link length the actuators reach               assumption (see below)
l_max       1.10 m        longest link length the actuators reach                assumption (see below)
min_depth   0.05 m        closest the gripper may come to the platform line      assumption (singularity guard)
==========  ============  =====================================================  ===========================

Assumptions:

* ``lm`` is not printed in the report. The lower-left block of the published A is
  ``-(1/m1) dG/dl`` and linear in ``lm``; three of its four entries each give
  ``lm = 0.2794 m`` (the fourth, 17.97, is a typo; see MODEL.md).
* Both actuators are identical and the gripper mass is not included (as in the report).
* The report gives no actuator stroke. ``[l_min, l_max] = [0.70, 1.10] m`` is a documented
  default that contains the three studied paths (line, sinusoid, circle) with margin;
  link lengths along those paths (approach included) stay within 0.745 m to 1.021 m.
* ``min_depth``: the Jacobian is singular where ``q -> 0``, i.e. where the gripper reaches
  the platform line (``y = -q / (2 d) -> 0``). Configurations whose depth ``|y|`` is below
  ``min_depth`` are refused instead of divided through.
"""
from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Mapping, Optional


@dataclass(frozen=True)
class RobotParams:
    """Physical constants of the manipulator, SI units.

    d : float [m], m1 : float [kg], m : float [kg], lm : float [m], g : float [m/s^2],
    home_l1, home_l2 : float [m], l_min, l_max : float [m], min_depth : float [m].
    """

    d: float = 0.737
    m1: float = 0.59
    m: float = 4.91
    lm: float = 0.2794
    g: float = 9.81
    home_l1: float = 0.8380
    home_l2: float = 0.8590
    l_min: float = 0.70
    l_max: float = 1.10
    min_depth: float = 0.05

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or value != value or value in (float("inf"), float("-inf")):
                raise ValueError(f"robot parameter {f.name} must be a finite number, got {value!r}")
        for name in ("d", "m1", "m", "lm", "l_min", "l_max"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"robot parameter {name} must be positive, got {getattr(self, name)!r}")
        if self.g < 0.0:
            raise ValueError(f"robot parameter g must be non-negative, got {self.g!r}")
        if self.min_depth < 0.0:
            raise ValueError(f"robot parameter min_depth must be non-negative, got {self.min_depth!r}")
        if self.l_min >= self.l_max:
            raise ValueError(f"robot parameters need l_min < l_max, got l_min={self.l_min!r}, l_max={self.l_max!r}")

    @property
    def home(self) -> tuple[float, float]:
        """Home configuration (l1, l2) [m], the report's linearization point."""
        return (self.home_l1, self.home_l2)

    @classmethod
    def from_parameters(cls, values: Mapping[str, object],
                        defaults: Optional["RobotParams"] = None) -> "RobotParams":
        """The constants of an FMU's parameter values by their names (:data:`NAMES`), as the
        FMUs, the analyses and the run folders all build them: integers become floats; a name
        missing (or None) takes the value of ``defaults``; without defaults a missing name is
        a KeyError (validated like any RobotParams: ValueError naming a bad value)."""
        out = {}
        for f in fields(cls):
            v = values[f.name] if defaults is None else values.get(f.name)
            if v is None and defaults is not None:
                v = getattr(defaults, f.name)
            out[f.name] = float(v) if isinstance(v, int) and not isinstance(v, bool) else v
        return cls(**out)

    def with_(self, **changes: float) -> "RobotParams":
        """A copy with some constants changed (validated like the original)."""
        return replace(self, **changes)


#: The report's robot (the defaults of :class:`RobotParams`).
REPORT = RobotParams()

#: Names of the constants, in declaration order (FMU parameters use these names).
NAMES: tuple[str, ...] = tuple(f.name for f in fields(RobotParams))

#: The report's PD gains (kp1, kp2 [N/m], kd1, kd2 [N s/m]): section 3, from the pole placement.
REPORT_GAINS: tuple[float, float, float, float] = (2400.0, 2600.0, 20.0, 20.0)
