"""What every curve provides: the :class:`Curve` protocol (the path's definition, plain
data) and the :class:`Shape` protocol (that curve placed for a start point and a direction,
parametrised by arc length), with the checks they share.

A curve is a frozen dataclass whose fields are named like the PathGenerator parameters
they come from (``line_unit``, ``length``, ``laps`` ...; :data:`~ckc_fmu.core.interfaces.PATH_GENERATOR`).
A field whose default is None is optional: None, or NaN from an FMU parameter, means
"the default" (derived from the start point).
"""
from __future__ import annotations

import math
from typing import Protocol

from ..errors import ParameterError


class Shape(Protocol):
    """A curve placed on the plane, by arc length s in [0, length] [m] from the path start."""

    length: float
    """[m] arc length travelled."""

    def geom(self, s: float) -> tuple[float, float, float, float]:
        """Position (x, y) [m] and unit tangent (dx/ds, dy/ds) [1] in the direction of travel."""

    def geom2(self, s: float) -> tuple[float, float, float, float, float, float]:
        """:meth:`geom` and the second derivative (d2x/ds2, d2y/ds2) [1/m]."""

    def distance(self, px, py, np):
        """Distance [m] of the points (px, py) (flat ndarrays [m]) to the travelled arc; ``np`` is numpy."""


class Curve(Protocol):
    """A path shape's definition (the registry in :mod:`.spec` maps each ``kind`` to its class)."""

    kind: str
    """The PathGenerator's ``kind`` parameter value naming this curve."""
    closed: bool
    """True for a closed curve (the circle): it is not continued past its end, and a
    closed-curve fit applies to it."""

    def check(self) -> None:
        """ParameterError naming the field when a numeric field is invalid (units are checked by :meth:`place`)."""

    def place(self, direction: int, start: tuple[float, float]) -> Shape:
        """The curve from its path start (given, or the point nearest ``start`` (x, y) [m]),
        travelled in ``direction`` (+1 / -1)."""

    def continued(self, by: float) -> "Curve":
        """The same curve travelled ``by`` [m] further (an open curve; a closed one returns itself)."""


def optional(value: object) -> object:
    """None or NaN -> None (NaN is how an FMU parameter says "use the default")."""
    if value is None:
        return None
    if isinstance(value, (int, float)) and not isinstance(value, bool) and value != value:
        return None
    return value


def finite(value: object, name: str, positive: bool = False, nonneg: bool = False,
           is_optional: bool = False) -> float | None:
    """``value`` of PathSpec field ``name`` as a float, or ParameterError naming the field."""
    if is_optional:
        value = optional(value)
        if value is None:
            return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ParameterError(f"PathSpec.{name} must be a finite number, got {value!r}")
    value = float(value)
    if positive and not value > 0.0:
        raise ParameterError(f"PathSpec.{name} must be positive, got {value!r}")
    if nonneg and value < 0.0:
        raise ParameterError(f"PathSpec.{name} must be non-negative, got {value!r}")
    return value
