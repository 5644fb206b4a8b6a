"""FMI 3.0 builds of the same FMUs, with pythonfmu3, from the same interface tables and adapters.

What differs from the FMI 2 build (:mod:`ckc_fmu.export.fmubuild`, whose staging this reuses):

1. **The glue.** The vendored package's ``fmu_glue.py`` is ``fmus/fmu_glue3.py`` (a
   pythonfmu3 ``Fmi3SlaveBase``), so each adapter script is staged unchanged except for the
   import rewrite; the version-neutral logic (``fmus/fmu_table.py``) is shared.
2. **An entry script.** pythonfmu3 (builder and C++ runtime alike) finds the FMU's class by a
   regular expression over the script: a class whose bases name ``Fmi3Slave`` or
   ``Fmi3SlaveBase``. The build writes ``<script>_<hash>_fmi3.py`` with one such class
   deriving from the adapter and pythonfmu3's co-simulation (``Fmi3Slave``) or model-exchange
   (``ModelExchange``) class.
3. **The model description** is completed from the table in FMI 3.0 terms
   (:func:`complete_model_description`): ``Float64``/``Int32``/``Boolean``/``String``
   elements with ``unit``, ``start``, ``initial``, descriptions; ``UnitDefinitions``;
   ``DefaultExperiment``; ``ModelStructure`` with ``Output`` (dependencies),
   ``ContinuousStateDerivative`` and ``InitialUnknown``; ``derivative`` on the model-exchange
   derivatives; the capability flags from the table.
4. **The inputs** (:func:`build_inputs`): the FMI 3 glue, this module, pythonfmu3's files and
   the FMI 3 shim instead of their FMI 2 counterparts; kept up to date by the same stamp
   (``fmi3/.<Model>.fmu.stamp.json``) and hash as the FMI 2 builds (:mod:`.buildinputs`).

FMI 3 FMUs of a model live in ``<build dir>/fmi3/<Model>.fmu`` (the model identifier is the
model name in both versions). The model-exchange tables (:data:`MODEL_EXCHANGE`) exist only
as FMI 3 builds. pythonfmu3 is an optional dependency (``pip install 'ckc-fmu[fmi3]'``).
"""
from __future__ import annotations

import importlib
import sys
import tempfile
from pathlib import Path
from typing import Iterable, Optional

from .. import __version__
from ..core.errors import InputError, RunError
from ..core.fmitypes import fmi3_element
from ..core.interfaces import DERIVATIVES, MODEL_EXCHANGE, REGISTRY, UNITS, Interface
from . import buildinputs, fmubuild
from .archive import validated_replace, xml_value

GLUE3 = "fmu_glue3.py"
#: the sub-folder of a build folder that holds the FMI 3 builds
SUBDIR = "fmi3"
INSTALL_HINT = "FMI 3.0 needs pythonfmu3: pip install 'ckc-fmu[fmi3]' (or pip install pythonfmu3)"
_ALLOWED = frozenset(fmubuild.ALLOWED_IMPORTS - {"pythonfmu"} | {"pythonfmu3"})


def require_pythonfmu3() -> str:
    """The installed pythonfmu3's version; InputError with the one-line install hint when it is
    missing. Not ``import pythonfmu3``: once an FMI 3 FMU has been loaded in this process, that
    name is the copy embedded in the FMU's resources, without the binaries a build needs."""
    import importlib.metadata

    try:
        version = importlib.metadata.version("pythonfmu3")
        importlib.import_module("pythonfmu3")  # installed and importable
    except ImportError:  # PackageNotFoundError is an ImportError
        raise InputError(INSTALL_HINT) from None
    return version


def interfaces() -> dict[str, Interface]:
    """Every table with an FMI 3 build: the co-simulation ones and the model-exchange ones."""
    return {**REGISTRY, **MODEL_EXCHANGE}


def build_dir(out_dir: Optional[Path] = None) -> Path:
    """The folder of the FMI 3 builds in build folder ``out_dir`` (default: the default one)."""
    return Path(out_dir or fmubuild.default_build_dir()) / SUBDIR


#: this module beside the FMI 2 builder and its helpers: inputs of every FMI 3.0 build
BUILDER_FILES = (*fmubuild.BUILDER_FILES, "export/fmi3build.py")


def build_inputs(interface: Interface) -> buildinputs.BuildInputs:
    """Everything the FMI 3.0 FMU of ``interface`` is made from, the one list its hash and its
    stamp derive from: the vendored sources with the FMI 3 glue, this module and the FMI 2
    builder whose staging and checks it uses, the FMI 3 shim step's files and values, the
    files of pythonfmu3 that go into the FMU, the table and the ckc-fmu version."""
    from .nativehost import FMI3, shim_inputs

    shim_files, shim_values = shim_inputs(FMI3)

    def files():
        yield from ((tree, path) for tree, path, _dest in fmubuild.vendored_sources(interface, GLUE3))
        yield from ((fmubuild.PACKAGE, path) for path in (*BUILDER_FILES, *shim_files))
        yield from (("pythonfmu3", path) for path in fmubuild.library_files("pythonfmu3"))

    roots = {**fmubuild.source_trees(), "pythonfmu3": fmubuild.installed_package("pythonfmu3")}
    return buildinputs.BuildInputs(roots, {"table": repr(interface), "ckc_fmu": __version__, **shim_values},
                                   files)


def build_hash(interface: Interface) -> str:
    """sha256 over everything that determines the FMI 3 FMU's contents (:func:`build_inputs`)."""
    require_pythonfmu3()
    return buildinputs.digest(build_inputs(interface))


def is_up_to_date(interface: Interface, target: Path) -> bool:
    """Whether the FMI 3 FMU at ``target`` is the build of the current inputs (its stamp, else
    its hash; :mod:`ckc_fmu.export.buildinputs`)."""
    require_pythonfmu3()
    return buildinputs.is_up_to_date(build_inputs(interface), Path(target), fmubuild.recorded_hash)


def _entry_script(interface: Interface, adapter: Path, short: str) -> str:
    me = interface.model_name in MODEL_EXCHANGE
    base = "Fmi3SlaveBase" if me else "Fmi3Slave"
    return (f'"""pythonfmu3 entry of the {interface.model_name} FMU (FMI 3.0 '
            f'{"model exchange" if me else "co-simulation"}), written by ckc-fmu build {short}."""\n'
            f"from pythonfmu3 import {base}\n\n"
            f"from {adapter.stem} import {interface.model_name} as _Adapter\n\n\n"
            f"class {interface.model_name}(_Adapter, {base}):\n"
            f'    """The adapter of {interface.script} as pythonfmu3 finds it."""\n')


def _run_pythonfmu3(entry: Path, project: list[Path], dest: Path) -> Path:
    """pythonfmu3's build of the staged entry, with the installed pythonfmu3 and fresh imports of
    the staged modules whatever FMUs (their embedded pythonfmu3) this process loaded before."""
    staged = entry.stem.rsplit("_", 1)[0]  # <script>_<hash>: the adapter and the entry

    def ours(name: str) -> bool:
        return name.split(".")[0] == "pythonfmu3" or name.startswith(fmubuild.CORE_PREFIX) \
            or name.startswith(staged)

    saved_path = list(sys.path)
    for name in [k for k in sys.modules if ours(k)]:
        del sys.modules[name]
    sys.path[:0] = [str(entry.parent), str(fmubuild.installed_package("pythonfmu3").parent)]  # the entry imports the adapter
    try:
        from pythonfmu3 import FmuBuilder

        return FmuBuilder.build_FMU(entry, dest=dest, project_files=project)
    finally:
        sys.path[:] = saved_path
        for name in [k for k in sys.modules if ours(k)]:
            del sys.modules[name]
        importlib.invalidate_caches()


def build_one(interface: Interface, out_dir: Optional[Path] = None, force: bool = False) -> tuple[Path, bool]:
    """Build the FMI 3 FMU of ``interface`` into ``build_dir(out_dir)``; (path, built), built False
    when it was up to date."""
    version = require_pythonfmu3()
    folder = build_dir(out_dir)
    target = folder / f"{interface.model_name}.fmu"
    inputs = build_inputs(interface)
    if not force and buildinputs.is_up_to_date(inputs, target, fmubuild.recorded_hash):
        return target, False
    snap = buildinputs.snapshot(inputs)  # before the sources are read
    digest = buildinputs.digest(inputs)
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="ckc_fmu_build3_") as tmp:
        stage = Path(tmp) / "stage"
        stage.mkdir()
        adapter, pkg_dir, package = fmubuild._stage(interface, digest, stage, glue=GLUE3, allowed=_ALLOWED)
        entry = stage / f"{adapter.stem}_fmi3.py"
        entry.write_text(_entry_script(interface, adapter, digest[:12]))
        raw = _run_pythonfmu3(entry, [pkg_dir, adapter], Path(tmp) / "out")
        info = {"model": interface.model_name, "fmi": "3.0", "hash": digest, "core_package": package,
                "script_module": entry.stem, "pythonfmu3": version, "ckc_fmu": __version__}
        with validated_replace(target, lambda f: fmubuild.validate_fmu(f, interface),
                               f"{interface.model_name} (FMI 3.0): the built FMU is not valid") as partial:
            fmubuild.write_completed(raw, partial, lambda xml: complete_model_description(xml, interface), info)
            _native(partial)
    buildinputs.write_stamp(inputs, target, digest, snap)
    return target, True


def _native(fmu: Path) -> None:
    """The native-host shim step of the FMI 3 builds (nativehost.make_native_loadable3)."""
    from .nativehost import make_native_loadable3

    make_native_loadable3(fmu)  # loads in non-Python FMI hosts too (warns when it cannot)


def build_all(out_dir: Optional[Path] = None, force: bool = False,
              names: Optional[Iterable[str]] = None) -> dict[str, Path]:
    """Build the FMI 3 FMUs (every co-simulation and model-exchange table, or ``names``)."""
    known = interfaces()
    selected = list(known) if names is None else list(names)
    unknown = [n for n in selected if n not in known]
    if unknown:
        raise InputError(f"unknown FMU(s) {', '.join(unknown)}; known: {', '.join(known)}")
    return {n: build_one(known[n], out_dir, force)[0] for n in selected}


# ------------------------------------------------------------------------------------------
# model description

def complete_model_description(xml: bytes, interface: Interface) -> bytes:
    """The pythonfmu3 ``modelDescription.xml`` completed from the interface table (FMI 3.0)."""
    from lxml import etree

    root = fmubuild.described_root(xml, interface)
    kind = _set_capabilities(root, interface)
    mv = root.find("ModelVariables")
    index = _complete_variables(mv, interface)
    kind.addnext(_unit_definitions(interface))
    start, stop, step = interface.default_experiment
    mv.addprevious(etree.Element("DefaultExperiment", startTime=repr(float(start)), stopTime=repr(float(stop)),
                                 stepSize=repr(float(step))))
    _model_structure(root.find("ModelStructure"), interface, index)
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def _set_capabilities(root, interface: Interface):
    """The CoSimulation or ModelExchange element with the table's capability flags."""
    tag = "ModelExchange" if interface.model_name in MODEL_EXCHANGE else "CoSimulation"
    kind = root.find(tag)
    if kind is None:
        raise RunError(f"{interface.model_name}: pythonfmu3 wrote no {tag} element")
    state = "true" if interface.can_get_and_set_state else "false"
    kind.set("canGetAndSetFMUState", state)
    kind.set("canSerializeFMUState", state)
    if tag == "CoSimulation":
        kind.set("canHandleVariableCommunicationStepSize", "true")
    else:
        kind.set("needsCompletedIntegratorStep", "false")
    return kind


def _complete_variables(mv, interface: Interface) -> dict[str, int]:
    """Every variable element completed from its table row (the last one, the independent
    variable ``time``, given its unit); name -> value reference."""
    from lxml import etree

    *elements, independent = list(mv)
    if independent.get("causality") != "independent":
        raise RunError(f"{interface.model_name}: the glue declared no independent variable after the table's")
    independent.set("unit", "s")
    names = [e.get("name") for e in elements]
    if names != list(interface.names):
        raise RunError(f"{interface.model_name}: the FMU registers {names}, the interface table lists "
                       f"{list(interface.names)}")
    index = {e.get("name"): int(e.get("valueReference")) for e in elements}
    derivative_of = dict(DERIVATIVES.get(interface.model_name, ()))
    for e, v in zip(elements, interface.variables):
        if e.tag != fmi3_element(v.type) or e.get("causality") != v.causality:
            raise RunError(f"{interface.model_name}.{v.name}: {e.tag} {e.get('causality')} != table "
                           f"{fmi3_element(v.type)} {v.causality}")
        e.attrib.clear()
        for child in list(e):
            e.remove(child)
        e.set("name", v.name)
        e.set("valueReference", str(index[v.name]))
        e.set("description", v.description)
        e.set("causality", v.causality)
        e.set("variability", v.variability)
        if v.causality != "input":
            e.set("initial", "exact" if v.causality == "parameter" else "calculated")
        if v.unit is not None:
            e.set("unit", v.unit)
        if v.name in derivative_of:
            e.set("derivative", str(index[derivative_of[v.name]]))
        if v.start is not None and v.type == "String":
            etree.SubElement(e, "Start", value=str(v.start))
        elif v.start is not None:
            e.set("start", xml_value(v.type, v.start))
    return index


def _unit_definitions(interface: Interface):
    from lxml import etree

    units = etree.Element("UnitDefinitions")
    for u in sorted({v.unit for v in interface.variables if v.unit is not None} | {"s"}):  # "s": time
        el = etree.SubElement(units, "Unit", name=u)
        etree.SubElement(el, "BaseUnit", **{k: str(e) for k, e in UNITS[u].items()})
    return units


def _model_structure(ms, interface: Interface, index: dict[str, int]) -> None:
    """Output (with dependencies), ContinuousStateDerivative, InitialUnknown from the table. In a
    model-exchange FMU every output may depend on every continuous state as well."""
    from lxml import etree

    for child in list(ms):
        ms.remove(child)
    pairs = DERIVATIVES.get(interface.model_name, ())
    states = [index[s] for _d, s in pairs]
    outputs = interface.of("output")
    for v in outputs:
        deps = sorted({index[d] for d in v.depends} | set(states))
        etree.SubElement(ms, "Output", valueReference=str(index[v.name]),
                         dependencies=" ".join(str(d) for d in deps))
    for der, _state in pairs:
        etree.SubElement(ms, "ContinuousStateDerivative", valueReference=str(index[der]))
    for v in outputs:  # all outputs (derivatives included) are initial="calculated"
        etree.SubElement(ms, "InitialUnknown", valueReference=str(index[v.name]))


def resolve(name: str, where: str) -> Path:
    """The FMI 3 build of registry model ``name`` (built when missing or out of date), for
    :func:`ckc_fmu.export.fmubuild.resolve_model`'s ``fmi=3``."""
    known = interfaces()
    if name not in known:
        raise InputError(f"{where}: unknown FMU model {name!r}; expected a built model name "
                         f"({', '.join(sorted(known))}) or a path ending in .fmu")
    require_pythonfmu3()
    with fmubuild._build_lock(fmubuild.default_build_dir()):
        return build_one(known[name], fmubuild.default_build_dir())[0]
