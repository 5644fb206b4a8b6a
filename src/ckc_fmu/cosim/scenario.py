"""Scenario files: a co-simulation as data, parsed and fully validated before any FMU loads.

A scenario (TOML, format documented in ``scenarios/README.md``) names the experiment
(start, stop, communication step, algorithm, output interval), the components (instance
name -> FMU and parameter values), the connections (input <- output), what to record,
the metrics' roles and a divergence guard. :func:`load` turns a file plus command-line
overrides into a frozen :class:`Scenario`; every problem is an
:class:`~ckc_fmu.core.errors.InputError` whose message names the file, the key and what was
expected. Variables are checked against each FMU's ``modelDescription.xml``
(``fmpy.read_model_description`` reads the XML only; no FMU binary is loaded).

Times are in seconds, lengths in the guard in millimetres (converted to metres here, once).
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Mapping, Optional, Sequence, Union

from ..core.errors import InputError
from ..core.units import MM

Value = Union[float, int, bool, str]

ALGORITHMS = ("gauss-seidel", "jacobi")
LOG_LEVELS = ("ok", "warning", "discard", "error", "fatal")  # fmi2Status order: messages at or above the level are shown

_TOP_KEYS = {"name", "description", "experiment", "components", "connections", "record", "metrics", "guard"}
_EXPERIMENT_KEYS = {"start", "stop", "step", "algorithm", "output_interval", "realtime", "log_level"}
_COMPONENT_KEYS = {"fmu", "parameters"}
_RECORD_KEYS = {"variables"}
_METRICS_KEYS = {"path", "controller", "plant", "settling_time"}
_GUARD_KEYS = {"max_tracking_error_mm"}


# ---------------------------------------------------------------------------------------------
# the frozen model of a scenario

@dataclass(frozen=True)
class Experiment:
    """start, stop, step, output_interval : float [s]; algorithm : 'gauss-seidel' | 'jacobi';
    realtime : pace steps to the wall clock; log_level : lowest FMU log status shown."""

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
    guid, parameters ((name, value), ... in file order, applied before initialization) and
    its model description's variables by name."""

    name: str
    fmu: Path
    model: str
    guid: str
    parameters: tuple[tuple[str, Value], ...]
    variables: Mapping[str, VariableInfo] = field(repr=False, compare=False)

    def parameter(self, name: str, default: Any = None) -> Any:
        """The scenario's value of a parameter, else the model description's start, else default."""
        for n, v in self.parameters:
            if n == name:
                return v
        var = self.variables.get(name)
        if var is None or var.start is None:
            return default
        return parse_start(var)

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
# model descriptions

def describe_fmu(path: Path) -> tuple[str, str, dict[str, VariableInfo]]:
    """(modelName, guid, variables by name) from an FMU's modelDescription.xml (no binary loaded)."""
    from fmpy import read_model_description

    md = read_model_description(str(path))
    if md.coSimulation is None:
        raise InputError(f"{path}: the FMU does not support FMI 2.0 co-simulation")
    deps: dict[str, Optional[tuple[str, ...]]] = {}
    for u in md.outputs:
        deps[u.variable.name] = None if u.dependencies is None else tuple(
            d.name for d in u.dependencies if d.causality == "input")
    variables = {}
    for v in md.modelVariables:
        variables[v.name] = VariableInfo(v.name, int(v.valueReference), v.type, v.causality or "local",
                                         v.variability or "continuous",
                                         None if v.start is None else str(v.start), deps.get(v.name))
    return md.modelName, md.guid, variables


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


def _resolve_model(name: str, where: str) -> Path:
    """Path of a built model name (built on demand into the default build directory)."""
    from ..core import interfaces

    if name not in interfaces.REGISTRY:
        raise InputError(f"{where}: unknown FMU model {name!r}; expected a built model name "
                         f"({', '.join(sorted(interfaces.REGISTRY))}) or a path ending in .fmu")
    from ..core.errors import CkcError, RunError

    fmubuild = _fmubuild()
    try:  # builds a missing or out-of-date FMU; an up-to-date one is kept (a few ms)
        build_dir = Path(fmubuild.default_build_dir())
        build_dir.mkdir(parents=True, exist_ok=True)
        with open(build_dir / ".build.lock", "w") as lock:  # runs in parallel must not race a build
            try:
                import fcntl

                fcntl.flock(lock, fcntl.LOCK_EX)
            except ImportError:  # pragma: no cover - not POSIX
                pass
            return Path(fmubuild.build_all(names=[name])[name])
    except CkcError:
        raise
    except Exception as exc:
        raise RunError(f"{where}: building FMU {name} failed: {exc}") from None


def _fmubuild():
    try:
        from ..export import fmubuild
    except ImportError:  # pragma: no cover - the build module's other spelling
        from .. import build as fmubuild
    return fmubuild


# ---------------------------------------------------------------------------------------------
# parsing helpers

def _type_name(v: Any) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "an array", dict: "a table"}.get(type(v), type(v).__name__)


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

    def number(self, data: dict, name: str, key: str, default: float, positive: bool = False,
               non_negative: bool = False) -> float:
        if name not in data:
            return default
        v = data[name]
        full = f"{key}.{name}"
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.fail(full, f"is {_type_name(v)} ({v!r})", "a number in SI units")
        if not math.isfinite(v):
            raise self.fail(full, f"is {v!r}", "a finite number")
        if positive and v <= 0:
            raise self.fail(full, f"is {v!r}", "a positive number")
        if non_negative and v < 0:
            raise self.fail(full, f"is {v!r}", "a non-negative number")
        return float(v)

    def string(self, data: dict, name: str, key: str, default: Optional[str],
               choices: Optional[Sequence[str]] = None) -> Optional[str]:
        if name not in data:
            return default
        v = data[name]
        full = f"{key}.{name}"
        if not isinstance(v, str):
            raise self.fail(full, f"is {_type_name(v)} ({v!r})", "a string")
        if choices is not None and v not in choices:
            raise self.fail(full, f"is {v!r}", "one of " + ", ".join(repr(c) for c in choices))
        return v

    def ref(self, text: Any, key: str) -> tuple[str, str]:
        if not isinstance(text, str) or text.count(".") < 1 or text.startswith(".") or text.endswith("."):
            raise self.fail(key, f"{text!r} is not a variable reference", "'instance.variable'")
        inst, var = text.split(".", 1)
        return inst, var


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
# loading

@dataclass(frozen=True)
class Overrides:
    """Command-line overrides: step, stop [s], algorithm, realtime, and --set inst.param=value."""

    step: Optional[float] = None
    stop: Optional[float] = None
    algorithm: Optional[str] = None
    realtime: Optional[bool] = None
    sets: tuple[tuple[str, str, Value], ...] = ()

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


def load(path: Union[str, Path], overrides: Overrides = Overrides(),
         describe: Callable[[Path], tuple[str, str, dict[str, VariableInfo]]] = describe_fmu,
         resolve_model: Callable[[str, str], Path] = _resolve_model) -> Scenario:
    """Read, override and validate a scenario file; InputError naming file and key otherwise."""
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


def from_dict(data: dict, file: Optional[Path], overrides: Overrides = Overrides(),
              describe: Callable[[Path], tuple[str, str, dict[str, VariableInfo]]] = describe_fmu,
              resolve_model: Callable[[str, str], Path] = _resolve_model) -> Scenario:
    """Validate a parsed scenario (see :func:`load`); FMU paths are relative to ``file``."""
    ck = _Checker(file)
    base = file.parent if file else Path.cwd()
    ck.keys(data, _TOP_KEYS, "")
    name = ck.string(data, "name", "", file.stem if file else "scenario")
    description = ck.string(data, "description", "", "")

    # experiment ------------------------------------------------------------------------
    ex = ck.table(data.get("experiment", {}), "experiment")
    ck.keys(ex, _EXPERIMENT_KEYS, "experiment")
    start = ck.number(ex, "start", "experiment", 0.0)
    stop = ck.number(ex, "stop", "experiment", 1.0)
    step = ck.number(ex, "step", "experiment", 1e-3, positive=True)
    out_int = ck.number(ex, "output_interval", "experiment", 0.0, non_negative=True)
    algorithm = ck.string(ex, "algorithm", "experiment", "gauss-seidel", ALGORITHMS)
    log_level = ck.string(ex, "log_level", "experiment", "warning", LOG_LEVELS)
    realtime = ex.get("realtime", False)
    if not isinstance(realtime, bool):
        raise ck.fail("experiment.realtime", f"is {_type_name(realtime)} ({realtime!r})", "true or false")
    if overrides.step is not None:
        if not (overrides.step > 0 and math.isfinite(overrides.step)):
            raise InputError(f"--step {overrides.step!r}: expected a positive time in s")
        step = float(overrides.step)
    if overrides.stop is not None:
        if not math.isfinite(overrides.stop):
            raise InputError(f"--stop {overrides.stop!r}: expected a finite time in s")
        stop = float(overrides.stop)
    if overrides.algorithm is not None:
        if overrides.algorithm not in ALGORITHMS:
            raise InputError(f"--algorithm {overrides.algorithm!r}: expected one of {', '.join(ALGORITHMS)}")
        algorithm = overrides.algorithm
    if overrides.realtime is not None:
        realtime = overrides.realtime
    src = "--stop" if overrides.stop is not None else "experiment.stop"
    if stop <= start:
        raise ck.fail(src, f"stop time {stop!r} s is not after the start time {start!r} s",
                      "experiment.stop > experiment.start")
    n = (stop - start) / step
    if abs(n - round(n)) > 1e-6 * max(1.0, n):
        raise ck.fail(src, f"stop - start = {stop - start!r} s is not a whole number of steps of {step!r} s",
                      "a duration that is a multiple of experiment.step")
    if out_int:
        m = out_int / step
        if abs(m - round(m)) > 1e-6 * max(1.0, m) or round(m) < 1:
            raise ck.fail("experiment.output_interval", f"{out_int!r} s is not a whole multiple of the "
                          f"step {step!r} s", "a multiple of experiment.step (or 0 for every step)")
    experiment = Experiment(start, stop, step, algorithm, out_int, realtime, log_level)

    # components ------------------------------------------------------------------------
    comps_raw = ck.table(data.get("components"), "components") if "components" in data else None
    if not comps_raw:
        raise ck.fail("components", "no components", "at least one [components.<instance>] table")
    sets_by_inst: dict[str, list[tuple[str, Value]]] = {}
    for inst, pname, value in overrides.sets:
        if inst not in comps_raw:
            raise InputError(f"--set {inst}.{pname}: unknown instance {inst!r}; expected one of "
                             f"{', '.join(comps_raw)}")
        sets_by_inst.setdefault(inst, []).append((pname, value))

    described: dict[str, tuple[Path, str, str, dict[str, VariableInfo], dict]] = {}
    for inst, comp in comps_raw.items():
        key = f"components.{inst}"
        if not inst.isidentifier():
            raise ck.fail(key, f"instance name {inst!r} is not an identifier", "letters, digits and '_'")
        comp = ck.table(comp, key)
        ck.keys(comp, _COMPONENT_KEYS, key)
        if "fmu" not in comp:
            raise ck.fail(f"{key}.fmu", "missing", "a built model name (e.g. \"CkcPlant\") or a path to an .fmu")
        fmu = comp["fmu"]
        if not isinstance(fmu, str) or not fmu:
            raise ck.fail(f"{key}.fmu", f"is {_type_name(fmu)} ({fmu!r})",
                          "a built model name (e.g. \"CkcPlant\") or a path to an .fmu")
        if fmu.endswith(".fmu") or "/" in fmu or "\\" in fmu:
            fmu_path = (base / fmu).resolve()
            if not fmu_path.is_file():
                raise ck.fail(f"{key}.fmu", f"file {fmu_path} not found", "an existing .fmu file")
        else:
            fmu_path = resolve_model(fmu, f"{ck.file}: {key}.fmu")
        try:
            model, guid, variables = describe(fmu_path)
        except InputError:
            raise
        except Exception as exc:  # a broken archive or XML: still bad input, no traceback
            raise ck.fail(f"{key}.fmu", f"cannot read the model description of {fmu_path}: {exc}",
                          "an FMI 2.0 co-simulation FMU") from None
        params = ck.table(comp.get("parameters", {}), f"{key}.parameters")
        described[inst] = (fmu_path, model, guid, variables, dict(params))

    components = []
    for inst, (fmu_path, model, guid, variables, params) in described.items():
        values: dict[str, Value] = {}
        for pname, value in params.items():
            values[pname] = _check_value(f"{ck.file}: components.{inst}.parameters.{pname}", model, variables,
                                         pname, value)
        for pname, value in sets_by_inst.get(inst, []):
            values[pname] = _check_value(f"--set {inst}.{pname}", model, variables, pname, value)
        components.append(Component(inst, fmu_path, model, guid, tuple(values.items()), variables))
    by_name = {c.name: c for c in components}

    # connections -----------------------------------------------------------------------
    conns_raw = ck.table(data.get("connections", {}), "connections")
    connections = []
    for tgt, src in conns_raw.items():
        key = f"connections.\"{tgt}\""
        t_inst, t_var = ck.ref(tgt, key)
        s_inst, s_var = ck.ref(src, key)
        t = _check_ref(ck, key, by_name, t_inst, t_var)
        s = _check_ref(ck, key, by_name, s_inst, s_var)
        if t.causality != "input":
            raise ck.fail(key, f"{tgt} is {t.causality!r}, a connection's key must be an input",
                          "\"<instance>.<input>\" = \"<instance>.<output>\"")
        if s.causality != "output":
            raise ck.fail(key, f"{src} is {s.causality!r}, a connection's value must be an output",
                          "\"<instance>.<input>\" = \"<instance>.<output>\"")
        if t.type != s.type:
            raise ck.fail(key, f"{src} is {s.type} but {tgt} is {t.type}", "variables of the same type")
        if s.type != "Real":
            raise ck.fail(key, f"{src} is {s.type}", "Real variables (the master exchanges Reals only)")
        if any(n == t_var for n, _ in by_name[t_inst].parameters):
            raise ck.fail(key, f"input {tgt} is connected and also given a value in "
                          f"components.{t_inst}.parameters", "one or the other")
        connections.append(Connection((s_inst, s_var), (t_inst, t_var)))

    connected = {c.target for c in connections}
    for c in components:
        for v in c.inputs:
            if (c.name, v.name) not in connected and not any(n == v.name for n, _ in c.parameters):
                raise ck.fail(f"components.{c.name}", f"input {c.name}.{v.name} is not connected and has "
                              "no value", f"a connection \"{c.name}.{v.name}\" = \"<instance>.<output>\" or "
                              f"components.{c.name}.parameters.{v.name}")

    # record ----------------------------------------------------------------------------
    rec_raw = ck.table(data.get("record", {}), "record")
    ck.keys(rec_raw, _RECORD_KEYS, "record")
    if "variables" in rec_raw:
        rv = rec_raw["variables"]
        if not isinstance(rv, list) or not rv:
            raise ck.fail("record.variables", f"is {_type_name(rv)}", "a non-empty array of \"instance.variable\"")
        record = []
        for i, text in enumerate(rv):
            key = f"record.variables[{i}]"
            inst, var = ck.ref(text, key)
            info = _check_ref(ck, key, by_name, inst, var)
            if info.type != "Real":
                raise ck.fail(key, f"{text} is {info.type}", "a Real variable")
            if info.causality not in ("output", "input"):
                raise ck.fail(key, f"{text} is a {info.causality}", "an output or input")
            if (inst, var) in record:
                raise ck.fail(key, f"{text} is listed twice", "each variable once")
            record.append((inst, var))
    else:
        record = [(c.name, v.name) for c in components for v in c.outputs if v.type == "Real"]

    # metrics and guard -----------------------------------------------------------------
    met = ck.table(data.get("metrics", {}), "metrics")
    ck.keys(met, _METRICS_KEYS, "metrics")
    roles = {}
    for role in ("path", "controller", "plant"):
        if role in met:  # named in the file: must exist and have the role's outputs
            r = ck.string(met, role, "metrics", None)
            if r not in by_name:
                raise ck.fail(f"metrics.{role}", f"unknown instance {r!r}", f"one of {', '.join(by_name)}")
            _check_role(ck, role, r, by_name)
        else:  # default: the instance of that name, if it has the role's outputs
            r = role if role in by_name and not _missing(role, by_name[role]) else None
        roles[role] = r
    settling = ck.number(met, "settling_time", "metrics", 0.5, non_negative=True)
    metrics = MetricsRoles(roles["path"], roles["controller"], roles["plant"], settling)

    gd = ck.table(data.get("guard", {}), "guard")
    ck.keys(gd, _GUARD_KEYS, "guard")
    max_err = ck.number(gd, "max_tracking_error_mm", "guard", 0.0, non_negative=True) * MM
    if max_err and (metrics.path is None or metrics.plant is None):
        raise ck.fail("guard.max_tracking_error_mm", "needs a path and a plant instance",
                      "metrics.path and metrics.plant naming instances with x_d, y_d and x, y")
    return Scenario(name, file, description, experiment, tuple(components), tuple(connections),
                    tuple(record), metrics, Guard(max_err))


_ROLE_VARS = {"path": ("x_d", "y_d", "vx_d", "vy_d"), "controller": ("F1", "F2"),
              "plant": ("x", "y", "l1", "l2", "l1_dot", "l2_dot")}


def _missing(role: str, comp: Component) -> list[str]:
    return [n for n in _ROLE_VARS[role] if n not in comp.variables or comp.variables[n].causality != "output"]


def _check_role(ck: _Checker, role: str, inst: str, by_name: Mapping[str, Component]) -> None:
    missing = _missing(role, by_name[inst])
    if missing:
        raise ck.fail(f"metrics.{role}", f"instance {inst!r} ({by_name[inst].model}) has no output "
                      f"{', '.join(missing)}", f"an instance with outputs {', '.join(_ROLE_VARS[role])}")


def _check_ref(ck: _Checker, key: str, by_name: Mapping[str, Component], inst: str, var: str) -> VariableInfo:
    if inst not in by_name:
        raise ck.fail(key, f"unknown instance {inst!r}", f"one of {', '.join(by_name)}")
    comp = by_name[inst]
    if var not in comp.variables:
        ports = [v.name for v in comp.variables.values() if v.causality in ("input", "output")]
        raise ck.fail(key, f"{comp.model} ({inst}) has no variable {var!r}", f"one of {', '.join(ports)}")
    return comp.variables[var]


def _check_value(key: str, model: str, variables: Mapping[str, VariableInfo], name: str, value: Any) -> Value:
    """A parameter (or unconnected input) value checked against the model description."""
    if name not in variables:
        settable = [v.name for v in variables.values() if v.causality in ("parameter", "input")]
        raise InputError(f"{key}: {model} has no parameter {name!r}; expected one of {', '.join(settable)}")
    var = variables[name]
    if var.causality not in ("parameter", "input"):
        raise InputError(f"{key}: {name} is an {var.causality} of {model}, it cannot be given a value; "
                         "expected a parameter or an unconnected input")
    if var.variability == "constant":
        raise InputError(f"{key}: {name} is a constant of {model}; expected a parameter")
    t = var.type
    if t == "Real":
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise InputError(f"{key}: is {_type_name(value)} ({value!r}); expected a finite number "
                             f"(Real parameter of {model})")
        return float(value)
    if t in ("Integer", "Enumeration"):
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(f"{key}: is {_type_name(value)} ({value!r}); expected an integer ({t} of {model})")
        return int(value)
    if t == "Boolean":
        if not isinstance(value, bool):
            raise InputError(f"{key}: is {_type_name(value)} ({value!r}); expected true or false "
                             f"(Boolean of {model})")
        return value
    if not isinstance(value, str):
        raise InputError(f"{key}: is {_type_name(value)} ({value!r}); expected a string (String of {model})")
    return value


def with_experiment(s: Scenario, **changes: Any) -> Scenario:
    """A copy of a validated scenario with experiment fields changed (used by tests and benchmarks)."""
    return replace(s, experiment=replace(s.experiment, **changes))
