"""The server's safety envelope: force saturation, soft stroke limits and a speed limit.

The envelope sits between the network and the driver (``docs/protocol.md``, Safety
envelope). Every commanded force is saturated to ``[-max_force, max_force]`` [N] before the
driver sees it; every measurement the server reads is checked against the soft stroke
``[stroke_min, stroke_max]`` [m] and the speed limit ``max_speed`` [m/s] on ``l1_dot``,
``l2_dot``. A crossing is a *stop*: the server latches it, zeroes the forces, reports it in
every answer of the session and re-arms only with a new session.

Defaults (:meth:`Envelope.default`), for the report's robot (MODEL.md: stroke
[0.70, 1.10] m; the line, sinusoid and circle studies: forces up to 8.4 N at 1 kHz and
about 40 N against the ``lab`` emulator at 3 samples/s, link rates up to 0.107 m/s, lengths
in [0.813, 1.023] m): max_force 100 N, the stroke 10 mm inside each end stop, max_speed
0.25 m/s. docs/hardware.md gives the reasoning.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

from . import protocol as P
from .driver import Reading

DEFAULT_MAX_FORCE = 100.0       # [N]
DEFAULT_STROKE_MARGIN = 0.010   # [m] inside each end stop
DEFAULT_MAX_SPEED = 0.25        # [m/s]


@dataclass(frozen=True)
class Envelope:
    """max_force [N]; stroke_min, stroke_max [m]; max_speed [m/s] (inf: no limit)."""

    max_force: float = math.inf
    stroke_min: float = -math.inf
    stroke_max: float = math.inf
    max_speed: float = math.inf

    def __post_init__(self) -> None:
        if not self.max_force > 0.0:
            raise ValueError(f"force limit must be positive, got {self.max_force!r} N")
        if not self.max_speed > 0.0:
            raise ValueError(f"speed limit must be positive, got {self.max_speed!r} m/s")
        if not self.stroke_min < self.stroke_max:
            raise ValueError(f"soft stroke needs min < max, got [{self.stroke_min!r}, {self.stroke_max!r}] m")

    @classmethod
    def default(cls, params) -> "Envelope":
        """The defaults for a robot with end stops ``params.l_min``, ``params.l_max`` [m]."""
        return cls(DEFAULT_MAX_FORCE, params.l_min + DEFAULT_STROKE_MARGIN, params.l_max - DEFAULT_STROKE_MARGIN,
                   DEFAULT_MAX_SPEED)

    @property
    def wire(self) -> tuple:
        """The :data:`~ckc_fmu.hardware.protocol.ENVELOPE_FIELDS` sent in the WELCOME."""
        return (self.max_force, self.stroke_min, self.stroke_max, self.max_speed)

    def saturate(self, f1: float, f2: float) -> tuple[float, float, bool]:
        """The forces clipped to the limit [N], and whether either was clipped."""
        m = self.max_force
        g1, g2 = min(max(f1, -m), m), min(max(f2, -m), m)
        return g1, g2, (g1, g2) != (f1, f2)

    def check(self, r: Reading) -> Optional[tuple]:
        """The stop (code, axis, value, limit) a reading calls for, or None inside the envelope."""
        for axis, l in ((1, r.l1), (2, r.l2)):
            if not l >= self.stroke_min:
                return (P.Stop.STROKE, axis, l, self.stroke_min)
            if not l <= self.stroke_max:
                return (P.Stop.STROKE, axis, l, self.stroke_max)
        for axis, v in ((1, r.l1_dot), (2, r.l2_dot)):
            if not abs(v) <= self.max_speed:
                return (P.Stop.SPEED, axis, v, self.max_speed)
        return None


def describe(env: Envelope) -> str:
    return (f"max force {env.max_force:g} N, soft stroke [{env.stroke_min:g}, {env.stroke_max:g}] m, "
            f"max speed {env.max_speed:g} m/s")
