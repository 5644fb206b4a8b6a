"""Unit conversions: the one place where centimetres, inches and degrees meet SI.

Everything inside the package is SI (m, s, rad). Non-SI units appear only at the edges
(the report's printed path equations, scenario files, plots) and are converted here, once.

==========  ==========  ==========================================
name        value       meaning
==========  ==========  ==========================================
``MM``      1e-3 m      millimetre
``CM``      0.01 m      centimetre
``INCH``    0.0254 m    inch (exact, international inch)
``DEG``     pi/180 rad  degree
==========  ==========  ==========================================

Imports only the standard library and package modules (relative imports), so it can be
vendored into FMUs.
"""
from __future__ import annotations

import math

from .errors import ParameterError

MM = 1e-3
CM = 0.01
INCH = 0.0254
DEG = math.pi / 180.0

#: length unit name -> metres per unit
LENGTH_UNITS: dict[str, float] = {"m": 1.0, "cm": CM, "mm": MM, "in": INCH}
#: angle unit name -> radians per unit
ANGLE_UNITS: dict[str, float] = {"rad": 1.0, "deg": DEG}


def _factor(table: dict[str, float], kind: str, unit: object, field: str | None) -> float:
    if isinstance(unit, str) and unit in table:
        return table[unit]
    where = f" for {field}" if field else ""
    expected = ", ".join(repr(k) for k in table)
    raise ParameterError(f"unknown {kind} unit {unit!r}{where}; expected one of {expected}")


def length_factor(unit: str, field: str | None = None) -> float:
    """Metres per ``unit`` (one of :data:`LENGTH_UNITS`).

    field : str, optional, the name of the parameter being converted; it is named in the
    :class:`~ckc_fmu.core.errors.ParameterError` raised for an unknown unit.
    """
    return _factor(LENGTH_UNITS, "length", unit, field)


def angle_factor(unit: str, field: str | None = None) -> float:
    """Radians per ``unit`` (one of :data:`ANGLE_UNITS`); unknown unit -> ParameterError naming ``field``."""
    return _factor(ANGLE_UNITS, "angle", unit, field)


def length_to_si(value: float, unit: str, field: str | None = None) -> float:
    """``value`` [unit] -> [m]."""
    return value * length_factor(unit, field)


def length_from_si(value: float, unit: str, field: str | None = None) -> float:
    """``value`` [m] -> [unit]."""
    return value / length_factor(unit, field)


def angle_to_si(value: float, unit: str, field: str | None = None) -> float:
    """``value`` [unit] -> [rad]."""
    return value * angle_factor(unit, field)


def angle_from_si(value: float, unit: str, field: str | None = None) -> float:
    """``value`` [rad] -> [unit]."""
    return value / angle_factor(unit, field)
