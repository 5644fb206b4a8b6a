"""The checker the scenario's parsers, its checks and the sweep files share: messages that name the
file, the key and what was expected (``file: key: problem; expected ...``), and the type and
shape checks of parsed TOML values that raise them.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Optional, Sequence

from ...core import bounds
from ...core.errors import InputError


def type_name(v: Any) -> str:
    """How a message names the type of a TOML value: 'a number', 'a table', ..."""
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "an array", dict: "a table"}.get(type(v), type(v).__name__)


def split_ref(text: Any) -> Optional[tuple[str, str]]:
    """'instance.variable' as (instance, variable); None if text is not such a reference."""
    if not isinstance(text, str) or "." not in text or text.startswith(".") or text.endswith("."):
        return None
    inst, var = text.split(".", 1)
    return inst, var


class Checker:
    """Messages ``file: key: problem; expected ...`` (an InputError to raise) and the checks of a
    value's type and shape that give them; ``file`` None names ``<scenario>``."""

    def __init__(self, file: Optional[Path]) -> None:
        self.file = str(file) if file else "<scenario>"

    def fail(self, key: str, problem: str, expected: str = "") -> InputError:
        msg = f"{self.file}: {key}: {problem}"
        if expected:
            msg += f"; expected {expected}"
        return InputError(msg)

    def table(self, data: Any, key: str) -> dict:
        if not isinstance(data, dict):
            raise self.fail(key, f"is {type_name(data)}", "a table")
        return data

    def keys(self, data: dict, allowed: set, key: str) -> None:
        for k in data:
            if k not in allowed:
                where = f"{key}.{k}" if key else k
                raise self.fail(where, "unknown key", f"one of {', '.join(sorted(allowed))}")

    def number(self, data: dict, name: str, key: str, default: float) -> float:
        """data[name] as a float (a number, not too large for one; its range is checked later,
        by :meth:`bounded`)."""
        if name not in data:
            return default
        return self.bounded(f"{key}.{name}", data[name], what="a number in SI units")

    def string(self, data: dict, name: str, key: str, default: Optional[str]) -> Optional[str]:
        if name not in data:
            return default
        v = data[name]
        if not isinstance(v, str):
            raise self.fail(f"{key}.{name}" if key else name, f"is {type_name(v)} ({v!r})", "a string")
        return v

    def ref(self, text: Any, key: str) -> tuple[str, str]:
        ref = split_ref(text)
        if ref is None:
            raise self.fail(key, f"{text!r} is not a variable reference", "'instance.variable'")
        return ref

    def bounded(self, key: str, v: Any, lo: float = -math.inf, hi: float = math.inf, *, lo_open: bool = False,
                unit: str = "", what: str = "a number") -> float:
        """v as a finite float in [lo, hi] (:func:`ckc_fmu.core.bounds.finite`, the key after the file)."""
        return bounds.finite(f"{self.file}: {key}", v, lo, hi, lo_open=lo_open, unit=unit, what=what)

    def choice(self, key: str, v: str, choices: Sequence[str]) -> str:
        if v not in choices:
            raise self.fail(key, f"is {v!r}", "one of " + ", ".join(repr(c) for c in choices))
        return v

