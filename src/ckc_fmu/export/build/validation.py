"""The validation of a built FMU: fmpy's, plus the house checks against its interface table.

Every build runs :func:`validate_fmu` before its FMU replaces the old one; ``ckc-fmu validate``
runs it on the FMUs of a folder. The checks read the model description as both FMI versions
write it (FMI 2.0 ``ScalarVariable`` with a type child, FMI 3.0 typed elements).
"""
from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Iterator, Optional

from ...core.errors import InputError
from ...core.fmitypes import table_type
from ...core.interfaces import MODEL_EXCHANGE, REGISTRY, Interface
from .folder import default_build_dir


def validate_fmu(path: Path, interface: Optional[Interface] = None) -> list[str]:
    """fmpy's validation of one FMU plus the house checks: a unit on every Real (defined in
    UnitDefinitions), a description and an explicit variability on every variable, a model
    version, a DefaultExperiment, and (with its interface table) the ports and the output
    dependencies of the table."""
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu as fmpy_validate

    path = Path(path)
    problems = list(fmpy_validate(str(path)))
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as exc:  # noqa: BLE001 - an unreadable FMU is one more problem
        return problems or [f"cannot read the model description: {exc}"]
    units = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        if not v.description:
            problems.append(f'variable "{v.name}" has no description')
        if v.type in ("Real", "Float64") and not v.unit:
            problems.append(f'Real variable "{v.name}" has no unit')
        elif v.unit and v.unit not in units:
            problems.append(f'unit "{v.unit}" of "{v.name}" is not in UnitDefinitions')
    try:
        with zipfile.ZipFile(path) as zf:
            raw = zf.read("modelDescription.xml").decode()
    except (OSError, KeyError, zipfile.BadZipFile) as exc:
        return problems + [f"cannot read modelDescription.xml: {exc}"]
    from lxml import etree

    root = etree.fromstring(raw.encode())
    for name, tag, variability in _variable_elements(root):
        if variability is None and tag not in ("Real", "Float64"):
            problems.append(f'non-Real variable "{name}" has no explicit variability')
    if not md.version:
        problems.append("modelDescription has no model version")
    if md.defaultExperiment is None:
        problems.append("modelDescription has no DefaultExperiment")
    if not md.initialUnknowns and any(v.causality == "output" for v in md.modelVariables):
        problems.append("ModelStructure has no InitialUnknowns")
    if interface is None:
        interface = REGISTRY.get(md.modelName) or MODEL_EXCHANGE.get(md.modelName)
    if interface is not None:
        got = [(v.name, v.causality, table_type(v.type)) for v in md.modelVariables
               if v.causality != "independent"]
        want = [(v.name, v.causality, v.type) for v in interface.variables]
        if got != want:
            problems.append(f"variables differ from the current {interface.model_name} interface table "
                            f"(a stale build? run ckc-fmu build)")
        else:
            deps = {u.variable.name: sorted(d.name for d in (u.dependencies or []) if d.causality == "input")
                    for u in md.outputs}
            for v in interface.of("output"):
                if deps.get(v.name) != sorted(v.depends):
                    problems.append(f'output "{v.name}" dependencies {deps.get(v.name)} != table {sorted(v.depends)}')
    return problems


def _variable_elements(root) -> Iterator[tuple[str, str, Optional[str]]]:
    """(name, type, variability) of every variable element of a model description (FMI 2.0:
    ScalarVariable and its type child; FMI 3.0: the typed elements)."""
    mv = root.find("ModelVariables")
    for e in ([] if mv is None else mv):
        tag = e[0].tag if e.tag == "ScalarVariable" and len(e) else e.tag
        yield e.get("name"), tag, e.get("variability")


def validate_dir(directory: Optional[Path] = None) -> dict[str, list[str]]:
    """Problems per FMU (file name -> list, empty when valid) for every ``*.fmu`` in directory."""
    directory = Path(directory or default_build_dir())
    if not directory.is_dir():
        raise InputError(f"FMU folder {directory} does not exist (build it with 'ckc-fmu build')")
    fmus = sorted(directory.glob("*.fmu"))
    if not fmus:
        raise InputError(f"no *.fmu files in {directory} (build them with 'ckc-fmu build --out {directory}')")
    return {p.name: validate_fmu(p) for p in fmus}
