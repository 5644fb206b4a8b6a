"""FMI 3.0 builds with pythonfmu3, from the same interface tables and adapters as FMI 2.0.

What differs from the FMI 2.0 build (:mod:`.v2`):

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

FMI 3 FMUs of a model live in ``<build dir>/fmi3/<Model>.fmu`` (the model identifier is the
model name in both versions), checked by the same stamp and hash as the FMI 2.0 builds. The
model-exchange tables (:data:`MODEL_EXCHANGE`) exist only as FMI 3 builds. pythonfmu3 is an
optional dependency (``pip install 'ckc-fmu[fmi3]'``).
"""
from __future__ import annotations

import importlib
import sys
from pathlib import Path

from ...core.errors import RunError
from ...core.fmitypes import fmi3_element
from ...core.interfaces import DERIVATIVES, MODEL_EXCHANGE, REGISTRY, Interface
from ..archive import xml_value
from .builder import SHARED_MODULES, Builder, native_step
from .description import default_experiment, described_root, unit_definitions
from .inputs import installed_package
from .staging import CORE_PREFIX, Staged

LIBRARY = "pythonfmu3"
GLUE3 = "fmu_glue3.py"
#: the sub-folder of a build folder that holds the FMI 3 builds
SUBDIR = "fmi3"
INSTALL_HINT = "FMI 3.0 needs pythonfmu3: pip install 'ckc-fmu[fmi3]' (or pip install pythonfmu3)"
#: the modules of this build (paths in the package folder): inputs of every FMI 3.0 FMU
MODULES = (*SHARED_MODULES, "export/build/v3.py")


def interfaces() -> dict[str, Interface]:
    """Every table with an FMI 3 build: the co-simulation ones and the model-exchange ones."""
    return {**REGISTRY, **MODEL_EXCHANGE}


# ------------------------------------------------------------------------------------------
# the library's build

def _entry_script(interface: Interface, adapter: Path, short: str) -> str:
    me = interface.model_name in MODEL_EXCHANGE
    base = "Fmi3SlaveBase" if me else "Fmi3Slave"
    return (f'"""pythonfmu3 entry of the {interface.model_name} FMU (FMI 3.0 '
            f'{"model exchange" if me else "co-simulation"}), written by ckc-fmu build {short}."""\n'
            f"from pythonfmu3 import {base}\n\n"
            f"from {adapter.stem} import {interface.model_name} as _Adapter\n\n\n"
            f"class {interface.model_name}(_Adapter, {base}):\n"
            f'    """The adapter of {interface.script} as pythonfmu3 finds it."""\n')


def run_pythonfmu3(staged: Staged, tmp: Path, interface: Interface) -> tuple[Path, str]:
    """pythonfmu3's build of the staged adapter through its entry script (written beside it);
    (raw FMU, entry module). Built with the installed pythonfmu3 and fresh imports of the
    staged modules, whatever FMUs (their embedded pythonfmu3) this process loaded before."""
    adapter = staged.script
    entry = adapter.parent / f"{adapter.stem}_fmi3.py"
    entry.write_text(_entry_script(interface, adapter, staged.package[len(CORE_PREFIX):]))
    staged_name = adapter.stem  # <script>_<hash>: the adapter and the entry

    def ours(name: str) -> bool:
        return name.split(".")[0] == LIBRARY or name.startswith(CORE_PREFIX) or name.startswith(staged_name)

    saved_path = list(sys.path)
    for name in [k for k in sys.modules if ours(k)]:
        del sys.modules[name]
    sys.path[:0] = [str(entry.parent), str(installed_package(LIBRARY).parent)]  # the entry imports the adapter
    try:
        from pythonfmu3 import FmuBuilder

        raw = FmuBuilder.build_FMU(entry, dest=tmp / "out", project_files=[staged.package_dir, adapter])
    finally:
        sys.path[:] = saved_path
        for name in [k for k in sys.modules if ours(k)]:
            del sys.modules[name]
        importlib.invalidate_caches()
    return raw, entry.stem


# ------------------------------------------------------------------------------------------
# model description

def complete_model_description(xml: bytes, interface: Interface) -> bytes:
    """The pythonfmu3 ``modelDescription.xml`` completed from the interface table (FMI 3.0)."""
    from lxml import etree

    root = described_root(xml, interface)
    kind = _set_capabilities(root, interface)
    mv = root.find("ModelVariables")
    index = _complete_variables(mv, interface)
    kind.addnext(unit_definitions(interface, extra=("s",)))  # "s": time
    mv.addprevious(default_experiment(interface))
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


# ------------------------------------------------------------------------------------------
# the builder

#: the native-host shim step of the FMI 3.0 builds (:mod:`ckc_fmu.export.nativehost`)
NATIVE = native_step("FMI3")

BUILDER = Builder(
    fmi=3, version="3.0", library=LIBRARY, install_hint=INSTALL_HINT, glue=GLUE3, subdir=SUBDIR,
    modules=MODULES, tables=interfaces, run_library=run_pythonfmu3, complete=complete_model_description,
    steps=(NATIVE,), importable=True, label="FMI 3.0")
