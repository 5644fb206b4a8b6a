"""The parts of a model description every FMI version's completion writes alike from the table.

The FMI libraries write no units, no model structure worth keeping and no default experiment;
each version's builder (:mod:`.v2`, :mod:`.v3`) completes its library's ``modelDescription.xml``
from the interface table, starting from :func:`described_root` and using
:func:`unit_definitions` and :func:`default_experiment`.
"""
from __future__ import annotations

from typing import Iterable

from ... import __version__
from ...core.interfaces import UNITS, Interface


def described_root(xml: bytes, interface: Interface):
    """The parsed model description with the table's description, version, author and
    generation tool, and without the library's UnitDefinitions, TypeDefinitions and
    DefaultExperiment (rewritten from the table)."""
    from lxml import etree

    root = etree.fromstring(xml, etree.XMLParser(remove_blank_text=True))
    root.set("description", interface.description)
    root.set("version", interface.version)
    root.set("author", "ckc-fmu")
    root.set("generationTool", f"{root.get('generationTool')} + ckc-fmu {__version__} build")
    for tag in ("UnitDefinitions", "TypeDefinitions", "DefaultExperiment"):
        for old in root.findall(tag):
            root.remove(old)
    return root


def unit_definitions(interface: Interface, extra: Iterable[str] = ()):
    """``UnitDefinitions`` with the SI base units of every unit of the table (and ``extra``), sorted."""
    from lxml import etree

    units = etree.Element("UnitDefinitions")
    for u in sorted({v.unit for v in interface.variables if v.unit is not None} | set(extra)):
        el = etree.SubElement(units, "Unit", name=u)
        etree.SubElement(el, "BaseUnit", **{k: str(e) for k, e in UNITS[u].items()})
    return units


def default_experiment(interface: Interface):
    """``DefaultExperiment`` with the table's start, stop and step [s]."""
    from lxml import etree

    start, stop, step = interface.default_experiment
    return etree.Element("DefaultExperiment", startTime=repr(float(start)), stopTime=repr(float(stop)),
                         stepSize=repr(float(step)))
