"""SSP export: a scenario as a System Structure Package (the layout in :mod:`ckc_fmu.export.ssp`).

Numbers are written with Python's shortest round-trip repr, so every value reads back bit
for bit.
"""
from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Optional, Union

from ...core.errors import RunError
from ..archive import validated_replace, xml_real
from .schema import CKC_ANNOTATION, FMU_MIME, NS, OSP_ANNOTATION, PARAMETER_SET, SSD_NAME, qname, validate_ssp

#: SSP connector kinds this exporter writes (the FMI causality of the same name)
_CONNECTOR_KINDS = ("input", "output", "parameter", "calculatedParameter")


def _bool(b: bool) -> str:
    return "true" if b else "false"


def _connector_kind(causality: str) -> Optional[str]:
    return causality if causality in _CONNECTOR_KINDS else None


def _fmu_file_names(components) -> dict[Path, str]:
    """resources/ file name per distinct FMU path (the FMU's file name, made unique)."""
    out: dict[Path, str] = {}
    used: set[str] = set()
    for c in components:
        p = Path(c.fmu).resolve()
        if p in out:
            continue
        stem, name, i = p.stem, p.name, 1
        while name in used:
            i += 1
            name = f"{stem}_{i}.fmu"
        used.add(name)
        out[p] = name
    return out


def _ssv(instance: str, parameters, variables) -> bytes:
    """One component's parameter set (named PARAMETER_SET, like every component's)."""
    from lxml import etree

    root = etree.Element(qname("ssv", "ParameterSet"), nsmap={"ssv": NS["ssv"], "ssc": NS["ssc"]},
                         version="1.0", name=PARAMETER_SET)
    params = etree.SubElement(root, qname("ssv", "Parameters"))
    for name, value in parameters:
        typ = variables[name].type
        p = etree.SubElement(params, qname("ssv", "Parameter"), name=name)
        if typ == "Real":
            etree.SubElement(p, qname("ssv", "Real"), value=xml_real(value))
        elif typ == "Integer":
            etree.SubElement(p, qname("ssv", "Integer"), value=str(int(value)))
        elif typ == "Boolean":
            etree.SubElement(p, qname("ssv", "Boolean"), value=_bool(bool(value)))
        elif typ == "String":
            etree.SubElement(p, qname("ssv", "String"), value=str(value))
        elif typ == "Enumeration":
            etree.SubElement(p, qname("ssv", "Integer"), value=str(int(value)))
        else:
            raise RunError(f"{instance}.{name}: cannot write a {typ} parameter to an SSP parameter set")
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def system_structure(scenario, fmu_names: dict[Path, str]) -> bytes:
    """SystemStructure.ssd of a validated scenario (FMUs under resources/ as fmu_names says)."""
    from fmpy import read_model_description
    from lxml import etree

    root = etree.Element(qname("ssd", "SystemStructureDescription"),
                         nsmap={k: NS[k] for k in ("ssd", "ssc", "ssv", "osp", "ckc")},
                         version="1.0", name=scenario.name, generationTool="ckc-fmu export-ssp")
    system = etree.SubElement(root, qname("ssd", "System"), name=scenario.name)
    if scenario.description:
        system.set("description", scenario.description)
    elements = etree.SubElement(system, qname("ssd", "Elements"))
    unit_defs: dict[str, object] = {}
    for c in scenario.components:
        md = read_model_description(str(c.fmu))
        for u in md.unitDefinitions:
            unit_defs.setdefault(u.name, u)
        comp = etree.SubElement(elements, qname("ssd", "Component"), name=c.name, type=FMU_MIME,
                                source=f"resources/{fmu_names[Path(c.fmu).resolve()]}",
                                implementation="CoSimulation")
        conns = etree.SubElement(comp, qname("ssd", "Connectors"))
        for v in md.modelVariables:
            kind = _connector_kind(v.causality)
            if kind is None:
                continue
            el = etree.SubElement(conns, qname("ssd", "Connector"), name=v.name, kind=kind)
            if v.description:
                el.set("description", v.description)
            if v.type == "Real":
                t = etree.SubElement(el, qname("ssc", "Real"))
                if v.unit:
                    t.set("unit", v.unit)
            elif v.type == "Enumeration":
                etree.SubElement(el, qname("ssc", "Enumeration"), name=v.declaredType.name)
            elif v.type in ("Integer", "Boolean", "String"):
                etree.SubElement(el, qname("ssc", v.type))
        if len(conns) == 0:
            comp.remove(conns)
        if c.parameters:
            pb = etree.SubElement(comp, qname("ssd", "ParameterBindings"))
            etree.SubElement(pb, qname("ssd", "ParameterBinding"), type="application/x-ssp-parameter-set",
                             source=f"resources/{c.name}.ssv")
    connections = etree.SubElement(system, qname("ssd", "Connections"))
    for conn in scenario.connections:
        etree.SubElement(connections, qname("ssd", "Connection"), startElement=conn.source[0],
                         startConnector=conn.source[1], endElement=conn.target[0], endConnector=conn.target[1])
    if len(connections) == 0:
        system.remove(connections)

    used_units = sorted({el.get("unit") for el in root.iter(qname("ssc", "Real")) if el.get("unit")})
    defined = [u for u in used_units if u in unit_defs and unit_defs[u].baseUnit is not None]
    if defined:
        units = etree.SubElement(root, qname("ssd", "Units"))
        for name in defined:
            bu = unit_defs[name].baseUnit
            u = etree.SubElement(units, qname("ssc", "Unit"), name=name)
            b = etree.SubElement(u, qname("ssc", "BaseUnit"))
            for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad"):
                e = int(getattr(bu, k, 0) or 0)
                if e:
                    b.set(k, str(e))
            if float(getattr(bu, "factor", 1.0) or 1.0) != 1.0:
                b.set("factor", xml_real(bu.factor))
            if float(getattr(bu, "offset", 0.0) or 0.0) != 0.0:
                b.set("offset", xml_real(bu.offset))

    ex = scenario.experiment
    de = etree.SubElement(root, qname("ssd", "DefaultExperiment"), startTime=xml_real(ex.start), stopTime=xml_real(ex.stop))
    ann = etree.SubElement(de, qname("ssd", "Annotations"))
    a = etree.SubElement(ann, qname("ssc", "Annotation"), type=OSP_ANNOTATION)
    alg = etree.SubElement(a, qname("osp", "Algorithm"))
    etree.SubElement(alg, qname("osp", "FixedStepAlgorithm"), baseStepSize=xml_real(ex.step))

    top = etree.SubElement(root, qname("ssd", "Annotations"))
    a = etree.SubElement(top, qname("ssc", "Annotation"), type=CKC_ANNOTATION)
    sc = etree.SubElement(a, qname("ckc", "Scenario"), name=scenario.name, step=xml_real(ex.step),
                          algorithm=ex.algorithm, outputInterval=xml_real(ex.output_interval),
                          realtime=_bool(ex.realtime), logLevel=ex.log_level)
    if scenario.description:
        sc.set("description", scenario.description)
    rec = etree.SubElement(sc, qname("ckc", "Record"))
    for inst, var in scenario.record:
        etree.SubElement(rec, qname("ckc", "Variable"), name=f"{inst}.{var}")
    m = scenario.metrics
    met = etree.SubElement(sc, qname("ckc", "Metrics"), settlingTime=xml_real(m.settling_time))
    for role in ("path", "controller", "plant"):
        if getattr(m, role) is not None:
            met.set(role, getattr(m, role))
    etree.SubElement(sc, qname("ckc", "Guard"), maxTrackingError=xml_real(scenario.guard.max_tracking_error))
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def export_ssp(scenario, out: Union[str, Path]) -> Path:
    """Write a validated scenario as an SSP 1.0 archive at out; returns the path.

    The archive is validated against the SSP schema before it replaces out (RunError if not).
    """
    out = Path(out)
    names = _fmu_file_names(scenario.components)
    ssd = system_structure(scenario, names)
    out.parent.mkdir(parents=True, exist_ok=True)
    invalid = "the exported SSP does not validate against the SSP 1.0 schema"
    with validated_replace(out, validate_ssp, invalid) as partial:
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr(SSD_NAME, ssd)
            for path, name in names.items():
                z.write(path, f"resources/{name}")
            for c in scenario.components:
                if c.parameters:
                    z.writestr(f"resources/{c.name}.ssv", _ssv(c.name, c.parameters, c.variables))
    return out
