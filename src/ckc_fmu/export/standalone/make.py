"""The standalone build: :func:`make_standalone` rewrites an FMU that ``ckc-fmu build`` made
(pythonfmu or pythonfmu3, with the native-host shim of :mod:`ckc_fmu.export.nativehost`) into
its standalone form, in a folder of its own (``<build dir>/standalone/``): the modules its code
imports (:mod:`.imports`), the runtime that carries them (:mod:`.runtime`, :mod:`.libraries`),
the standalone shim (:mod:`.shim`), the licence texts (:mod:`.licenses`) and the record
(:mod:`.record`); kept when it is up to date (:func:`builder_digest`).
:func:`standalone_scenario` does it for every FMU of a scenario (the system exports).
"""
from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import os
import shutil
import sys
import tempfile
import zipfile
from pathlib import Path
from typing import Optional

from ...core.fmitypes import major
from .. import nativehost
from . import imports, libraries, licenses, runtime, shim
from .interpreter import StandaloneError, runtime_dir
from .record import INFO, LICENSES, RECORD, read_info, record_text

#: the folder of standalone FMUs, beside the plain builds
FOLDER = "standalone"


@functools.lru_cache(maxsize=1)
def builder_digest() -> str:
    """sha256 over what a standalone build is made from besides the FMU: this package's
    modules (the tracer among them), the shim sources, the interpreter (version, libpython) and
    the C compiler."""
    h = hashlib.sha256()
    native = Path(nativehost.__file__).with_name("native")
    own = sorted(Path(__file__).parent.glob("*.py"))
    for f in [*own, Path(nativehost.__file__), *sorted(native.glob("*"))]:
        h.update(f.name.encode() + b"\0" + f.read_bytes())
    rt = nativehost.discover_python()
    lib = rt.libpython
    h.update(repr((sys.version, str(lib), lib.stat().st_mtime_ns if lib else None,
                   nativehost.find_compiler())).encode())
    return h.hexdigest()


def standalone_path(fmu: Path) -> Path:
    """Where the standalone form of the built FMU fmu goes: ``<its folder>/standalone/<name>``."""
    return Path(fmu).parent / FOLDER / Path(fmu).name


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _flavour(fmi: int) -> nativehost.Flavour:
    if fmi not in (2, 3):
        raise StandaloneError(f"FMI version {fmi}: expected 2 or 3")
    return nativehost.FMI2 if fmi == 2 else nativehost.FMI3


def make_standalone(fmu_path: Path, out: Optional[Path] = None, *, fmi: int = 2, force: bool = False,
                    cc: Optional[str] = None) -> tuple[Path, bool]:
    """Write the standalone form of the built FMU ``fmu_path`` (a pythonfmu FMU with the
    native-host shim, as ``ckc-fmu build`` makes it) to ``out`` (default
    :func:`standalone_path`); returns (path, built), built False when ``out`` already is the
    standalone form of this FMU made by this builder and interpreter.

    StandaloneError when the FMU's code imports a module outside the standard library and
    its vendored package, or the runtime cannot be bundled (no shared libpython, no C
    compiler, no strip, Linux only)."""
    fmu_path = Path(fmu_path)
    flavour = _flavour(fmi)
    target = Path(out) if out is not None else standalone_path(fmu_path)
    if not sys.platform.startswith("linux"):
        raise StandaloneError(f"{fmu_path.name}: standalone FMUs are built on Linux only (this is {sys.platform})")
    if not fmu_path.is_file():
        raise StandaloneError(f"{fmu_path}: no such FMU (build it with 'ckc-fmu build')")
    source_hash, digest = _sha256(fmu_path), builder_digest()
    info = read_info(target) if target.is_file() else None
    if not force and info and info.get("source_sha256") == source_hash and info.get("builder") == digest:
        return target, False
    rt = nativehost.discover_python()
    problems = rt.problems()
    if problems:
        raise StandaloneError(f"{fmu_path.name}: " + "; ".join(problems))
    with zipfile.ZipFile(fmu_path) as z:
        mid = nativehost.model_identifier(z)
        names = z.namelist()
        plat = f"binaries/{flavour.platform}/"
        real = f"{plat}{mid}{nativehost.REAL_SUFFIX}"
        if real not in names:
            raise StandaloneError(f"{fmu_path}: no {real}: not a {flavour.library} FMU with the native-host "
                                  f"shim (FMI {fmi}); build it with 'ckc-fmu build'")
        with tempfile.TemporaryDirectory(prefix="ckc_standalone_") as tmp:
            tmp = Path(tmp)
            unzipped = tmp / "fmu"
            z.extractall(unzipped)
            what = f"{fmu_path.name} (FMI {fmi})"
            modules, trace_errors, lazy = imports.trace_modules(unzipped / "resources", what)
            files = runtime.runtime_files(modules, tmp / "runtime")
            rdir = f"{plat}{runtime_dir()}/"
            shim_file = tmp / f"{mid}.so"
            config = shim.config_header(files["preload"], files["search"])
            shim_file.write_bytes(shim.compile_shim(flavour.source, config, cc))
            versions = libraries.symbol_versions([p.read_bytes() for p in files["binaries"].values()]
                                                 + [shim_file.read_bytes(), z.read(real)])
            texts = licenses.licenses(flavour.library, files["deps"])
            record = {
                "model_identifier": mid, "fmi": fmi, "source_sha256": source_hash, "builder": digest,
                "python": sys.version.split()[0], "runtime": rdir.rstrip("/"),
                "libpython": rt.soname, "stdlib_zip": files["search"][0],
                "stdlib_modules": files["zipped"], "extension_modules": sorted(files["extensions"]),
                "shared_libraries": [s for s, _p in files["deps"]],
                "requires": {"glibc": versions["glibc"], "glibcxx": versions["glibcxx"]},
                "build_machine": {"libc": " ".join(os.confstr("CS_GNU_LIBC_VERSION").split()[1:])
                                  if hasattr(os, "confstr") else None, "platform": sys.platform},
                "licenses": sorted(texts), "trace_errors": trace_errors,
                "not_bundled_lazy_imports": lazy,
            }
            new = tmp / "new.fmu"
            with zipfile.ZipFile(new, "w", zipfile.ZIP_DEFLATED) as zout:
                for item in z.infolist():
                    if item.filename in (f"{plat}{mid}.so", nativehost.RECORD, INFO, RECORD) \
                            or item.filename.startswith((rdir, LICENSES)) or "/__pycache__/" in item.filename:
                        continue
                    zout.writestr(item, z.read(item.filename))
                zout.write(shim_file, f"{plat}{mid}.so")
                for rel, path in sorted(files["binaries"].items()):
                    mode = 0o755 if path.suffix == ".so" or ".so." in path.name else 0o644
                    zout.writestr(runtime.zip_entry(rdir + rel, mode), path.read_bytes())
                for name, data in runtime.resource_bytecode(unzipped).items():
                    zout.writestr(runtime.zip_entry(name), data)
                for name, text in sorted(texts.items()):
                    zout.writestr(runtime.zip_entry(LICENSES + name), text)
                zout.writestr(runtime.zip_entry(RECORD), record_text(record, flavour))
                zout.writestr(runtime.zip_entry(INFO), json.dumps(record, indent=1))
            target.parent.mkdir(parents=True, exist_ok=True)
            partial = target.with_name(f".{target.name}.partial")
            shutil.move(str(new), str(partial))
            os.replace(partial, target)
    return target, True


def standalone_scenario(scenario, folder: Path, force: bool = False):
    """A copy of the validated scenario whose components run the standalone forms of their FMUs,
    written into folder (each distinct FMU once, under its own file name); for the system
    exports (``export-fmu``, ``export-ssp``, ``export-crosscheck`` with ``--standalone``)."""
    folder = Path(folder)
    made: dict[Path, Path] = {}
    components = []
    for c in scenario.components:
        src = Path(c.fmu).resolve()
        if src not in made:
            taken = {p.name for p in made.values()}
            dest = folder / (src.name if src.name not in taken else f"{len(made)}/{src.name}")
            made[src] = make_standalone(src, dest, fmi=major(c.fmi_version), force=force)[0]
        components.append(dataclasses.replace(c, fmu=made[src]))
    return dataclasses.replace(scenario, components=tuple(components))
