"""FMI 2.0 builds with pythonfmu: the library's build of the staged tree and the model
description completed from the table.

pythonfmu writes no units, no ``InitialUnknowns`` and no output dependencies;
:func:`complete_model_description` writes ``UnitDefinitions``, ``unit`` on every Real, a
description and an explicit variability on every variable, ``initial``, exact start values
(``NaN`` spelled as the XML schema wants), ``Outputs`` with their direct input dependencies,
``InitialUnknowns``, ``DefaultExperiment`` and the model version. The builds are in the build
folder itself (``<build dir>/<Model>.fmu``), one per co-simulation table of :data:`REGISTRY`.
"""
from __future__ import annotations

import importlib
import sys
from pathlib import Path

from ...core.errors import RunError
from ...core.interfaces import REGISTRY, Interface
from ..archive import xml_value
from .builder import SHARED_MODULES, Builder, native_step
from .description import default_experiment, described_root, unit_definitions
from .inputs import installed_package
from .staging import CORE_PREFIX, Staged

LIBRARY = "pythonfmu"
#: the modules of this build (paths in the package folder): inputs of every FMI 2.0 FMU
MODULES = (*SHARED_MODULES, "export/build/v2.py")


def complete_model_description(xml: bytes, interface: Interface) -> bytes:
    """The pythonfmu ``modelDescription.xml`` completed from the interface table."""
    from lxml import etree

    root = described_root(xml, interface)

    # ModelVariables, in the order pythonfmu registered them (= table order)
    mv = root.find("ModelVariables")
    svs = mv.findall("ScalarVariable")
    names = [sv.get("name") for sv in svs]
    if names != list(interface.names):
        raise RunError(f"{interface.model_name}: the FMU registers {names}, the interface table lists "
                       f"{list(interface.names)}")
    index = {n: i + 1 for i, n in enumerate(names)}
    for sv, v in zip(svs, interface.variables):
        if sv.get("causality") != v.causality:
            raise RunError(f"{interface.model_name}.{v.name}: causality {sv.get('causality')} != table {v.causality}")
        sv.set("description", v.description)
        sv.set("variability", v.variability)
        if v.causality == "parameter":
            sv.set("initial", "exact")
        elif v.causality == "output":
            sv.set("initial", "calculated")
        elif "initial" in sv.attrib:
            del sv.attrib["initial"]
        typ = sv[0]
        if typ.tag != v.type:
            raise RunError(f"{interface.model_name}.{v.name}: type {typ.tag} != table {v.type}")
        typ.attrib.clear()
        if v.unit is not None:
            typ.set("unit", v.unit)
        if v.start is not None:
            typ.set("start", xml_value(v.type, v.start))

    # UnitDefinitions (after CoSimulation) and DefaultExperiment (before ModelVariables)
    root.find("CoSimulation").addnext(unit_definitions(interface))
    mv.addprevious(default_experiment(interface))

    # ModelStructure: Outputs with direct dependencies, InitialUnknowns
    ms = root.find("ModelStructure")
    for child in list(ms):
        ms.remove(child)
    outputs = interface.of("output")
    if outputs:
        out_el = etree.SubElement(ms, "Outputs")
        for v in outputs:
            etree.SubElement(out_el, "Unknown", index=str(index[v.name]),
                             dependencies=" ".join(str(index[d]) for d in v.depends))
        init_el = etree.SubElement(ms, "InitialUnknowns")
        for v in outputs:  # all outputs are initial="calculated"; they may depend on every known
            etree.SubElement(init_el, "Unknown", index=str(index[v.name]))
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def run_pythonfmu(staged: Staged, tmp: Path, interface: Interface) -> tuple[Path, str]:
    """pythonfmu's build of the staged script into ``tmp``; (raw FMU, script module). Built with
    the installed pythonfmu and a fresh import of the staged script, whatever FMUs (their
    embedded pythonfmu, their vendored packages) this process has loaded before."""
    script = staged.script
    saved_path = list(sys.path)

    def staged_or_pythonfmu(name: str) -> bool:
        return name.split(".")[0] == LIBRARY or name.startswith(CORE_PREFIX) or name == script.stem

    embedded = {k: m for k, m in sys.modules.items() if staged_or_pythonfmu(k)}
    for name in embedded:
        del sys.modules[name]
    sys.path.insert(0, str(installed_package(LIBRARY).parent))
    try:
        from pythonfmu import FmuBuilder

        raw = FmuBuilder.build_FMU(script, dest=tmp / f"{interface.model_name}.fmu",
                                   project_files=[staged.package_dir],
                                   canGetAndSetFMUstate=interface.can_get_and_set_state,
                                   canSerializeFMUstate=interface.can_get_and_set_state)
    finally:
        sys.path[:] = saved_path
        for name in [k for k in sys.modules if staged_or_pythonfmu(k)]:
            del sys.modules[name]
        sys.modules.update(embedded)
        importlib.invalidate_caches()
    return raw, script.stem


#: the native-host shim step of the FMI 2.0 builds (:mod:`ckc_fmu.export.nativehost`)
NATIVE = native_step("FMI2")

BUILDER = Builder(
    fmi=2, version="2.0", library=LIBRARY, install_hint="FMI 2.0 needs pythonfmu: pip install pythonfmu",
    glue="fmu_glue.py", subdir="", modules=MODULES, tables=lambda: REGISTRY, run_library=run_pythonfmu,
    complete=complete_model_description, steps=(NATIVE,))
