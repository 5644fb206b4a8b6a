"""SSP import: an archive read back into a scenario that this project's master runs.

:func:`load_ssp` reads archives from other SSP tools too, within what the master runs: one
system of FMU components, connections between component connectors without
transformations, parameter bindings given inline or as ``.ssv`` files (also at the system
level with hierarchical ``instance.parameter`` names). Anything else is an
:class:`~ckc_fmu.core.errors.InputError` naming the archive and the element. Parameter names an
FMU does not have are ignored with an :class:`~.schema.SspWarning`, as SSP 1.0 prescribes.
"""
from __future__ import annotations

import dataclasses
import hashlib
import os
import shutil
import tempfile
import warnings
import zipfile
from pathlib import Path
from typing import Optional, Union

from ...core.errors import InputError
from ...core.roles import ROLES
from ..archive import member_path
from .schema import CKC_ANNOTATION, FMU_MIME, NS, OSP_ANNOTATION, SSD_NAME, SspWarning, qname, validate_ssp


def extract(path: Union[str, Path], cache: Optional[Path] = None) -> Path:
    """Unpack an SSP archive into a cache folder keyed by its content hash; returns the folder.

    The cache (default ``<tmp>/ckc_fmu_ssp``) keeps the KEEP_EXTRACTED most recently used
    archives. Members that would land outside the folder (absolute paths, '..') are refused.
    """
    path = Path(path)
    digest = hashlib.sha256(path.read_bytes()).hexdigest()[:20]
    root = Path(cache) if cache else Path(tempfile.gettempdir()) / "ckc_fmu_ssp"
    dest = root / digest
    if (dest / SSD_NAME).is_file():
        os.utime(dest)  # most recently used
        return dest
    root.mkdir(parents=True, exist_ok=True)
    _prune(root, keep=KEEP_EXTRACTED - 1)
    tmp = Path(tempfile.mkdtemp(prefix=f".{digest}.", dir=root))
    try:
        with zipfile.ZipFile(path) as z:
            for member in z.namelist():
                if member_path(tmp, member) is None:
                    raise InputError(f"{path}: archive member {member!r} points outside the archive")
            z.extractall(tmp)
        try:
            os.replace(tmp, dest)
        except OSError:  # extracted concurrently by another process: use theirs
            shutil.rmtree(tmp, ignore_errors=True)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return dest


#: how many unpacked archives the cache keeps (least recently used ones are removed)
KEEP_EXTRACTED = 16


def _prune(root: Path, keep: int) -> None:
    entries = sorted((p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")),
                     key=lambda p: p.stat().st_mtime, reverse=True)
    for old in entries[keep:]:
        shutil.rmtree(old, ignore_errors=True)


def _parse_xml(data: bytes, where: str):
    from lxml import etree

    try:
        return etree.fromstring(data)
    except etree.XMLSyntaxError as exc:
        raise InputError(f"{where}: not well-formed XML: {exc}") from None


def _parameter_values(pset, where: str) -> list[tuple[str, object]]:
    """(name, value) of an ssv:ParameterSet element, values typed from the SSV element."""
    out = []
    for p in pset.findall("ssv:Parameters/ssv:Parameter", NS):
        name = p.get("name")
        el = next((p.find(f"ssv:{t}", NS) for t in ("Real", "Integer", "Boolean", "String", "Enumeration")
                   if p.find(f"ssv:{t}", NS) is not None), None)
        if el is None:
            raise InputError(f"{where}: parameter {name!r} has no Real, Integer, Boolean, String or "
                             f"Enumeration value")
        tag = el.tag.split("}")[1]
        text = el.get("value")
        try:
            if tag == "Real":
                value: object = float(text.replace("INF", "inf"))
            elif tag == "Integer":
                value = int(text)
            elif tag == "Boolean":
                if text not in ("true", "false", "1", "0"):
                    raise ValueError(text)
                value = text in ("true", "1")
            elif tag == "String":
                value = text
            else:
                raise InputError(f"{where}: parameter {name!r}: Enumeration values (by name) are not "
                                 f"supported by the master; give the integer value")
        except (TypeError, ValueError):
            raise InputError(f"{where}: parameter {name!r}: {text!r} is not a valid {tag} value") from None
        out.append((name, value))
    return out


def _bindings(element, archive: Path, folder: Path, where: str) -> list[tuple[str, object]]:
    """Parameter values of an element's ParameterBindings, in order, names with the binding's prefix."""
    out: list[tuple[str, object]] = []
    for b in element.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
        btype = b.get("type", "application/x-ssp-parameter-set")
        if btype != "application/x-ssp-parameter-set":
            raise InputError(f"{archive}: {where}: parameter binding of type {btype!r}; expected "
                             f"application/x-ssp-parameter-set")
        if b.find("ssd:ParameterMapping", NS) is not None:
            raise InputError(f"{archive}: {where}: parameter mappings are not supported by the master")
        if b.get("sourceBase", "SSD") != "SSD":
            raise InputError(f"{archive}: {where}: parameter sources inside a component are not supported")
        prefix = b.get("prefix", "")
        src = b.get("source")
        if src is not None:
            file = member_path(folder, src)
            if file is None or not file.is_file():
                raise InputError(f"{archive}: {where}: parameter set {src!r} is not in the archive")
            pset = _parse_xml(file.read_bytes(), f"{archive}: {src}")
            if pset.tag != qname("ssv", "ParameterSet"):
                raise InputError(f"{archive}: {src}: the root element is not ssv:ParameterSet")
            sets = [(pset, src)]
        else:
            sets = [(s, where) for s in b.findall("ssd:ParameterValues/ssv:ParameterSet", NS)]
        for pset, w in sets:
            out += [(prefix + n, v) for n, v in _parameter_values(pset, f"{archive}: {w}")]
    return out


def read_scenario_data(path: Union[str, Path], validate: bool = True, describe=None):
    """An SSP archive as a :class:`~ckc_fmu.cosim.scenario.ScenarioSpec` (FMU paths in the
    extraction folder), for :func:`~ckc_fmu.cosim.scenario.build_scenario`. Settings the
    archive does not carry take the scenario format's defaults. ``describe`` (default
    :func:`~ckc_fmu.cosim.scenario.describe_fmu`) reads the FMUs' variables, which decide the
    parameters that apply."""
    from ...cosim.scenario import ScenarioSpec, describe_fmu

    archive = Path(path)
    folder, root, system = _open_system(archive, validate)
    where = f"ssd:System {system.get('name')!r}"
    found = _components(archive, folder, system)
    for full, value in _bindings(system, archive, folder, where):  # hierarchical 'instance.parameter'
        inst, _, pname = full.partition(".")
        if inst not in found or not pname:
            warnings.warn(f"{archive}: system parameter {full!r} names no component parameter; ignored",
                          SspWarning, stacklevel=3)
            continue
        found[inst][1].append((pname, value))
    connections = _connections(archive, system)
    components = _component_specs(archive, found, connections, describe or describe_fmu)
    spec = ScenarioSpec(root.get("name") or archive.stem, archive, system.get("description") or "",
                        _default_experiment(root, archive), components, connections)
    sc = root.find(f"ssd:Annotations/ssc:Annotation[@type='{CKC_ANNOTATION}']/ckc:Scenario", NS)
    return spec if sc is None else _with_annotation(spec, sc, archive)


def _open_system(archive: Path, validate: bool):
    """(extraction folder, SSD root, its one ssd:System) after the checks of what the master runs."""
    if not archive.is_file():
        raise InputError(f"{archive}: SSP archive not found")
    if not zipfile.is_zipfile(archive):
        raise InputError(f"{archive}: not an SSP archive (not a zip file)")
    if validate:
        problems = validate_ssp(archive)
        if problems:
            raise InputError(f"{archive}: does not validate against the SSP 1.0 schema: " + "; ".join(problems[:5]))
    folder = extract(archive)
    root = _parse_xml((folder / SSD_NAME).read_bytes(), f"{archive}: {SSD_NAME}")
    system = root.find("ssd:System", NS)
    where = f"ssd:System {system.get('name')!r}"
    if system.find("ssd:Connectors/ssd:Connector", NS) is not None:
        warnings.warn(f"{archive}: the system's own connectors are ignored (the master runs a closed system)",
                      SspWarning, stacklevel=4)
    if system.find("ssd:Elements/ssd:System", NS) is not None:
        raise InputError(f"{archive}: {where}: nested systems are not supported; expected FMU components only")
    if system.find("ssd:Elements/ssd:SignalDictionaryReference", NS) is not None:
        raise InputError(f"{archive}: {where}: signal dictionaries are not supported")
    return folder, root, system


def _components(archive: Path, folder: Path, system) -> dict[str, tuple[Path, list]]:
    """name -> (FMU path, [(parameter, value), ...] of its own bindings), in document order."""
    found: dict[str, tuple[Path, list]] = {}
    for comp in system.findall("ssd:Elements/ssd:Component", NS):
        name = comp.get("name")
        cwhere = f"ssd:Component {name!r}"
        ctype = comp.get("type", FMU_MIME)
        if ctype != FMU_MIME:
            raise InputError(f"{archive}: {cwhere}: component type {ctype!r}; expected {FMU_MIME} (an FMU)")
        if comp.get("implementation", "any") == "ModelExchange":
            raise InputError(f"{archive}: {cwhere}: implementation ModelExchange; the master runs co-simulation")
        src = comp.get("source")
        fmu = member_path(folder, src) if src else None
        if fmu is None or not fmu.is_file():
            raise InputError(f"{archive}: {cwhere}: source {src!r} is not a file in the archive")
        if name in found:
            raise InputError(f"{archive}: {cwhere}: two components with this name")
        found[name] = (fmu, _bindings(comp, archive, folder, cwhere))
    return found


def _connections(archive: Path, system) -> tuple:
    """The system's connections (each input fed once, no transformations)."""
    from ...cosim.scenario import Connection

    out: dict[tuple[str, str], Connection] = {}
    for c in system.findall("ssd:Connections/ssd:Connection", NS):
        se, sc, ee, ec = (c.get(k) for k in ("startElement", "startConnector", "endElement", "endConnector"))
        text = f"ssd:Connection {se}.{sc} -> {ee}.{ec}"
        if se is None or ee is None:
            raise InputError(f"{archive}: {text}: connections to the system boundary are not supported")
        if c.find("ssc:LinearTransformation", NS) is not None or len(c.findall("ssc:*", NS)):
            raise InputError(f"{archive}: {text}: connection transformations are not supported by the master")
        if (ee, ec) in out:
            raise InputError(f"{archive}: {text}: input {ee}.{ec} is connected twice")
        out[(ee, ec)] = Connection((se, sc), (ee, ec))
    return tuple(out.values())


def _component_specs(archive: Path, found: dict, connections, describe) -> tuple:
    """ComponentSpecs with the parameters that apply: names the FMU lacks are ignored with an
    SspWarning (as SSP 1.0 says), and a connected input takes its value from the connection."""
    from ...cosim.scenario import ComponentSpec

    fed = {c.target for c in connections}
    specs = []
    for name, (fmu, params) in found.items():
        variables = describe(fmu).variables
        kept = []
        for pname, value in params:
            if pname not in variables:
                warnings.warn(f"{archive}: component {name!r} has no variable {pname!r}; its parameter "
                              f"value is ignored", SspWarning, stacklevel=4)
            elif (name, pname) not in fed:
                kept.append((pname, value))
        specs.append(ComponentSpec(name, fmu, tuple(kept)))
    return tuple(specs)


def _default_experiment(root, archive: Path):
    """The Experiment of ssd:DefaultExperiment (start, stop; the step from libcosim's
    annotation), the scenario format's defaults for the rest."""
    from ...cosim.scenario import Experiment

    ex = Experiment()
    de = root.find("ssd:DefaultExperiment", NS)
    if de is None:
        return ex
    fixed = de.find(f"ssd:Annotations/ssc:Annotation[@type='{OSP_ANNOTATION}']/osp:Algorithm/"
                    f"osp:FixedStepAlgorithm", NS)
    step = fixed.get("baseStepSize") if fixed is not None else None
    where = f"{archive}: ssd:DefaultExperiment"
    return dataclasses.replace(ex, start=_float(de.get("startTime"), ex.start, f"{where} startTime"),
                               stop=_float(de.get("stopTime"), ex.stop, f"{where} stopTime"),
                               step=_float(step or None, ex.step, f"{where} baseStepSize"))


def _with_annotation(spec, sc, archive: Path):
    """The spec with this project's annotation (ckc:Scenario) applied: step, algorithm, output
    interval, realtime, log level, name, description, record, metrics roles, guard [m]."""
    from ...cosim.scenario import Guard, RolesSpec, split_ref

    ex, where = spec.experiment, f"{archive}: ckc:Scenario"
    ex = dataclasses.replace(ex, step=_float(sc.get("step"), ex.step, f"{where} step"),
                             algorithm=sc.get("algorithm", ex.algorithm),
                             output_interval=_float(sc.get("outputInterval"), ex.output_interval,
                                                    f"{where} outputInterval"),
                             realtime=sc.get("realtime", "false") == "true",
                             log_level=sc.get("logLevel", ex.log_level))
    record = []
    for v in sc.findall("ckc:Record/ckc:Variable", NS):
        ref = split_ref(v.get("name"))
        if ref is None:
            raise InputError(f"{where}: ckc:Record: {v.get('name')!r} is not 'instance.variable'")
        record.append(ref)
    met, gd = sc.find("ckc:Metrics", NS), sc.find("ckc:Guard", NS)
    roles = spec.roles if met is None else RolesSpec(
        tuple((r, met.get(r)) for r in ROLES),  # a role without an attribute: no instance plays it
        _float(met.get("settlingTime"), spec.roles.settling_time, f"{where} settlingTime"))
    guard = spec.guard if gd is None else Guard(
        _float(gd.get("maxTrackingError"), Guard().max_tracking_error, f"{where} maxTrackingError"))
    return dataclasses.replace(spec, name=sc.get("name") or spec.name,
                               description=sc.get("description", spec.description), experiment=ex,
                               record=tuple(record) or None, roles=roles, guard=guard)


def _float(text: Optional[str], default: float, where: str) -> float:
    """An xs:double attribute's value (default when absent); InputError naming ``where`` otherwise."""
    if text is None:
        return default
    try:
        return float(text)  # xs:double's INF, -INF, NaN read as Python spells them
    except ValueError:
        raise InputError(f"{where}: {text!r} is not a number") from None


def load_ssp(path: Union[str, Path], overrides=None, describe=None):
    """A validated :class:`~ckc_fmu.cosim.scenario.Scenario` from an SSP archive (InputError
    otherwise), built by the same constructor as a scenario file, with the command line's
    overrides."""
    from ...cosim.scenario import Overrides, build_scenario, describe_fmu

    describe = describe or describe_fmu
    return build_scenario(read_scenario_data(path, describe=describe), overrides or Overrides(), describe)
