"""Argument helpers shared by the verbs."""
from __future__ import annotations

import math

from ..errors import InputError


def parse_floats(text: str, count: int | None, option: str, expected: str) -> list[float]:
    """Parse 'a,b,...' into finite floats; InputError naming the option otherwise."""
    parts = [s.strip() for s in text.split(",")]
    try:
        values = [float(s) for s in parts]
    except ValueError:
        raise InputError(f"{option} {text!r}: expected {expected}, comma-separated numbers") from None
    if count is not None and len(values) != count:
        raise InputError(f"{option} {text!r}: expected {count} numbers ({expected}), got {len(values)}")
    if not all(math.isfinite(v) for v in values):
        raise InputError(f"{option} {text!r}: expected finite numbers ({expected})")
    return values
