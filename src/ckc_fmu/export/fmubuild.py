"""Build the FMUs with pythonfmu and complete their model descriptions from the interface tables.

One FMU per entry of :data:`ckc_fmu.core.interfaces.REGISTRY`. For each:

1. **Name and hash the inputs** (:func:`build_inputs`, the one list of them): the adapter
   script, the glue (``fmus/fmu_glue.py``, ``fmus/fmu_table.py``; found by
   :func:`ckc_fmu.bundled.adapters_dir`, package data when installed from a wheel), the
   vendored core modules, this builder and its helpers, the native-host shim step's files and
   values, pythonfmu's files that go into the FMU, the interface table and the ckc-fmu
   version. If the FMU already in the output folder is their build, it is kept: a stamp beside
   it answers with a few stat calls, else the hash recorded in the FMU
   (``resources/ckc_build.json``) does (:mod:`ckc_fmu.export.buildinputs`).
2. **Stage** a self-contained copy: the core modules the adapter needs (the closure of its
   ``core_modules`` under relative imports) and the glue go into a package named
   ``ckc_core_<hash>``; the script is copied as ``<script>_<hash>.py`` with its
   ``ckc_fmu`` / ``fmu_glue`` imports rewritten to that package. Unique names mean an FMU
   never picks up an installed ``ckc_fmu`` (or another build's modules) by accident,
   even though pythonfmu imports every FMU's script into one interpreter by module name.
   A vendored module may import only the standard library, numpy (lazily, by convention)
   and, for the glue, pythonfmu (which pythonfmu embeds in every FMU): the build refuses
   anything else, so FMUs run in an environment with only fmpy and numpy.
3. **Build** with :class:`pythonfmu.FmuBuilder`.
4. **Complete ``modelDescription.xml``** from the table (pythonfmu writes no units, no
   ``InitialUnknowns`` and no output dependencies): ``UnitDefinitions``, ``unit`` on every
   Real, a description and an explicit variability on every variable, ``initial``, exact
   start values (``NaN`` spelled as the XML schema wants), ``Outputs`` with their direct
   input dependencies, ``InitialUnknowns``, ``DefaultExperiment``, the model version.
5. **Validate** with fmpy's validation plus the table checks of :func:`validate_fmu`.
"""
from __future__ import annotations

import ast
import contextlib
import importlib
import json
import os
import re
import sys
import tempfile
import zipfile
from pathlib import Path
from typing import Iterable, Iterator, Optional

from .. import __version__, bundled
from ..core.errors import CkcError, InputError, RunError
from ..core.fmitypes import table_type
from ..core.interfaces import MODEL_EXCHANGE, REGISTRY, UNITS, Interface
from . import buildinputs
from .archive import validated_replace, xml_value

PACKAGE_DIR = bundled.PACKAGE_DIR  # the ckc_fmu package: src/ckc_fmu, or site-packages/ckc_fmu
FMU_SOURCES = bundled.adapters_dir()  # the adapter scripts and fmu_glue.py
GLUE = "fmu_glue.py"
#: the version-neutral half of the glue (TableLogic), vendored beside every version's glue
GLUE_SHARED = "fmu_table.py"
BUILD_INFO = "resources/ckc_build.json"
CORE_PREFIX = "ckc_core_"
#: the environment variable that chooses the default build folder
BUILD_DIR_VARIABLE = "CKC_FMU_BUILD_DIR"

#: top-level modules a vendored module may import besides the standard library
ALLOWED_IMPORTS = {"numpy", "pythonfmu", "__future__"}


def default_build_dir() -> Path:
    """Where FMUs are built unless a folder is given: ``$CKC_FMU_BUILD_DIR`` if set; else in a
    clone ``<repo>/fmus/build`` (git-ignored), and installed from a wheel (the package folder
    is no place for builds) the per-user cache ``${XDG_CACHE_HOME:-~/.cache}/ckc-fmu/<version>/fmus``."""
    chosen = os.environ.get(BUILD_DIR_VARIABLE)
    if chosen:
        return Path(chosen).expanduser()
    if bundled.in_clone():
        return FMU_SOURCES / "build"
    return bundled.user_cache_dir() / __version__ / "fmus"


def fmu_path(name: str, out_dir: Optional[Path] = None) -> Path:
    """Where the FMU of model ``name`` is (or will be) built."""
    if name not in REGISTRY:
        raise InputError(f"unknown FMU {name!r}; known: {', '.join(REGISTRY)}")
    return Path(out_dir or default_build_dir()) / f"{name}.fmu"


# ------------------------------------------------------------------------------------------
# inputs and their hash

def _module_file(name: str) -> Path:
    """File of package module ``name`` (dotted, relative to ckc_fmu; a subpackage is its __init__)."""
    base = PACKAGE_DIR / name.replace(".", "/")
    return base / "__init__.py" if base.is_dir() else base.with_suffix(".py")


def _is_package(name: str) -> bool:
    return (PACKAGE_DIR / name.replace(".", "/")).is_dir()


def _relative_imports(path: Path, package: list[str]) -> list[str]:
    """The modules of the ckc_fmu package that file ``path``, a module of subpackage ``package``
    (its dotted parts; [] at the top), imports relatively: 'from .m import x' names m, and x too
    when x is a module or subpackage."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if not (isinstance(node, ast.ImportFrom) and node.level > 0):
            continue
        if node.level - 1 > len(package):
            raise RunError(f"{path}: relative import beyond the ckc_fmu package")
        target = package[:len(package) - (node.level - 1)] + (node.module.split(".") if node.module else [])
        if node.module:
            out.append(".".join(target))
        for alias in node.names:  # 'from . import x' / 'from .pkg import mod'
            cand = ".".join(target + [alias.name])
            if (PACKAGE_DIR / cand.replace(".", "/")).with_suffix(".py").is_file() or _is_package(cand):
                out.append(cand)
    return out


def core_closure(modules: Iterable[str]) -> list[str]:
    """The package modules reachable from ``modules`` (and :mod:`interfaces`) through
    relative imports, with the ``__init__`` of every subpackage on the way (sorted)."""
    todo, seen = list(modules) + ["core.interfaces"], set()
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        path = _module_file(name)
        if not path.is_file():
            raise RunError(f"core module ckc_fmu.{name} not found at {path}")
        seen.add(name)
        parts = name.split(".")
        todo.extend(".".join(parts[:i]) for i in range(1, len(parts)))  # enclosing subpackages
        todo.extend(_relative_imports(path, parts if _is_package(name) else parts[:-1]))
    seen.discard("")
    return sorted(seen)


def _check_imports(path: Path, text: str, allowed: frozenset = frozenset(ALLOWED_IMPORTS)) -> None:
    stdlib = set(sys.stdlib_module_names)
    for node in ast.walk(ast.parse(text, str(path))):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        for n in names:
            top = n.split(".")[0]
            if top not in stdlib and top not in allowed and not top.startswith(CORE_PREFIX):
                raise RunError(f"{path.name} imports {n!r}: an FMU may only use the standard library, "
                               f"numpy and its own vendored package (it must run without this project "
                               f"and without scipy installed)")


#: the source trees of an FMU build, read when an FMU's inputs are named (a test may point
#: PACKAGE_DIR and FMU_SOURCES at a copy)
PACKAGE, ADAPTERS = "package", "adapters"
#: this builder and its helpers (paths in the package folder): inputs of every FMI 2.0 build
BUILDER_FILES = ("export/fmubuild.py", "export/archive.py", "export/buildinputs.py")


def source_trees() -> dict[str, Path]:
    """The source trees by name: the ckc_fmu package folder and the adapters' folder."""
    return {PACKAGE: PACKAGE_DIR, ADAPTERS: FMU_SOURCES}


def vendored_sources(interface: Interface, glue: str = GLUE) -> list[tuple[str, str, Optional[str]]]:
    """(tree, path in the tree, path in the vendored package) of every file of this project the
    FMU of ``interface`` carries: the adapter script (staged beside the package, renamed: None),
    the FMI version's ``glue`` as the package's ``fmu_glue.py``, the shared glue, and the closure
    of the table's core modules and of the glues' relative imports."""
    script = FMU_SOURCES / interface.script
    if not script.is_file():
        raise RunError(f"FMU script for {interface.model_name} not found: {script}")
    glues = {glue: "fmu_glue.py", GLUE_SHARED: GLUE_SHARED}
    siblings = {Path(dest).stem for dest in glues.values()}  # the glues import each other
    seeds = list(interface.core_modules)
    for name in glues:
        seeds += [m for m in _relative_imports(FMU_SOURCES / name, []) if m not in siblings]
    out: list[tuple[str, str, Optional[str]]] = [(ADAPTERS, interface.script, None)]
    out += [(ADAPTERS, name, dest) for name, dest in glues.items()]
    for name in core_closure(seeds):
        rel = _module_file(name).relative_to(PACKAGE_DIR).as_posix()
        out.append((PACKAGE, rel, rel))
    return out


def library_files(name: str = "pythonfmu") -> list[str]:
    """The files of the installed pythonfmu (or pythonfmu3) that its builder copies into every
    FMU (paths in :func:`installed_package`): its top-level modules, its binaries and
    (pythonfmu3) the C++ sources of its binary under ``pythonfmu-export``."""
    root = installed_package(name)
    found = [*root.glob("*.py"),
             *(p for p in root.glob("resources/binaries/**/*") if p.suffix in (".so", ".dll", ".dylib")),
             *(p for p in root.glob("pythonfmu-export/**/*") if (p.suffix in (".hpp", ".cpp") or p.name == "CMakeLists.txt")
               and "build" not in p.relative_to(root / "pythonfmu-export").parts)]
    return sorted(p.relative_to(root).as_posix() for p in found if p.is_file())


def build_inputs(interface: Interface) -> buildinputs.BuildInputs:
    """Everything the FMI 2.0 FMU of ``interface`` is made from, the one list its hash and its
    stamp derive from: the vendored sources, this builder and its helpers, the native-host
    shim step's files and values (:func:`ckc_fmu.export.nativehost.shim_inputs`), the files of
    pythonfmu that go into the FMU (its version among them), the table and the ckc-fmu version."""
    from .nativehost import FMI2, shim_inputs

    shim_files, shim_values = shim_inputs(FMI2)

    def files() -> Iterator[tuple[str, str]]:
        yield from ((tree, path) for tree, path, _dest in vendored_sources(interface))
        yield from ((PACKAGE, path) for path in (*BUILDER_FILES, *shim_files))
        yield from (("pythonfmu", path) for path in library_files("pythonfmu"))

    return buildinputs.BuildInputs({**source_trees(), "pythonfmu": installed_package("pythonfmu")},
                                   {"table": repr(interface), "ckc_fmu": __version__, **shim_values}, files)


def build_hash(interface: Interface) -> str:
    """sha256 over everything that determines the FMU's contents (:func:`build_inputs`)."""
    return buildinputs.digest(build_inputs(interface))


def recorded_hash(fmu: Path) -> Optional[str]:
    """The input hash recorded in a built FMU (None if it has none)."""
    return (read_build_info(fmu) or {}).get("hash")


def is_up_to_date(interface: Interface, target: Path) -> bool:
    """Whether the FMU at ``target`` is the build of the current inputs: by its stamp when no
    input was touched (a few stat calls), else exactly by the hash (and then stamped), see
    :mod:`ckc_fmu.export.buildinputs`."""
    return buildinputs.is_up_to_date(build_inputs(interface), Path(target), recorded_hash)


def read_build_info(fmu: Path) -> Optional[dict]:
    """The build record stored in an FMU by this builder (None if absent or unreadable)."""
    try:
        with zipfile.ZipFile(fmu) as zf:
            return json.loads(zf.read(BUILD_INFO))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None


# ------------------------------------------------------------------------------------------
# staging

_IMPORT_RE = re.compile(r"^(\s*)(from|import)\s+(ckc_fmu|fmu_glue)\b", re.M)


def _rewrite_script(text: str, package: str) -> str:
    def sub(m: re.Match) -> str:
        target = package if m.group(3) == "ckc_fmu" else f"{package}.fmu_glue"
        return f"{m.group(1)}{m.group(2)} {target}"

    out = _IMPORT_RE.sub(sub, text)
    for node in ast.walk(ast.parse(out)):
        mods = [a.name for a in node.names] if isinstance(node, ast.Import) else \
            [node.module or ""] if isinstance(node, ast.ImportFrom) else []
        if any(m.split(".")[0] in ("ckc_fmu", "fmu_glue") for m in mods):
            raise RunError(f"FMU script has an import the build cannot rewrite (line {node.lineno}); "
                           f"write 'from ckc_fmu.<module> import ...' or 'from fmu_glue import ...'")
    return out


def _stage(interface: Interface, digest: str, stage: Path, glue: str = GLUE,
           allowed: frozenset = frozenset(ALLOWED_IMPORTS)) -> tuple[Path, Path, str]:
    """The staged adapter script, its vendored package folder and the package's name; ``glue``
    (an FMI version's glue under ``fmus/``) is vendored as the package's ``fmu_glue.py``."""
    short = digest[:12]
    package = f"{CORE_PREFIX}{short}"
    pkg_dir = stage / package
    pkg_dir.mkdir()
    (pkg_dir / "__init__.py").write_text(
        f'"""Core of ckc-fmu {__version__}, vendored into the {interface.model_name} FMU '
        f'(build {short}); imported by relative imports only."""\n__version__ = "{__version__}"\n')
    trees = source_trees()
    for tree, path, dest in vendored_sources(interface, glue):
        source = trees[tree] / path
        text = source.read_text()
        if dest is None:  # the adapter script
            script_text = _rewrite_script(text, package)
            _check_imports(source, script_text, allowed)
            continue
        _check_imports(source, text, allowed)
        (pkg_dir / dest).parent.mkdir(parents=True, exist_ok=True)
        (pkg_dir / dest).write_text(text)
    script = stage / f"{Path(interface.script).stem}_{short}.py"
    script.write_text(script_text)
    return script, pkg_dir, package


# ------------------------------------------------------------------------------------------
# model description

def described_root(xml: bytes, interface: Interface):
    """The parsed model description with the table's description, version, author and
    generation tool, and without the library's UnitDefinitions, TypeDefinitions and
    DefaultExperiment (rewritten from the table); shared by the FMI 2 and FMI 3 builds."""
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
    used = sorted({v.unit for v in interface.variables if v.unit is not None})
    units = etree.Element("UnitDefinitions")
    for u in used:
        el = etree.SubElement(units, "Unit", name=u)
        etree.SubElement(el, "BaseUnit", **{k: str(e) for k, e in UNITS[u].items()})
    root.find("CoSimulation").addnext(units)
    start, stop, step = interface.default_experiment
    de = etree.Element("DefaultExperiment", startTime=repr(float(start)), stopTime=repr(float(stop)),
                       stepSize=repr(float(step)))
    mv.addprevious(de)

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


# ------------------------------------------------------------------------------------------
# build

def installed_package(name: str = "pythonfmu") -> Path:
    """The installed package folder of pythonfmu (or pythonfmu3). Not ``import pythonfmu``: once
    an FMU has been loaded in this process, that name is the copy embedded in the FMU's
    resources (without the binaries a build needs)."""
    import importlib.metadata

    return Path(importlib.metadata.distribution(name).locate_file(name)).resolve()


def _pythonfmu_version() -> str:
    import importlib.metadata

    return importlib.metadata.version("pythonfmu")


def _run_pythonfmu(script: Path, pkg_dir: Path, dest: Path, interface: Interface) -> Path:
    saved_path = list(sys.path)

    def staged_or_pythonfmu(name: str) -> bool:
        return name.split(".")[0] == "pythonfmu" or name.startswith(CORE_PREFIX) or name == script.stem

    # build with the installed pythonfmu and a fresh import of the staged script, whatever FMUs
    # (their embedded pythonfmu, their vendored packages) this process has loaded before
    embedded = {k: m for k, m in sys.modules.items() if staged_or_pythonfmu(k)}
    for name in embedded:
        del sys.modules[name]
    sys.path.insert(0, str(installed_package().parent))
    try:
        from pythonfmu import FmuBuilder

        return FmuBuilder.build_FMU(script, dest=dest, project_files=[pkg_dir],
                                    canGetAndSetFMUstate=interface.can_get_and_set_state,
                                    canSerializeFMUstate=interface.can_get_and_set_state)
    finally:
        sys.path[:] = saved_path
        for name in [k for k in sys.modules if staged_or_pythonfmu(k)]:
            del sys.modules[name]
        sys.modules.update(embedded)
        importlib.invalidate_caches()


def build_one(interface: Interface, out_dir: Optional[Path] = None, force: bool = False) -> tuple[Path, bool]:
    """Build one FMU into out_dir; returns (path, built) with built False when it was up to date."""
    out_dir = Path(out_dir or default_build_dir())
    target = out_dir / f"{interface.model_name}.fmu"
    inputs = build_inputs(interface)
    if not force and buildinputs.is_up_to_date(inputs, target, recorded_hash):
        return target, False
    snap = buildinputs.snapshot(inputs)  # before the sources are read
    digest = buildinputs.digest(inputs)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="ckc_fmu_build_") as tmp:
        tmp = Path(tmp)
        stage = tmp / "stage"
        stage.mkdir()
        script, pkg_dir, package = _stage(interface, digest, stage)
        raw = _run_pythonfmu(script, pkg_dir, tmp / f"{interface.model_name}.fmu", interface)
        info = {"model": interface.model_name, "hash": digest, "core_package": package,
                "script_module": script.stem, "pythonfmu": _pythonfmu_version(), "ckc_fmu": __version__}
        from .nativehost import make_native_loadable

        with validated_replace(target, lambda f: validate_fmu(f, interface),
                               f"{interface.model_name}: the built FMU is not valid") as partial:
            write_completed(raw, partial, lambda xml: complete_model_description(xml, interface), info)
            make_native_loadable(partial)  # loads in non-Python FMI hosts too (warns when it cannot)
    buildinputs.write_stamp(inputs, target, digest, snap)
    return target, True


def write_completed(raw: Path, dest: Path, complete, info: dict) -> None:
    """Copy the library's FMU ``raw`` to ``dest`` with its model description passed through
    ``complete(xml) -> xml`` and the build record ``info`` added (both FMI versions' builds)."""
    with zipfile.ZipFile(raw) as zin, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = complete(data)
            zout.writestr(item.filename, data)
        zout.writestr(BUILD_INFO, json.dumps(info, indent=1))


def build_all(out_dir: Optional[Path] = None, force: bool = False,
              names: Optional[Iterable[str]] = None) -> dict[str, Path]:
    """Build the FMUs (all of :data:`REGISTRY`, or ``names``) into out_dir (default
    :func:`default_build_dir`); up-to-date FMUs are kept. Returns model name -> .fmu path."""
    selected = list(REGISTRY) if names is None else list(names)
    unknown = [n for n in selected if n not in REGISTRY]
    if unknown:
        raise InputError(f"unknown FMU(s) {', '.join(unknown)}; known: {', '.join(REGISTRY)}")
    return {n: build_one(REGISTRY[n], out_dir, force)[0] for n in selected}


@contextlib.contextmanager
def _build_lock(build_dir: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``build_dir`` (runs started in parallel must not race a build)."""
    build_dir.mkdir(parents=True, exist_ok=True)
    with open(build_dir / ".build.lock", "w") as lock:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX: no lock
            yield
            return
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


def resolve_model(name: str, where: str, fmi: int = 2) -> Path:
    """The built FMU of registry model ``name`` in :func:`default_build_dir`, built first when
    missing or out of date (an up-to-date one is kept: a few ms), under a file lock.

    ``where`` names the scenario key asking (for the messages): InputError for an unknown
    name (listing the known ones), RunError when the build fails. ``fmi=3``: the FMI 3.0
    build (:func:`ckc_fmu.export.fmi3build.resolve`; InputError without pythonfmu3).
    """
    if fmi == 3:
        from .fmi3build import resolve

        try:
            return resolve(name, where)
        except CkcError:
            raise
        except Exception as exc:
            raise RunError(f"{where}: building the FMI 3.0 FMU {name} failed: {exc}") from None
    if name not in REGISTRY:
        raise InputError(f"{where}: unknown FMU model {name!r}; expected a built model name "
                         f"({', '.join(sorted(REGISTRY))}) or a path ending in .fmu")
    try:
        build_dir = default_build_dir()
        with _build_lock(build_dir):
            return build_one(REGISTRY[name], build_dir)[0]
    except CkcError:
        raise
    except Exception as exc:
        raise RunError(f"{where}: building FMU {name} failed: {exc}") from None


# ------------------------------------------------------------------------------------------
# validation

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


# ------------------------------------------------------------------------------------------
# docs

DOCS = PACKAGE_DIR.parents[1] / "docs" / "fmus.md"  # in a clone (the wheel ships no docs)
_BLOCK_RE = re.compile(r"(<!-- ports:(\w+) -->\n)(.*?)(<!-- /ports -->)", re.S)


def render_docs(text: str) -> str:
    """``text`` with every ``<!-- ports:NAME -->...<!-- /ports -->`` block replaced by the
    Markdown table of interface NAME (``interfaces.markdown``)."""
    from ..core.interfaces import markdown

    tables = {**REGISTRY, **MODEL_EXCHANGE}

    def sub(m: re.Match) -> str:
        if m.group(2) not in tables:
            raise RunError(f"docs block for unknown FMU {m.group(2)!r}")
        return f"{m.group(1)}{markdown(tables[m.group(2)])}\n{m.group(4)}"

    return _BLOCK_RE.sub(sub, text)


def update_docs(path: Path = DOCS) -> bool:
    """Regenerate the port tables in docs/fmus.md; True if the file changed."""
    old = path.read_text()
    new = render_docs(old)
    if new != old:
        path.write_text(new)
    return new != old
