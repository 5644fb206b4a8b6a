"""The frozen model of a scenario: what a scenario file says (:class:`ScenarioSpec`, the parsers'
output), what a model description says (:class:`ModelDescription`, :class:`VariableInfo`), and
the validated co-simulation built from both (:class:`Scenario`). Data only: the parsers live in
:mod:`.parse` and :mod:`.overrides`, the checks in :mod:`.checks`, the constructor in :mod:`.loading`.

The defaults of :class:`Experiment`, :class:`MetricsRoles` and :class:`Guard` are the scenario
format's defaults (the one place).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping, Optional, Union

from ...core.roles import ROLES

Value = Union[float, int, bool, str]

ALGORITHMS = ("gauss-seidel", "jacobi")


# ---------------------------------------------------------------------------------------------
# the validated scenario

@dataclass(frozen=True)
class Experiment:
    """start, stop, step, output_interval : float [s]; algorithm : one of ALGORITHMS;
    realtime : pace steps to the wall clock; log_level : one of LOG_LEVELS, the lowest FMU
    log status shown. The defaults here are the scenario format's defaults (the one place)."""

    start: float = 0.0
    stop: float = 1.0
    step: float = 1e-3
    algorithm: str = "gauss-seidel"
    output_interval: float = 0.0   # 0: every communication step
    realtime: bool = False
    log_level: str = "warning"

    @property
    def steps(self) -> int:
        """Number of communication steps N; the last point is start + N * step = stop."""
        return int(round((self.stop - self.start) / self.step))

    @property
    def output_every(self) -> int:
        """Record every this many steps (>= 1)."""
        return max(1, int(round((self.output_interval or self.step) / self.step)))



@dataclass(frozen=True)
class Component:
    """One FMU instance: name (instance name), fmu (resolved path), model (modelName),
    guid, fmi_version, parameters ((name, value), ... in file order, applied before initialization), its
    model description's variables by name, and the names whose value came from ``--set``
    (``from_set``, so that a message blames the command line, not the file)."""

    name: str
    fmu: Path
    model: str
    guid: str
    parameters: tuple[tuple[str, Value], ...]
    variables: Mapping[str, VariableInfo] = field(repr=False, compare=False)
    from_set: frozenset = field(default=frozenset(), repr=False, compare=False)
    #: the model description's fmiVersion ("2.0" or "3.0"), which picks the slave that runs it
    fmi_version: str = "2.0"

    def parameter(self, name: str, default: Any = None) -> Any:
        """The scenario's value of a parameter, else the model description's start, else default."""
        for n, v in self.parameters:
            if n == name:
                return v
        var = self.variables.get(name)
        if var is None or var.start is None:
            return default
        return parse_start(var)

    def parameter_values(self) -> dict[str, Any]:
        """Every parameter of the model (and every input the scenario gives a value), in model
        description order -> the scenario's value, else the start value (None without one)."""
        names = [v.name for v in self.variables.values() if v.causality == "parameter"]
        names += [n for n, _ in self.parameters if n not in names]
        return {n: self.parameter(n) for n in names}

    @property
    def inputs(self) -> tuple[VariableInfo, ...]:
        return tuple(v for v in self.variables.values() if v.causality == "input")

    @property
    def outputs(self) -> tuple[VariableInfo, ...]:
        return tuple(v for v in self.variables.values() if v.causality == "output")


@dataclass(frozen=True)
class Connection:
    """Output ``source`` (instance, variable) feeds input ``target`` (instance, variable)."""

    source: tuple[str, str]
    target: tuple[str, str]

    def __str__(self) -> str:
        return f"{self.target[0]}.{self.target[1]} <- {self.source[0]}.{self.source[1]}"


@dataclass(frozen=True)
class MetricsRoles:
    """Which instances play path, controller and plant for the metrics (None: no metrics),
    and the settling time [s] after the approach before the tracking window opens."""

    path: Optional[str] = "path"
    controller: Optional[str] = "controller"
    plant: Optional[str] = "plant"
    settling_time: float = 0.5

    def by_role(self) -> dict[str, Optional[str]]:
        """role name (core.roles.ROLES order) -> instance, or None."""
        return {role: getattr(self, role) for role in ROLES}


@dataclass(frozen=True)
class Guard:
    """Divergence guard: stop the run when the distance between the plant's gripper and the
    path's set-point exceeds max_tracking_error [m] (0: no guard)."""

    max_tracking_error: float = 0.0


@dataclass(frozen=True)
class Scenario:
    """A validated co-simulation. ``file`` is the scenario file (None if built in code)."""

    name: str
    file: Optional[Path]
    description: str
    experiment: Experiment
    components: tuple[Component, ...]
    connections: tuple[Connection, ...]
    record: tuple[tuple[str, str], ...]
    metrics: MetricsRoles
    guard: Guard

    def component(self, name: str) -> Component:
        for c in self.components:
            if c.name == name:
                return c
        raise KeyError(name)


def with_experiment(s: Scenario, **changes: Any) -> Scenario:
    """A copy of a validated scenario with experiment fields changed (used by tests and benchmarks)."""
    return replace(s, experiment=replace(s.experiment, **changes))


# ---------------------------------------------------------------------------------------------
# a scenario as written: the parsers' output, the constructor's input

@dataclass(frozen=True)
class ComponentSpec:
    """A component as written: name (the instance name); source, a Path (an .fmu file) or a
    str (a model name, for the caller's resolve_model); parameters ((name, value), ... as
    written, in order); sets ((name, value), ... from ``--set``, applied after the
    parameters; filled in by :func:`.overrides.apply_overrides` only)."""

    name: str
    source: Union[Path, str]
    parameters: tuple[tuple[str, Any], ...] = ()
    sets: tuple[tuple[str, Any], ...] = ()


@dataclass(frozen=True)
class RolesSpec:
    """The metrics roles as written: named ((role, instance or None), ...) for the roles the
    file names (None: no instance plays it); a role not named defaults to the instance of
    the role's name if that instance has the role's outputs. settling_time [s]."""

    named: tuple[tuple[str, Optional[str]], ...] = ()
    settling_time: float = MetricsRoles().settling_time


@dataclass(frozen=True)
class ScenarioSpec:
    """A scenario as written, every value of its type, nothing yet checked against a model
    description or a range (the experiment may still say step = -1): :func:`.loading.build_scenario`
    does that. record None: every Real output. file: the scenario file or archive."""

    name: str
    file: Optional[Path]
    description: str
    experiment: Experiment
    components: tuple[ComponentSpec, ...]
    connections: tuple[Connection, ...] = ()
    record: Optional[tuple[tuple[str, str], ...]] = None
    roles: RolesSpec = RolesSpec()
    guard: Guard = Guard()


# ---------------------------------------------------------------------------------------------
# what a model description says (read by :func:`.description.describe_fmu`)

@dataclass(frozen=True)
class VariableInfo:
    """What the scenario checker needs from a model description: name, value reference,
    type ('Real', 'Integer', 'Boolean', 'String', 'Enumeration'), causality, variability,
    start (string or None) and, for outputs, the input names it depends on directly
    (None: on every input, the FMI 2.0 default when the model description says nothing)."""

    name: str
    vr: int
    type: str
    causality: str
    variability: str
    start: Optional[str]
    depends: Optional[tuple[str, ...]] = None


@dataclass(frozen=True)
class ModelDescription:
    """What the scenario checker and the master use of an FMU's modelDescription.xml: its
    modelName, guid (FMI 3.0's instantiationToken), fmiVersion ("2.0" or "3.0") and variables by name."""

    model: str
    guid: str
    fmi_version: str
    variables: Mapping[str, VariableInfo] = field(repr=False)


def parse_start(var: VariableInfo) -> Value:
    """A model description's start string as a Python value of the variable's type."""
    s = var.start
    if var.type == "Real":
        return float(s)
    if var.type in ("Integer", "Enumeration"):
        return int(s)
    if var.type == "Boolean":
        return s in ("true", "1")
    return s

