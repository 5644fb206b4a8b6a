"""The SSP 1.0 vocabulary both directions share: XML namespaces, the archive's member and
annotation names, the parameter-set name, :class:`SspWarning`, the schema check of an
archive (:func:`validate_ssp`, against the schema files fmpy ships) and :func:`is_ssp`.
"""
from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Union

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "ckc": "urn:ckc-fmu:ssp:scenario:1",
}
SSD_NAME = "SystemStructure.ssd"
FMU_MIME = "application/x-fmu-sharedlibrary"
OSP_ANNOTATION = "com.opensimulationplatform"
CKC_ANNOTATION = "org.ckc-fmu.scenario"
#: the name of every component's parameter set: one name selects all of the scenario's values
PARAMETER_SET = "scenario"


class SspWarning(UserWarning):
    """Something in an SSP archive that the master ignores (e.g. a parameter the FMU lacks)."""


def qname(prefix: str, tag: str) -> str:
    """The Clark name ``{namespace}tag`` of a tag in the namespace of ``prefix`` (a key of :data:`NS`)."""
    return f"{{{NS[prefix]}}}{tag}"


# ---------------------------------------------------------------------------------------------
# schema validation

def _schema(name: str):
    from lxml import etree
    import fmpy.ssp

    path = Path(fmpy.ssp.__file__).parent / "schema" / name
    return etree.XMLSchema(etree.parse(str(path)))


def validate_ssp(path: Union[str, Path]) -> list[str]:
    """Schema problems of an SSP archive: SystemStructure.ssd against SSP 1.0's
    SystemStructureDescription.xsd and every .ssv it contains against
    SystemStructureParameterValues.xsd (the schema files fmpy ships). Empty when valid."""
    from lxml import etree

    problems: list[str] = []
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
        if SSD_NAME not in names:
            return [f"no {SSD_NAME} in the archive"]
        checks = [(SSD_NAME, "SystemStructureDescription.xsd")]
        checks += [(n, "SystemStructureParameterValues.xsd") for n in names if n.endswith(".ssv")]
        for member, xsd in checks:
            schema = _schema(xsd)
            try:
                doc = etree.fromstring(z.read(member))
            except etree.XMLSyntaxError as exc:
                problems.append(f"{member}: not well-formed XML: {exc}")
                continue
            if not schema.validate(doc):
                problems += [f"{member} line {e.line}: {e.message}" for e in schema.error_log]
    return problems


def is_ssp(path: Union[str, Path]) -> bool:
    """Whether a run argument names an SSP archive (by its .ssp suffix)."""
    return str(path).lower().endswith(".ssp")
