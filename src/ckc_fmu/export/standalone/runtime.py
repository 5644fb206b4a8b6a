"""The files of a standalone FMU's runtime, beside its binary in ``binaries/<platform>/python3.X/``:

* ``libpython3.X.so.1.0``, the build interpreter's shared libpython, stripped;
* ``lib/python3X.zip``, the standard-library modules the FMU's code uses, compiled
  (unchecked hash-based ``.pyc``), stored uncompressed so that ``zipimport`` needs no zlib
  (the FMU's own zip compresses it);
* ``lib/python3.X/lib-dynload/``, the extension modules among them (``math``, ``_struct``, ...),
  stripped, and ``lib/deps/``, the shared libraries those link besides glibc (``libz``,
  ``libffi``, ... :mod:`.libraries`), which the shim loads first so that the extension modules
  find them;

and the checked hash-based bytecode of the FMU's own modules (the runtime writes none).
"""
from __future__ import annotations

import functools
import py_compile
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path
from typing import Optional

from .. import nativehost
from . import libraries
from .interpreter import StandaloneError, dynload_dir, runtime_dir, stdlib_dir, version, within


@functools.lru_cache(maxsize=4096)
def _pyc(source: str, mtime_ns: int, dfile: str, checked: bool = False) -> bytes:
    """The hash-based .pyc of source, unchecked (the zipped standard library) or checked against
    the source (the FMU's own modules, which a user may edit in an unzipped FMU); cached per
    process: the FMUs of one build share most of their modules."""
    mode = py_compile.PycInvalidationMode
    with tempfile.TemporaryDirectory(prefix="ckc_pyc_") as tmp:
        out = Path(tmp) / "m.pyc"
        py_compile.compile(source, cfile=str(out), dfile=dfile, doraise=True,
                           invalidation_mode=mode.CHECKED_HASH if checked else mode.UNCHECKED_HASH)
        return out.read_bytes()


def resource_bytecode(unzipped: Path) -> dict[str, bytes]:
    """``resources/**/__pycache__/<m>.cpython-3X.pyc`` of every module in the FMU's resources (the
    standalone runtime writes no bytecode, so without these it compiles them at every start)."""
    tag = sys.implementation.cache_tag
    out = {}
    for f in sorted((unzipped / "resources").rglob("*.py")):
        rel = f.relative_to(unzipped)
        if "__pycache__" in rel.parts:
            continue
        name = (rel.parent / "__pycache__" / f"{f.stem}.{tag}.pyc").as_posix()
        out[name] = _pyc(str(f), f.stat().st_mtime_ns, rel.as_posix(), checked=True)
    return out


ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def zip_entry(name: str, mode: int = 0o644, compress: int = zipfile.ZIP_DEFLATED) -> zipfile.ZipInfo:
    info = zipfile.ZipInfo(name, ZIP_DATE)
    info.external_attr = (0o100000 | mode) << 16
    info.compress_type = compress
    return info


def stdlib_zip(modules: dict[str, Optional[str]], dest: Path) -> list[str]:
    """Write the zip of the standard-library modules (sources compiled) to dest, with the whole
    ``encodings`` package; returns the module names stored."""
    stdlib = stdlib_dir()
    files = {}
    for name, file in modules.items():
        if file and file.endswith(".py") and within(Path(file), stdlib):
            files[name] = Path(file)
    for f in sorted((stdlib / "encodings").glob("*.py")):
        files.setdefault("encodings" + ("" if f.stem == "__init__" else "." + f.stem), f)
    with zipfile.ZipFile(dest, "w", zipfile.ZIP_STORED) as z:
        for name in sorted(files):
            rel = files[name].relative_to(stdlib).as_posix()
            z.writestr(zip_entry(rel[:-3] + ".pyc", compress=zipfile.ZIP_STORED),
                       _pyc(str(files[name]), files[name].stat().st_mtime_ns, f"{runtime_dir()}/{rel}"))
    return sorted(files)


def _strip(src: Path, dest: Path) -> None:
    """Copy the shared object src to dest without its symbols for debugging (strip)."""
    dest.write_bytes(_stripped(str(src), Path(src).stat().st_mtime_ns))


@functools.lru_cache(maxsize=256)
def _stripped(src: str, mtime_ns: int) -> bytes:
    strip = shutil.which("strip")
    if strip is None:
        raise StandaloneError("no 'strip' on PATH (binutils): the bundled libpython would be 4x larger")
    with tempfile.TemporaryDirectory(prefix="ckc_strip_") as tmp:
        out = Path(tmp) / "stripped.so"
        proc = subprocess.run([strip, "--strip-unneeded", "-o", str(out), src], capture_output=True, text=True)
        if proc.returncode != 0:
            raise StandaloneError(f"strip {src} failed: {proc.stderr.strip()}")
        return out.read_bytes()


def runtime_files(modules: dict[str, Optional[str]], folder: Path) -> dict:
    """The runtime's files in folder: {"binaries": path in the runtime folder -> file,
    "preload": runtime paths the shim loads first, "search": the module search path,
    "zipped": the modules in the zip, "extensions": the extension modules, "deps": (soname,
    source path) of the shared libraries bundled}."""
    folder.mkdir(parents=True)
    rt = nativehost.discover_python()
    ver = version()
    zip_rel = f"lib/python{ver.replace('.', '')}.zip"
    dyn_rel = f"lib/python{ver}/lib-dynload"
    binaries: dict[str, Path] = {}
    lib = folder / rt.soname
    _strip(rt.libpython, lib)
    binaries[rt.soname] = lib
    zipped_path = folder / "stdlib.zip"
    zipped = stdlib_zip(modules, zipped_path)
    binaries[zip_rel] = zipped_path
    extensions = {}
    for name, file in modules.items():
        if file and within(Path(file), dynload_dir()):
            dest = folder / Path(file).name
            _strip(Path(file), dest)
            binaries[f"{dyn_rel}/{Path(file).name}"] = dest
            extensions[name] = Path(file)
    deps = libraries.dependencies([rt.libpython, *extensions.values()])
    preload = []
    for soname, path in deps:
        dest = folder / soname
        _strip(path, dest)
        binaries[f"lib/deps/{soname}"] = dest
        preload.append(f"lib/deps/{soname}")
    return {"binaries": binaries, "preload": preload, "search": [zip_rel, dyn_rel], "zipped": zipped,
            "extensions": extensions, "deps": deps}
