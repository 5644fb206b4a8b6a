"""Reading an FMU's model description into the scenario's terms (:class:`.model.ModelDescription`).

``fmpy.read_model_description`` reads the XML only; no FMU binary is loaded. What is read is
kept between runs by the FMU file's content hash (:mod:`ckc_fmu.cosim.fmucache`), and records
the FMU's fmiVersion, which picks the slave that runs it.
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable, Optional

from ...core.errors import InputError
from ...core.fmitypes import table_type
from .model import ModelDescription, VariableInfo

#: the FMI versions the master runs
FMI_VERSIONS = ("2.0", "3.0")

#: how the constructor reads a component's model description (:func:`describe_fmu`, or a stand-in in tests)
Describe = Callable[[Path], ModelDescription]


def describe_fmu(path: Path) -> ModelDescription:
    """An FMU's :class:`ModelDescription` (no binary loaded); kept between runs by the file's
    content hash (:mod:`ckc_fmu.cosim.fmucache`). FMI 3.0 co-simulation FMUs are described in the checker's
    terms (Float64 as Real, the integer types as Integer; the independent variable left out)."""
    from .. import fmucache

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
                          if v.causality != "independent"]}  # (FMI 3.0's time variable)

