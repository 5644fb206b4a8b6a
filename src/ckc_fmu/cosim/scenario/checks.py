"""The checks of a scenario: the experiment's ranges, and every reference and parameter value
against the components' model descriptions (:class:`.model.Component`), each failure an
InputError naming the file, the key and what was expected. :func:`.loading.build_scenario`
calls them in order; :func:`check_value` also checks a sweep file's values.
"""
from __future__ import annotations

import math
from typing import Any, Mapping, Optional, Sequence

from ...core import bounds
from ...core.bounds import TIME_LIMIT
from ...core.errors import InputError
from ...core.fmitypes import LOG_LEVELS
from ...core.roles import GRIPPER, ROLES, SETPOINT
from ...core.units import MM
from .checker import Checker, type_name
from .model import ALGORITHMS, Component, Connection, Experiment, Guard, MetricsRoles, RolesSpec, Value, VariableInfo

_CONNECTION_EXPECTED = "\"<instance>.<input>\" = \"<instance>.<output>\""


def check_name(ck: Checker, name: str) -> str:
    """The scenario's name is one plain path component (the default output folder is
    results/<name>/): not empty, not '.' or '..', no path separator, no control character."""
    if (not name or name in (".", "..") or "/" in name or "\\" in name or not name.isprintable()
            or name != name.strip()):
        raise ck.fail("name", f"{name!r} is not a plain folder name (the default output folder is "
                      "results/<name>/)", "one path component without '/' or '\\' (use --out to write elsewhere)")
    return name


def check_experiment(ck: Checker, ex: Experiment, stop_key: str = "experiment.stop",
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



def check_connection(ck: Checker, c: Connection, by_name: Mapping[str, Component]) -> None:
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


def check_inputs_fed(ck: Checker, connections: Sequence[Connection], components: Sequence[Component]) -> None:
    """Every input is connected or given a value."""
    connected = {c.target for c in connections}
    for c in components:
        for v in c.inputs:
            if (c.name, v.name) not in connected and not any(n == v.name for n, _ in c.parameters):
                raise ck.fail(f"components.{c.name}", f"input {c.name}.{v.name} is not connected and has "
                              "no value", f"a connection \"{c.name}.{v.name}\" = \"<instance>.<output>\" or "
                              f"components.{c.name}.parameters.{v.name}")


def check_record(ck: Checker, record: Optional[Sequence[tuple[str, str]]],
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


def check_roles(ck: Checker, spec: RolesSpec, by_name: Mapping[str, Component]) -> MetricsRoles:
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


def _check_role(ck: Checker, role: str, inst: str, by_name: Mapping[str, Component]) -> None:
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


def check_guard(ck: Checker, guard: Guard, metrics: MetricsRoles) -> Guard:
    key = "guard.max_tracking_error_mm"
    ck.bounded(key, guard.max_tracking_error / MM, 0.0, unit="mm", what="a non-negative distance")
    if guard.max_tracking_error and (metrics.path is None or metrics.plant is None):
        raise ck.fail(key, "needs a path and a plant instance",
                      f"metrics.path and metrics.plant naming instances with {', '.join(SETPOINT)} "
                      f"and {', '.join(GRIPPER)}")
    return guard


def _check_ref(ck: Checker, key: str, by_name: Mapping[str, Component], inst: str, var: str) -> VariableInfo:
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
            raise InputError(f"{key}: is {type_name(value)} ({bounds.show(value)}); expected a finite "
                             f"number (Real parameter of {model})")
        return bounds.finite(key, value, what=f"a finite number (Real parameter of {model})")
    if t in ("Integer", "Enumeration"):
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(f"{key}: is {type_name(value)} ({bounds.show(value)}); expected an integer "
                             f"({t} of {model})")
        return bounds.count(key, value, *bounds.INT32, what=f"an integer ({t} of {model}, a 32-bit int)")
    if t == "Boolean":
        if not isinstance(value, bool):
            raise InputError(f"{key}: is {type_name(value)} ({bounds.show(value)}); expected true or "
                             f"false (Boolean of {model})")
        return value
    if not isinstance(value, str):
        raise InputError(f"{key}: is {type_name(value)} ({bounds.show(value)}); expected a string "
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

