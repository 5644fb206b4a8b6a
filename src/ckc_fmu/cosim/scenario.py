"""Scenario files: a co-simulation as data, parsed and fully validated before any FMU loads.

A scenario (TOML, format documented in ``scenarios/README.md``) names the experiment
(start, stop, communication step, algorithm, output interval), the components (instance
name -> FMU and parameter values), the connections (input <- output), what to record,
the metrics' roles and a divergence guard. It becomes a frozen :class:`Scenario` in two
steps, whichever format it was written in:

1. a format's parser turns the file into a :class:`ScenarioSpec`, each value of its type
   but not yet checked against anything: :func:`parse_tables` for TOML (one parser per
   table: :func:`parse_experiment`, :func:`parse_components`, :func:`parse_connections`,
   :func:`parse_record`, :func:`parse_metrics`, :func:`parse_guard`), and
   ``ckc_fmu.export.ssp.read_scenario_data`` for SSP archives;
2. :func:`build_scenario`, the one constructor, applies the command line's
   :class:`Overrides` (:func:`apply_overrides`, the one place they apply), checks the
   values, resolves each component's FMU and checks every reference and parameter value
   against the model descriptions.

Every problem is an :class:`~ckc_fmu.core.errors.InputError` whose message names the file,
the key and what was expected. Variables are checked against each FMU's
``modelDescription.xml`` (``fmpy.read_model_description`` reads the XML only; no FMU binary
is loaded). A component given by model name (``fmu = "CkcPlant"``) needs a
``resolve_model(name, where) -> Path`` from the caller (the commands pass one that builds
missing FMUs); this layer builds nothing.

Times are in seconds, lengths in the guard in millimetres (converted to metres here, once).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Mapping, Optional, Sequence, Union

import tomllib

from ..bundled import scenarios_dir
from ..core import bounds
from ..core.bounds import TIME_LIMIT
from ..core.errors import InputError
from ..core.fmitypes import LOG_LEVELS, table_type
from ..core.roles import GRIPPER, ROLES, SETPOINT
from ..core.units import MM

Value = Union[float, int, bool, str]
Describe = Callable[[Path], "ModelDescription"]
ResolveModel = Callable[[str, str], Path]

ALGORITHMS = ("gauss-seidel", "jacobi")

_TOP_KEYS = {"name", "description", "experiment", "components", "connections", "record", "metrics", "guard"}
_EXPERIMENT_KEYS = {"start", "stop", "step", "algorithm", "output_interval", "realtime", "log_level"}
_COMPONENT_KEYS = {"fmu", "parameters"}
_RECORD_KEYS = {"variables"}
_METRICS_KEYS = {*ROLES, "settling_time"}
_GUARD_KEYS = {"max_tracking_error_mm"}
_FMU_EXPECTED = "a built model name (e.g. \"CkcPlant\") or a path to an .fmu"
_CONNECTION_EXPECTED = "\"<instance>.<input>\" = \"<instance>.<output>\""


# ---------------------------------------------------------------------------------------------
# the frozen model of a scenario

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


# ---------------------------------------------------------------------------------------------
# a scenario as written: the parsers' output, the constructor's input

@dataclass(frozen=True)
class ComponentSpec:
    """A component as written: name (the instance name); source, a Path (an .fmu file) or a
    str (a model name, for the caller's resolve_model); parameters ((name, value), ... as
    written, in order); sets ((name, value), ... from ``--set``, applied after the
    parameters; filled in by :func:`apply_overrides` only)."""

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
    description or a range (the experiment may still say step = -1): :func:`build_scenario`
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
# model descriptions

#: the FMI versions the master runs
FMI_VERSIONS = ("2.0", "3.0")


@dataclass(frozen=True)
class ModelDescription:
    """What the scenario checker and the master use of an FMU's modelDescription.xml: its
    modelName, guid (FMI 3.0's instantiationToken), fmiVersion ("2.0" or "3.0") and variables by name."""

    model: str
    guid: str
    fmi_version: str
    variables: Mapping[str, VariableInfo] = field(repr=False)


def describe_fmu(path: Path) -> ModelDescription:
    """An FMU's :class:`ModelDescription` (no binary loaded); kept between runs by the file's
    content hash (:mod:`.fmucache`). FMI 3.0 co-simulation FMUs are described in the checker's
    terms (Float64 as Real, the integer types as Integer; the independent variable left out)."""
    from . import fmucache

    data = fmucache.cached_description(path)
    if data is None or "fmi" not in data:  # (an entry of an older ckc-fmu lacks the version: read again)
        data = _read_description(path)
        fmucache.store_description(path, data)
    return ModelDescription(data["model"], data["guid"], data["fmi"],
                            {v[0]: VariableInfo(v[0], v[1], v[2], v[3], v[4], v[5], None if v[6] is None else tuple(v[6]))
                             for v in data["variables"]})


def _read_description(path: Path) -> dict:
    """What describe_fmu keeps of a model description, as JSON-able data."""
    from fmpy import read_model_description

    md = read_model_description(str(path))
    if md.fmiVersion not in FMI_VERSIONS:
        raise InputError(f"{path}: FMI version {md.fmiVersion} is not supported (the master runs FMI 2.0 "
                         f"and FMI 3.0 co-simulation FMUs)")
    if md.coSimulation is None:
        raise InputError(f"{path}: the FMU does not support FMI {md.fmiVersion} co-simulation")
    deps: dict[str, Optional[list[str]]] = {}
    for u in md.outputs:
        deps[u.variable.name] = None if u.dependencies is None else [
            d.name for d in u.dependencies if d.causality == "input"]
    return {"model": md.modelName, "guid": md.guid, "fmi": md.fmiVersion,
            "variables": [[v.name, int(v.valueReference), table_type(v.type), v.causality or "local",
                           v.variability or "continuous", None if v.start is None else str(v.start),
                           deps.get(v.name)] for v in md.modelVariables
                          if not (md.fmiVersion == "3.0" and v.causality == "independent")]}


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


# ---------------------------------------------------------------------------------------------
# parsing helpers

def _type_name(v: Any) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "an array", dict: "a table"}.get(type(v), type(v).__name__)


def split_ref(text: Any) -> Optional[tuple[str, str]]:
    """'instance.variable' as (instance, variable); None if text is not such a reference."""
    if not isinstance(text, str) or "." not in text or text.startswith(".") or text.endswith("."):
        return None
    inst, var = text.split(".", 1)
    return inst, var


class _Checker:
    """Collects the file name for messages: ``file: key: problem; expected ...``."""

    def __init__(self, file: Optional[Path]) -> None:
        self.file = str(file) if file else "<scenario>"

    def fail(self, key: str, problem: str, expected: str = "") -> InputError:
        msg = f"{self.file}: {key}: {problem}"
        if expected:
            msg += f"; expected {expected}"
        return InputError(msg)

    def table(self, data: Any, key: str) -> dict:
        if not isinstance(data, dict):
            raise self.fail(key, f"is {_type_name(data)}", "a table")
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
            raise self.fail(f"{key}.{name}" if key else name, f"is {_type_name(v)} ({v!r})", "a string")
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


def parse_value(text: str) -> Value:
    """A ``--set`` value: a TOML scalar (1e-3, 2400, true, "line") or else the bare string."""
    try:
        v = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text
    if isinstance(v, (int, float, bool, str)):
        return v
    return text


# ---------------------------------------------------------------------------------------------
# the TOML parsers: one per table, types and shapes only

def parse_tables(data: Mapping, file: Optional[Path]) -> ScenarioSpec:
    """A parsed TOML document as a ScenarioSpec; FMU paths are relative to ``file``'s folder."""
    ck = _Checker(file)
    ck.keys(data, _TOP_KEYS, "")
    return ScenarioSpec(
        name=ck.string(data, "name", "", file.stem if file else "scenario"),
        file=file,
        description=ck.string(data, "description", "", ""),
        experiment=parse_experiment(ck, data.get("experiment", {})),
        components=parse_components(ck, data.get("components"), file.parent if file else Path.cwd()),
        connections=parse_connections(ck, data.get("connections", {})),
        record=parse_record(ck, data.get("record", {})),
        roles=parse_metrics(ck, data.get("metrics", {})),
        guard=parse_guard(ck, data.get("guard", {})))


def parse_experiment(ck: _Checker, table: Any) -> Experiment:
    """[experiment]: absent keys take the Experiment defaults; ranges are checked later."""
    ex = ck.table(table, "experiment")
    ck.keys(ex, _EXPERIMENT_KEYS, "experiment")
    d = Experiment()
    realtime = ex.get("realtime", d.realtime)
    if not isinstance(realtime, bool):
        raise ck.fail("experiment.realtime", f"is {_type_name(realtime)} ({realtime!r})", "true or false")
    return Experiment(start=ck.number(ex, "start", "experiment", d.start),
                      stop=ck.number(ex, "stop", "experiment", d.stop),
                      step=ck.number(ex, "step", "experiment", d.step),
                      algorithm=ck.string(ex, "algorithm", "experiment", d.algorithm),
                      output_interval=ck.number(ex, "output_interval", "experiment", d.output_interval),
                      realtime=realtime,
                      log_level=ck.string(ex, "log_level", "experiment", d.log_level))


def parse_components(ck: _Checker, table: Any, base: Path) -> tuple[ComponentSpec, ...]:
    """[components.<instance>]: fmu (a model name, or a path to an .fmu relative to base) and
    [components.<instance>.parameters]."""
    comps = None if table is None else ck.table(table, "components")
    if not comps:
        raise ck.fail("components", "no components", "at least one [components.<instance>] table")
    out = []
    for inst, comp in comps.items():
        key = f"components.{inst}"
        comp = ck.table(comp, key)
        ck.keys(comp, _COMPONENT_KEYS, key)
        if "fmu" not in comp:
            raise ck.fail(f"{key}.fmu", "missing", _FMU_EXPECTED)
        fmu = comp["fmu"]
        if not isinstance(fmu, str) or not fmu:
            raise ck.fail(f"{key}.fmu", f"is {_type_name(fmu)} ({fmu!r})", _FMU_EXPECTED)
        is_path = fmu.endswith(".fmu") or "/" in fmu or "\\" in fmu
        params = ck.table(comp.get("parameters", {}), f"{key}.parameters")
        out.append(ComponentSpec(inst, (base / fmu).resolve() if is_path else fmu, tuple(params.items())))
    return tuple(out)


def parse_connections(ck: _Checker, table: Any) -> tuple[Connection, ...]:
    """[connections]: ``"<instance>.<input>" = "<instance>.<output>"``, in file order."""
    out = []
    for tgt, src in ck.table(table, "connections").items():
        key = f"connections.\"{tgt}\""
        target = ck.ref(tgt, key)
        out.append(Connection(ck.ref(src, key), target))
    return tuple(out)


def parse_record(ck: _Checker, table: Any) -> Optional[tuple[tuple[str, str], ...]]:
    """[record] variables = ["inst.var", ...]; None when absent (every Real output)."""
    rec = ck.table(table, "record")
    ck.keys(rec, _RECORD_KEYS, "record")
    if "variables" not in rec:
        return None
    rv = rec["variables"]
    if not isinstance(rv, list) or not rv:
        raise ck.fail("record.variables", f"is {_type_name(rv)}", "a non-empty array of \"instance.variable\"")
    return tuple(ck.ref(text, f"record.variables[{i}]") for i, text in enumerate(rv))


def parse_metrics(ck: _Checker, table: Any) -> RolesSpec:
    """[metrics]: path, controller, plant (instance names) and settling_time [s]."""
    met = ck.table(table, "metrics")
    ck.keys(met, _METRICS_KEYS, "metrics")
    named = tuple((role, ck.string(met, role, "metrics", None)) for role in ROLES if role in met)
    return RolesSpec(named, ck.number(met, "settling_time", "metrics", RolesSpec().settling_time))


def parse_guard(ck: _Checker, table: Any) -> Guard:
    """[guard] max_tracking_error_mm [mm], converted to metres."""
    gd = ck.table(table, "guard")
    ck.keys(gd, _GUARD_KEYS, "guard")
    return Guard(ck.number(gd, "max_tracking_error_mm", "guard", Guard().max_tracking_error / MM) * MM)


# ---------------------------------------------------------------------------------------------
# command-line overrides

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
            if "=" not in item or "." not in item.split("=", 1)[0]:
                raise InputError(f"--set {item!r}: expected inst.param=value (e.g. controller.kp1=2400)")
            lhs, rhs = item.split("=", 1)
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
        if inst not in names:
            raise InputError(f"--set {inst}.{pname}: unknown instance {inst!r}; expected one of "
                             f"{', '.join(names)}")
    components = tuple(replace(c, sets=c.sets + tuple((n, v) for i, n, v in ov.sets if i == c.name))
                       for c in spec.components)
    return replace(spec, experiment=replace(spec.experiment, **changes), components=components)


# ---------------------------------------------------------------------------------------------
# the constructor: a ScenarioSpec checked against the model descriptions

def build_scenario(spec: ScenarioSpec, overrides: Overrides = Overrides(), describe: Describe = describe_fmu,
                   resolve_model: Optional[ResolveModel] = None) -> Scenario:
    """The one constructor of a :class:`Scenario`, for every scenario format.

    In this order: :func:`apply_overrides`; the experiment's ranges; each component's FMU
    (a path as given, a model name through ``resolve_model(name, where) -> Path``; without
    one a model name is an InputError) read by ``describe`` and its parameter values checked
    against the model description; then the connections, the inputs left unfed, the record,
    the roles and the guard, which all need every component described first.
    """
    ck = _Checker(spec.file)
    check_name(ck, spec.name)
    spec = apply_overrides(spec, overrides)
    stop_key = overrides.key("stop") if overrides.stop is not None else "experiment.stop"
    step_key = overrides.key("step") if overrides.step is not None else "experiment.step"
    experiment = check_experiment(ck, spec.experiment, stop_key, step_key)
    components = tuple(_component(ck, c, describe, resolve_model) for c in spec.components)
    by_name = {c.name: c for c in components}
    for c in spec.connections:
        _check_connection(ck, c, by_name)
    _check_inputs_fed(ck, spec.connections, components)
    metrics = _check_roles(ck, spec.roles, by_name)
    return Scenario(spec.name, spec.file, spec.description, experiment, components, tuple(spec.connections),
                    _check_record(ck, spec.record, by_name), metrics, _check_guard(ck, spec.guard, metrics))


def check_name(ck: _Checker, name: str) -> str:
    """The scenario's name is one plain path component (the default output folder is
    results/<name>/): not empty, not '.' or '..', no path separator, no control character."""
    if (not name or name in (".", "..") or "/" in name or "\\" in name or not name.isprintable()
            or name != name.strip()):
        raise ck.fail("name", f"{name!r} is not a plain folder name (the default output folder is "
                      "results/<name>/)", "one path component without '/' or '\\' (use --out to write elsewhere)")
    return name


def check_experiment(ck: _Checker, ex: Experiment, stop_key: str = "experiment.stop",
                     step_key: str = "experiment.step") -> Experiment:
    """The experiment's ranges (:mod:`ckc_fmu.core.bounds`): times finite and within
    +-TIME_LIMIT, step positive, stop after start and a whole number of steps, at most
    :func:`~ckc_fmu.core.bounds.max_steps` of them, output interval a multiple of the step.
    ``stop_key``, ``step_key`` name where stop and step came from (the file or an option)."""
    t_span = dict(lo=-TIME_LIMIT, hi=TIME_LIMIT, unit="s", what="a time")
    ck.bounded("experiment.start", ex.start, **t_span)
    ck.bounded(stop_key, ex.stop, **t_span)
    step = ck.bounded(step_key, ex.step, 0.0, TIME_LIMIT, lo_open=True, unit="s", what="a positive time")
    out_int = ck.bounded("experiment.output_interval", ex.output_interval, 0.0, TIME_LIMIT, unit="s",
                         what="a non-negative time")
    ck.choice("experiment.algorithm", ex.algorithm, ALGORITHMS)
    ck.choice("experiment.log_level", ex.log_level, LOG_LEVELS)
    if ex.stop <= ex.start:
        raise ck.fail(stop_key, f"stop time {ex.stop!r} s is not after the start time {ex.start!r} s",
                      "experiment.stop > experiment.start")
    limit = bounds.max_steps()
    bounds.check_count(f"{ck.file}: {stop_key}, {step_key}", (ex.stop - ex.start) / step, limit,
                       f"the number of communication steps (stop - start) / step with step {step:g} s",
                       f"a longer step or a shorter run (or a higher limit in the environment variable "
                       f"{bounds.MAX_STEPS_ENV})")
    n = (ex.stop - ex.start) / step
    if round(n) < 1:
        raise ck.fail(stop_key, f"stop - start = {ex.stop - ex.start!r} s is shorter than one step of {step!r} s",
                      "a duration of at least one experiment.step")
    if abs(n - round(n)) > 1e-6 * max(1.0, n):
        raise ck.fail(stop_key, f"stop - start = {ex.stop - ex.start!r} s is not a whole number of steps of "
                      f"{step!r} s", "a duration that is a multiple of experiment.step")
    if out_int:
        m = out_int / step
        if not math.isfinite(m) or abs(m - round(m)) > 1e-6 * max(1.0, m) or round(m) < 1:
            raise ck.fail("experiment.output_interval", f"{out_int!r} s is not a whole multiple of the "
                          f"step {step!r} s", "a multiple of experiment.step (or 0 for every step)")
    return ex


def _fmu_path(ck: _Checker, spec: ComponentSpec, resolve_model: Optional[ResolveModel]) -> Path:
    key = f"components.{spec.name}.fmu"
    if isinstance(spec.source, Path):
        if not spec.source.is_file():
            raise ck.fail(key, f"file {spec.source} not found", "an existing .fmu file")
        return spec.source
    if resolve_model is None:
        raise ck.fail(key, f"model name {spec.source!r}, and no model resolver was given to build it",
                      "a path to an .fmu (model names resolve when loaded through the ckc-fmu commands)")
    return resolve_model(spec.source, f"{ck.file}: {key}")


def _component(ck: _Checker, spec: ComponentSpec, describe: Describe,
               resolve_model: Optional[ResolveModel]) -> Component:
    """A described component with its parameter values (file's, then --set) checked."""
    key = f"components.{spec.name}"
    if not spec.name.isidentifier():
        raise ck.fail(key, f"instance name {spec.name!r} is not an identifier", "letters, digits and '_'")
    path = _fmu_path(ck, spec, resolve_model)
    try:
        md = describe(path)
    except InputError:
        raise
    except Exception as exc:  # a broken archive or XML: still bad input, no traceback
        raise ck.fail(f"{key}.fmu", f"cannot read the model description of {path}: {exc}",
                      "an FMI 2.0 co-simulation FMU") from None
    values: dict[str, Value] = {}
    for pname, value in spec.parameters:
        values[pname] = check_value(f"{ck.file}: {key}.parameters.{pname}", md.model, md.variables, pname, value)
    for pname, value in spec.sets:
        values[pname] = check_value(f"--set {spec.name}.{pname}", md.model, md.variables, pname, value)
    return Component(spec.name, path, md.model, md.guid, tuple(values.items()), md.variables,
                     frozenset(n for n, _ in spec.sets), md.fmi_version)


def _check_connection(ck: _Checker, c: Connection, by_name: Mapping[str, Component]) -> None:
    tgt, src = ".".join(c.target), ".".join(c.source)
    key = f"connections.\"{tgt}\""
    t = _check_ref(ck, key, by_name, *c.target)
    s = _check_ref(ck, key, by_name, *c.source)
    if t.causality != "input":
        raise ck.fail(key, f"{tgt} is {t.causality!r}, a connection's key must be an input", _CONNECTION_EXPECTED)
    if s.causality != "output":
        raise ck.fail(key, f"{src} is {s.causality!r}, a connection's value must be an output",
                      _CONNECTION_EXPECTED)
    if t.type != s.type:
        raise ck.fail(key, f"{src} is {s.type} but {tgt} is {t.type}", "variables of the same type")
    if s.type != "Real":
        raise ck.fail(key, f"{src} is {s.type}", "Real variables (the master exchanges Reals only)")
    if c.target[1] in by_name[c.target[0]].from_set:  # the value came from the command line: blame it
        raise InputError(f"--set {tgt}: {tgt} is an input fed by the connection from {src} ({ck.file}: {key}), "
                         f"it cannot be set; expected a parameter of {by_name[c.target[0]].model}")
    if any(n == c.target[1] for n, _ in by_name[c.target[0]].parameters):
        raise ck.fail(key, f"input {tgt} is connected and also given a value in "
                      f"components.{c.target[0]}.parameters", "one or the other")


def _check_inputs_fed(ck: _Checker, connections: Sequence[Connection], components: Sequence[Component]) -> None:
    """Every input is connected or given a value."""
    connected = {c.target for c in connections}
    for c in components:
        for v in c.inputs:
            if (c.name, v.name) not in connected and not any(n == v.name for n, _ in c.parameters):
                raise ck.fail(f"components.{c.name}", f"input {c.name}.{v.name} is not connected and has "
                              "no value", f"a connection \"{c.name}.{v.name}\" = \"<instance>.<output>\" or "
                              f"components.{c.name}.parameters.{v.name}")


def _check_record(ck: _Checker, record: Optional[Sequence[tuple[str, str]]],
                  by_name: Mapping[str, Component]) -> tuple[tuple[str, str], ...]:
    """The recorded variables (Real outputs or inputs, each once); None: every Real output."""
    if record is None:
        return tuple((c.name, v.name) for c in by_name.values() for v in c.outputs if v.type == "Real")
    for i, (inst, var) in enumerate(record):
        key, text = f"record.variables[{i}]", f"{inst}.{var}"
        info = _check_ref(ck, key, by_name, inst, var)
        if info.type != "Real":
            raise ck.fail(key, f"{text} is {info.type}", "a Real variable")
        if info.causality not in ("output", "input"):
            raise ck.fail(key, f"{text} is a {info.causality}", "an output or input")
        if (inst, var) in record[:i]:
            raise ck.fail(key, f"{text} is listed twice", "each variable once")
    return tuple(record)


def _check_roles(ck: _Checker, spec: RolesSpec, by_name: Mapping[str, Component]) -> MetricsRoles:
    """Named roles must exist and have the role's outputs; others default (see RolesSpec)."""
    named = dict(spec.named)
    roles: dict[str, Optional[str]] = {}
    for role in ROLES:
        if role in named:
            roles[role] = named[role]
            if named[role] is not None:
                _check_role(ck, role, named[role], by_name)
        else:
            roles[role] = role if role in by_name and not _missing(role, by_name[role]) else None
    settling = ck.bounded("metrics.settling_time", spec.settling_time, 0.0, TIME_LIMIT, unit="s",
                          what="a non-negative time")
    return MetricsRoles(**roles, settling_time=settling)


def _check_role(ck: _Checker, role: str, inst: str, by_name: Mapping[str, Component]) -> None:
    if inst not in by_name:
        raise ck.fail(f"metrics.{role}", f"unknown instance {inst!r}", f"one of {', '.join(by_name)}")
    missing = _missing(role, by_name[inst])
    if missing:
        raise ck.fail(f"metrics.{role}", f"instance {inst!r} ({by_name[inst].model}) has no output "
                      f"{', '.join(missing)}", f"an instance with outputs {', '.join(ROLES[role].outputs)}")


def _missing(role: str, comp: Component) -> list[str]:
    """The outputs of the role (core.roles) that the component lacks."""
    return [n for n in ROLES[role].outputs
            if n not in comp.variables or comp.variables[n].causality != "output"]


def _check_guard(ck: _Checker, guard: Guard, metrics: MetricsRoles) -> Guard:
    key = "guard.max_tracking_error_mm"
    ck.bounded(key, guard.max_tracking_error / MM, 0.0, unit="mm", what="a non-negative distance")
    if guard.max_tracking_error and (metrics.path is None or metrics.plant is None):
        raise ck.fail(key, "needs a path and a plant instance",
                      f"metrics.path and metrics.plant naming instances with {', '.join(SETPOINT)} "
                      f"and {', '.join(GRIPPER)}")
    return guard


def _check_ref(ck: _Checker, key: str, by_name: Mapping[str, Component], inst: str, var: str) -> VariableInfo:
    if inst not in by_name:
        raise ck.fail(key, f"unknown instance {inst!r}", f"one of {', '.join(by_name)}")
    comp = by_name[inst]
    if var not in comp.variables:
        ports = [v.name for v in comp.variables.values() if v.causality in ("input", "output")]
        raise ck.fail(key, f"{comp.model} ({inst}) has no variable {var!r}", f"one of {', '.join(ports)}")
    return comp.variables[var]


def check_value(key: str, model: str, variables: Mapping[str, VariableInfo], name: str, value: Any) -> Value:
    """A parameter (or unconnected input) value checked against the model description."""
    if name not in variables:
        raise InputError(f"{key}: {model} has no parameter {name!r}{did_you_mean(name, settable_names(variables))}; "
                         f"expected one of its parameters {', '.join(settable_names(variables, inputs=False))} "
                         "(or an input no connection feeds)")
    var = variables[name]
    if var.causality not in ("parameter", "input"):
        raise InputError(f"{key}: {name} is an {var.causality} of {model}, it cannot be given a value; "
                         "expected a parameter or an unconnected input")
    if var.variability == "constant":
        raise InputError(f"{key}: {name} is a constant of {model}; expected a parameter")
    t = var.type
    if t == "Real":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"{key}: is {_type_name(value)} ({bounds.show(value)}); expected a finite "
                             f"number (Real parameter of {model})")
        return bounds.finite(key, value, what=f"a finite number (Real parameter of {model})")
    if t in ("Integer", "Enumeration"):
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(f"{key}: is {_type_name(value)} ({bounds.show(value)}); expected an integer "
                             f"({t} of {model})")
        return bounds.count(key, value, *bounds.INT32, what=f"an integer ({t} of {model}, a 32-bit int)")
    if t == "Boolean":
        if not isinstance(value, bool):
            raise InputError(f"{key}: is {_type_name(value)} ({bounds.show(value)}); expected true or "
                             f"false (Boolean of {model})")
        return value
    if not isinstance(value, str):
        raise InputError(f"{key}: is {_type_name(value)} ({bounds.show(value)}); expected a string "
                         f"(String of {model})")
    if "\0" in value or len(value) > bounds.MAX_STRING:
        nul = " with a NUL" if "\0" in value else ""
        raise InputError(f"{key}: is a string of {len(value)} characters{nul}; expected at most "
                         f"{bounds.MAX_STRING} characters and no NUL (String of {model})")
    return value


def settable_names(variables: Mapping[str, VariableInfo], inputs: bool = True) -> list[str]:
    """The names that can be given a value: the parameters (not constants) and, with ``inputs``, the inputs."""
    kinds = ("parameter", "input") if inputs else ("parameter",)
    return [v.name for v in variables.values() if v.causality in kinds and v.variability != "constant"]


def did_you_mean(word: str, choices: Sequence[str]) -> str:
    """' (did you mean 'x'?)' for the closest of ``choices`` to a mistyped ``word``, else ''."""
    import difflib

    close = difflib.get_close_matches(word, list(choices), n=3, cutoff=0.6)
    return f" (did you mean {' or '.join(repr(c) for c in close)}?)" if close else ""


def with_experiment(s: Scenario, **changes: Any) -> Scenario:
    """A copy of a validated scenario with experiment fields changed (used by tests and benchmarks)."""
    return replace(s, experiment=replace(s.experiment, **changes))


# ---------------------------------------------------------------------------------------------
# loading

def load(path: Union[str, Path], overrides: Overrides = Overrides(), describe: Describe = describe_fmu,
         resolve_model: Optional[ResolveModel] = None) -> Scenario:
    """Read, override and validate a TOML scenario file (see :func:`build_scenario`);
    InputError naming file and key otherwise."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: scenario file not found")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not UTF-8 text: {exc}") from None
    return from_dict(data, path, overrides, describe, resolve_model)


def from_dict(data: Mapping, file: Optional[Path], overrides: Overrides = Overrides(),
              describe: Describe = describe_fmu, resolve_model: Optional[ResolveModel] = None) -> Scenario:
    """A parsed TOML document validated as :func:`load` does; FMU paths are relative to ``file``."""
    return build_scenario(parse_tables(data, file), overrides, describe, resolve_model)


def bundled_names() -> list[str]:
    """The names of the scenarios bundled with the package (``ckc-fmu run NAME``)."""
    return sorted(p.stem for p in scenarios_dir().glob("*.toml"))


def find_scenario(text: Union[str, Path]) -> Path:
    """The scenario a command-line argument names: an existing file as given; else, for a bare
    name (no folder, no suffix, e.g. ``line``; a folder of that name here does not count), the
    bundled ``<name>.toml``
    (:func:`ckc_fmu.bundled.scenarios_dir`), an InputError listing the bundled names if there
    is none; anything else as given (the loader then reports it missing)."""
    path = Path(text)
    # a folder of that name (the output of an earlier 'run NAME --out NAME') is not the file meant
    if path.is_file() or path.suffix or len(path.parts) != 1 or "/" in str(text) or "\\" in str(text):
        return path
    bundled = scenarios_dir() / f"{path.name}.toml"
    if bundled.is_file():
        return bundled
    raise InputError(f"{text}: no such scenario file, and no bundled scenario of that name"
                     f"{did_you_mean(path.name, bundled_names())}; expected a "
                     f"file, or one of the bundled scenarios: {', '.join(bundled_names()) or '(none)'}")
