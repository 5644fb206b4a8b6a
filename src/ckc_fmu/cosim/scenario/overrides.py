"""The command line's overrides of a scenario: ``--step``, ``--stop``, ``--algorithm``,
``--realtime`` and ``--set inst.param=value`` (a sweep's runs are overrides too), applied to a
:class:`.model.ScenarioSpec` in one place, :func:`apply_overrides`.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Optional, Sequence

import tomllib

from ...core import bounds
from ...core.bounds import TIME_LIMIT
from ...core.errors import InputError
from .model import ALGORITHMS, ScenarioSpec, Value


def parse_value(text: str) -> Value:
    """A ``--set`` value: a TOML scalar (1e-3, 2400, true, "line") or else the bare string."""
    try:
        v = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text
    if isinstance(v, (int, float, bool, str)):
        return v
    return text


@dataclass(frozen=True)
class Overrides:
    """Command-line overrides: step, stop [s], algorithm, realtime, and --set inst.param=value."""

    step: Optional[float] = None
    stop: Optional[float] = None
    algorithm: Optional[str] = None
    realtime: Optional[bool] = None
    sets: tuple[tuple[str, str, Value], ...] = ()
    #: where step, stop and algorithm came from, as messages name them: None for the command
    #: line (``--step``), else a prefix (a sweep file's ``"s.toml: experiment"`` gives ``s.toml: experiment.step``)
    origin: Optional[str] = None

    def key(self, name: str) -> str:
        """How a message names override ``name`` (step, stop, algorithm)."""
        return f"--{name}" if self.origin is None else f"{self.origin}.{name}"

    @staticmethod
    def parse_sets(items: Sequence[str]) -> tuple[tuple[str, str, Value], ...]:
        out = []
        for item in items or ():
            if "=" not in item:
                raise InputError(f"--set {item!r}: expected inst.param=value (e.g. controller.kp1=2400)")
            lhs, rhs = item.split("=", 1)
            if "." not in lhs and lhs.strip().isidentifier():
                # a parameter without its instance: kept as ("", name, value), refused once the
                # components are described, naming the instance that has it (build_scenario)
                out.append(("", lhs.strip(), parse_value(rhs.strip())))
                continue
            if "." not in lhs:
                raise InputError(f"--set {item!r}: expected inst.param=value (e.g. controller.kp1=2400)")
            inst, name = lhs.strip().split(".", 1)
            if not inst or not name:
                raise InputError(f"--set {item!r}: expected inst.param=value (e.g. controller.kp1=2400)")
            out.append((inst, name, parse_value(rhs.strip())))
        return tuple(out)


def apply_overrides(spec: ScenarioSpec, ov: Overrides) -> ScenarioSpec:
    """The one place the command line's overrides apply: --step, --stop, --algorithm and
    --realtime replace experiment fields; each ``--set inst.param=value`` is appended to that
    component's ``sets``. Each override is checked on its own here (InputError naming the
    option); the resulting experiment and values are checked by :func:`build_scenario`."""
    changes: dict[str, Any] = {}
    if ov.step is not None:
        changes["step"] = bounds.finite(ov.key("step"), ov.step, 0.0, TIME_LIMIT, lo_open=True, unit="s",
                                        what="a positive time")
    if ov.stop is not None:
        changes["stop"] = bounds.finite(ov.key("stop"), ov.stop, -TIME_LIMIT, TIME_LIMIT, unit="s", what="a time")
    if ov.algorithm is not None:
        if ov.algorithm not in ALGORITHMS:
            raise InputError(f"{ov.key('algorithm')} {ov.algorithm!r}: expected one of {', '.join(ALGORITHMS)}")
        changes["algorithm"] = ov.algorithm
    if ov.realtime is not None:
        changes["realtime"] = bool(ov.realtime)
    names = [c.name for c in spec.components]
    for inst, pname, _ in ov.sets:
        if inst and inst not in names:  # ("": a bare parameter name, see build_scenario)
            raise InputError(f"--set {inst}.{pname}: unknown instance {inst!r}; expected one of "
                             f"{', '.join(names)}")
    components = tuple(replace(c, sets=c.sets + tuple((n, v) for i, n, v in ov.sets if i == c.name))
                       for c in spec.components)
    return replace(spec, experiment=replace(spec.experiment, **changes), components=components)
