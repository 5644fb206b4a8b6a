"""Loading a scenario: the one constructor :func:`build_scenario` (a :class:`.model.ScenarioSpec`
checked into a :class:`.model.Scenario`, for every format), the TOML file's :func:`load` and
:func:`from_dict`, and :func:`find_scenario`, which finds a bundled scenario by name.
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable, Mapping, Optional, Sequence, Union

import tomllib

from ...bundled import scenario_files
from ...core.errors import InputError
from .checker import Checker
from .checks import (did_you_mean, settable_names, check_connection, check_experiment, check_guard, check_inputs_fed, check_name, check_record,
                     check_roles, check_value)
from .description import Describe, describe_fmu
from .model import Component, ComponentSpec, Scenario, ScenarioSpec, Value
from .overrides import Overrides, apply_overrides
from .parse import parse_tables

#: how the constructor turns a component's model name into a built FMU: ``resolve_model(name, where) -> Path``
ResolveModel = Callable[[str, str], Path]


def build_scenario(spec: ScenarioSpec, overrides: Overrides = Overrides(), describe: Describe = describe_fmu,
                   resolve_model: Optional[ResolveModel] = None) -> Scenario:
    """The one constructor of a :class:`Scenario`, for every scenario format.

    In this order: :func:`apply_overrides`; the experiment's ranges; each component's FMU
    (a path as given, a model name through ``resolve_model(name, where) -> Path``; without
    one a model name is an InputError) read by ``describe`` and its parameter values checked
    against the model description; then the connections, the inputs left unfed, the record,
    the roles and the guard, which all need every component described first.
    """
    ck = Checker(spec.file)
    check_name(ck, spec.name)
    spec = apply_overrides(spec, overrides)
    stop_key = overrides.key("stop") if overrides.stop is not None else "experiment.stop"
    step_key = overrides.key("step") if overrides.step is not None else "experiment.step"
    experiment = check_experiment(ck, spec.experiment, stop_key, step_key)
    components = tuple(_component(ck, c, describe, resolve_model) for c in spec.components)
    _refuse_bare_sets(overrides, components)
    by_name = {c.name: c for c in components}
    for c in spec.connections:
        check_connection(ck, c, by_name)
    check_inputs_fed(ck, spec.connections, components)
    metrics = check_roles(ck, spec.roles, by_name)
    return Scenario(spec.name, spec.file, spec.description, experiment, components, tuple(spec.connections),
                    check_record(ck, spec.record, by_name), metrics, check_guard(ck, spec.guard, metrics))


def _refuse_bare_sets(overrides: Overrides, components: Sequence[Component]) -> None:
    """``--set kp1=3`` (no instance): refused, naming the instances that have such a parameter."""
    for inst, name, value in overrides.sets:
        if inst:
            continue
        owners = [c.name for c in components if name in settable_names(c.variables, inputs=False)]
        text = value if not isinstance(value, str) else repr(value)
        if owners:
            hint = " or ".join(f"--set {o}.{name}={text}" for o in owners)
            raise InputError(f"--set {name}={text}: no instance named; did you mean {hint}?")
        every = sorted({n for c in components for n in settable_names(c.variables, inputs=False)})
        raise InputError(f"--set {name}={text}: no instance named, and no component has a parameter {name!r}"
                         f"{did_you_mean(name, every)}; expected inst.param=value (e.g. controller.kp1=2400)")


def _fmu_path(ck: Checker, spec: ComponentSpec, resolve_model: Optional[ResolveModel]) -> Path:
    key = f"components.{spec.name}.fmu"
    if isinstance(spec.source, Path):
        if not spec.source.is_file():
            raise ck.fail(key, f"file {spec.source} not found", "an existing .fmu file")
        return spec.source
    if resolve_model is None:
        raise ck.fail(key, f"model name {spec.source!r}, and no model resolver was given to build it",
                      "a path to an .fmu (model names resolve when loaded through the ckc-fmu commands)")
    return resolve_model(spec.source, f"{ck.file}: {key}")


def _component(ck: Checker, spec: ComponentSpec, describe: Describe,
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


def find_scenario(text: Union[str, Path]) -> Path:
    """The scenario a command-line argument names: an existing file as given; else, for a bare
    name (no folder, no suffix, e.g. ``line``; a folder of that name here does not count), the
    bundled ``<name>.toml``
    (:func:`ckc_fmu.bundled.scenario_files`), an InputError listing the bundled names if there
    is none; anything else as given (the loader then reports it missing)."""
    path = Path(text)
    # a folder of that name (the output of an earlier 'run NAME --out NAME') is not the file meant
    if path.is_file() or path.suffix or len(path.parts) != 1 or "/" in str(text) or "\\" in str(text):
        return path
    bundled = scenario_files()
    if path.name in bundled:
        return bundled[path.name]
    raise InputError(f"{text}: no such scenario file, and no bundled scenario of that name"
                     f"{did_you_mean(path.name, list(bundled))}; expected a "
                     f"file, or one of the bundled scenarios: {', '.join(bundled) or '(none)'}")
