"""The inputs of one FMU build, named once for every FMI version, and the record a build leaves.

:func:`build_inputs` is the one list an FMU's hash and stamp derive from (:mod:`.stamp`): the
files the FMU carries (:func:`.staging.vendored_sources` with its version's glue), the modules
of the version's build, the files and values of its post-build steps (the native-host shim),
the files of the FMI library that go into the FMU, the interface table and the ckc-fmu
version. The hash is recorded in the FMU (:data:`BUILD_INFO`), where the exact check reads it.
"""
from __future__ import annotations

import importlib.metadata
import json
import zipfile
from pathlib import Path
from typing import Iterable, Iterator, Optional

from ... import __version__
from ...core.interfaces import Interface
from . import staging
from .stamp import BuildInputs

#: the build record in every FMU this builder makes
BUILD_INFO = "resources/ckc_build.json"


def installed_package(name: str) -> Path:
    """The installed package folder of pythonfmu (or pythonfmu3). Not ``import pythonfmu``: once
    an FMU has been loaded in this process, that name is the copy embedded in the FMU's
    resources (without the binaries a build needs)."""
    return Path(importlib.metadata.distribution(name).locate_file(name)).resolve()


def library_files(name: str) -> list[str]:
    """The files of the installed pythonfmu (or pythonfmu3) that its builder copies into every
    FMU (paths in :func:`installed_package`): its top-level modules, its binaries and
    (pythonfmu3) the C++ sources of its binary under ``pythonfmu-export``."""
    root = installed_package(name)
    found = [*root.glob("*.py"),
             *(p for p in root.glob("resources/binaries/**/*") if p.suffix in (".so", ".dll", ".dylib")),
             *(p for p in root.glob("pythonfmu-export/**/*") if (p.suffix in (".hpp", ".cpp") or p.name == "CMakeLists.txt")
               and "build" not in p.relative_to(root / "pythonfmu-export").parts)]
    return sorted(p.relative_to(root).as_posix() for p in found if p.is_file())


def build_inputs(interface: Interface, glue: str, library: str, modules: Iterable[str],
                 steps: Iterable = ()) -> BuildInputs:
    """Everything the FMU of ``interface`` is made from when built with FMI library ``library``
    and vendored ``glue``: the vendored sources, the build's ``modules`` (paths in the package
    folder), each of ``steps``' files and values (``step.inputs() -> (files, values)``), the
    library's files that go into the FMU (its version among them), the table and the ckc-fmu
    version."""
    steps = list(steps)
    step_files: list[str] = []
    values = {"table": repr(interface), "ckc_fmu": __version__}
    for step in steps:
        files_, values_ = step.inputs()
        step_files += files_
        values.update(values_)

    def files() -> Iterator[tuple[str, str]]:
        yield from ((tree, path) for tree, path, _dest in staging.vendored_sources(interface, glue))
        yield from ((staging.PACKAGE, path) for path in (*modules, *step_files))
        yield from ((library, path) for path in library_files(library))

    return BuildInputs({**staging.source_trees(), library: installed_package(library)}, values, files)


def read_build_info(fmu: Path) -> Optional[dict]:
    """The build record stored in an FMU by this builder (None if absent or unreadable)."""
    try:
        with zipfile.ZipFile(fmu) as zf:
            return json.loads(zf.read(BUILD_INFO))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None


def recorded_hash(fmu: Path) -> Optional[str]:
    """The input hash recorded in a built FMU (None if it has none)."""
    return (read_build_info(fmu) or {}).get("hash")
