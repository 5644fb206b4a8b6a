"""The TOML parsers of a scenario file: one per table, types and shapes only.

:func:`parse_tables` turns a parsed TOML document into a :class:`.model.ScenarioSpec`, each value
of its type but not yet checked against a range or a model description (that is
:func:`.loading.build_scenario`'s job). Every problem is an InputError naming the file and key.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Optional

from ...core.roles import ROLES
from ...core.units import MM
from .checker import Checker, type_name
from .model import ComponentSpec, Connection, Experiment, Guard, RolesSpec, ScenarioSpec

_TOP_KEYS = {"name", "description", "experiment", "components", "connections", "record", "metrics", "guard"}
_EXPERIMENT_KEYS = {"start", "stop", "step", "algorithm", "output_interval", "realtime", "log_level"}
_COMPONENT_KEYS = {"fmu", "parameters"}
_RECORD_KEYS = {"variables"}
_METRICS_KEYS = {*ROLES, "settling_time"}
_GUARD_KEYS = {"max_tracking_error_mm"}
_FMU_EXPECTED = "a built model name (e.g. \"CkcPlant\") or a path to an .fmu"


def parse_tables(data: Mapping, file: Optional[Path]) -> ScenarioSpec:
    """A parsed TOML document as a ScenarioSpec; FMU paths are relative to ``file``'s folder."""
    ck = Checker(file)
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


def parse_experiment(ck: Checker, table: Any) -> Experiment:
    """[experiment]: absent keys take the Experiment defaults; ranges are checked later."""
    ex = ck.table(table, "experiment")
    ck.keys(ex, _EXPERIMENT_KEYS, "experiment")
    d = Experiment()
    realtime = ex.get("realtime", d.realtime)
    if not isinstance(realtime, bool):
        raise ck.fail("experiment.realtime", f"is {type_name(realtime)} ({realtime!r})", "true or false")
    return Experiment(start=ck.number(ex, "start", "experiment", d.start),
                      stop=ck.number(ex, "stop", "experiment", d.stop),
                      step=ck.number(ex, "step", "experiment", d.step),
                      algorithm=ck.string(ex, "algorithm", "experiment", d.algorithm),
                      output_interval=ck.number(ex, "output_interval", "experiment", d.output_interval),
                      realtime=realtime,
                      log_level=ck.string(ex, "log_level", "experiment", d.log_level))


def parse_components(ck: Checker, table: Any, base: Path) -> tuple[ComponentSpec, ...]:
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
            raise ck.fail(f"{key}.fmu", f"is {type_name(fmu)} ({fmu!r})", _FMU_EXPECTED)
        is_path = fmu.endswith(".fmu") or "/" in fmu or "\\" in fmu
        params = ck.table(comp.get("parameters", {}), f"{key}.parameters")
        out.append(ComponentSpec(inst, (base / fmu).resolve() if is_path else fmu, tuple(params.items())))
    return tuple(out)


def parse_connections(ck: Checker, table: Any) -> tuple[Connection, ...]:
    """[connections]: ``"<instance>.<input>" = "<instance>.<output>"``, in file order."""
    out = []
    for tgt, src in ck.table(table, "connections").items():
        key = f"connections.\"{tgt}\""
        target = ck.ref(tgt, key)
        out.append(Connection(ck.ref(src, key), target))
    return tuple(out)


def parse_record(ck: Checker, table: Any) -> Optional[tuple[tuple[str, str], ...]]:
    """[record] variables = ["inst.var", ...]; None when absent (every Real output)."""
    rec = ck.table(table, "record")
    ck.keys(rec, _RECORD_KEYS, "record")
    if "variables" not in rec:
        return None
    rv = rec["variables"]
    if not isinstance(rv, list) or not rv:
        raise ck.fail("record.variables", f"is {type_name(rv)}", "a non-empty array of \"instance.variable\"")
    return tuple(ck.ref(text, f"record.variables[{i}]") for i, text in enumerate(rv))


def parse_metrics(ck: Checker, table: Any) -> RolesSpec:
    """[metrics]: path, controller, plant (instance names) and settling_time [s]."""
    met = ck.table(table, "metrics")
    ck.keys(met, _METRICS_KEYS, "metrics")
    named = tuple((role, ck.string(met, role, "metrics", None)) for role in ROLES if role in met)
    return RolesSpec(named, ck.number(met, "settling_time", "metrics", RolesSpec().settling_time))


def parse_guard(ck: Checker, table: Any) -> Guard:
    """[guard] max_tracking_error_mm [mm], converted to metres."""
    gd = ck.table(table, "guard")
    ck.keys(gd, _GUARD_KEYS, "guard")
    return Guard(ck.number(gd, "max_tracking_error_mm", "guard", Guard().max_tracking_error / MM) * MM)
