"""The self-contained source tree an FMU is built from: the files it carries and their staged copy.

An FMU carries the adapter script, its FMI version's glue, the shared glue and the vendored
core: the closure of the table's ``core_modules`` (and of the glues' relative imports) under
relative imports (:func:`vendored_sources`). :func:`stage` copies them into a package named
``ckc_core_<hash>`` and the script as ``<script>_<hash>.py`` with its ``ckc_fmu`` /
``fmu_glue`` imports rewritten to that package. Unique names mean an FMU never picks up an
installed ``ckc_fmu`` (or another build's modules) by accident, even though pythonfmu imports
every FMU's script into one interpreter by module name. A vendored module may import only the
standard library, numpy (lazily, by convention) and, for the glue, the FMI library that
builds it (which embeds itself in every FMU): the stage refuses anything else, so FMUs run in
an environment with only fmpy and numpy.
"""
from __future__ import annotations

import ast
import re
import sys
from pathlib import Path
from typing import Iterable, NamedTuple, Optional

from ... import __version__, bundled
from ...core.errors import RunError
from ...core.interfaces import Interface

PACKAGE_DIR = bundled.PACKAGE_DIR  # the ckc_fmu package: src/ckc_fmu, or site-packages/ckc_fmu
FMU_SOURCES = bundled.adapters_dir()  # the adapter scripts and the glues
#: the version-neutral half of the glue (TableLogic), vendored beside every version's glue
GLUE_SHARED = "fmu_table.py"
CORE_PREFIX = "ckc_core_"
#: top-level modules a vendored module may import besides the standard library and the FMI
#: library of its build
ALLOWED_IMPORTS = frozenset({"numpy", "__future__"})

#: the source trees of an FMU build, read when an FMU's inputs are named (a test may point
#: PACKAGE_DIR and FMU_SOURCES at a copy)
PACKAGE, ADAPTERS = "package", "adapters"


def source_trees() -> dict[str, Path]:
    """The source trees by name: the ckc_fmu package folder and the adapters' folder."""
    return {PACKAGE: PACKAGE_DIR, ADAPTERS: FMU_SOURCES}


def allowed_imports(library: str) -> frozenset:
    """What a module vendored into a build by FMI library ``library`` may import (besides the
    standard library and its own package)."""
    return ALLOWED_IMPORTS | {library}


# ------------------------------------------------------------------------------------------
# what an FMU carries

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


def vendored_sources(interface: Interface, glue: str) -> list[tuple[str, str, Optional[str]]]:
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


# ------------------------------------------------------------------------------------------
# the staged copy

def check_imports(path: Path, text: str, allowed: frozenset = allowed_imports("pythonfmu")) -> None:
    """RunError when ``text`` (of file ``path``) imports anything but the standard library, the
    ``allowed`` top-level modules and a vendored package."""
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


class Staged(NamedTuple):
    """A staged build: the adapter script, its vendored package folder and the package's name."""

    script: Path
    package_dir: Path
    package: str


def stage(interface: Interface, digest: str, folder: Path, glue: str, library: str) -> Staged:
    """Stage the sources of the FMU of ``interface`` (build hash ``digest``) into ``folder``:
    ``glue`` (an FMI version's glue under ``fmus/``) is vendored as the package's
    ``fmu_glue.py``; every file may import what :func:`allowed_imports` of ``library`` allows."""
    allowed = allowed_imports(library)
    short = digest[:12]
    package = f"{CORE_PREFIX}{short}"
    pkg_dir = folder / package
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
            check_imports(source, script_text, allowed)
            continue
        check_imports(source, text, allowed)
        (pkg_dir / dest).parent.mkdir(parents=True, exist_ok=True)
        (pkg_dir / dest).write_text(text)
    script = folder / f"{Path(interface.script).stem}_{short}.py"
    script.write_text(script_text)
    return Staged(script, pkg_dir, package)
