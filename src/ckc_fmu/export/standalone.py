"""Standalone FMUs: each carries the CPython runtime its code needs, so it runs on a Linux
machine where no Python is installed.

:func:`make_standalone` rewrites an FMU that ``ckc-fmu build`` made (pythonfmu or pythonfmu3,
with the native-host shim of :mod:`ckc_fmu.export.nativehost`) into its standalone form, in
a folder of its own (``<build dir>/standalone/``). Beside the FMU's binary, in
``binaries/<platform>/python3.X/``:

* ``libpython3.X.so.1.0``, the build interpreter's shared libpython, stripped;
* ``lib/python3X.zip``, the standard-library modules the FMU's code uses, compiled
  (unchecked hash-based ``.pyc``), stored uncompressed so that ``zipimport`` needs no zlib
  (the FMU's own zip compresses it);
* ``lib/python3.X/lib-dynload/``, the extension modules among them (``math``, ``_struct``, ...),
  stripped, and ``lib/deps/``, the shared libraries those link besides glibc (``libz``,
  ``libffi``, ...), which the shim loads first so that the extension modules find them.

Which modules: (1) :mod:`modulefinder` over the FMU's own Python (its script, its vendored
``ckc_core_<hash>`` package, the library's Python package in ``resources/``), following the
imports out of those modules, function-local ones included; (2) a fresh interpreter that
imports those, instantiates the FMU's slave class as pythonfmu's binary does and runs a short
simulation (initialization, steps, the FMU state saved and restored) while ``sys.modules``
records what was imported (``standalone_trace.py``, run as ``python -I -S``: nothing but the
standard library and the FMU's resources is importable). The build fails, naming the module
and the FMU modules importing it, when the FMU's code imports anything outside the standard
library and its vendored packages (numpy included).

The shim is rebuilt with ``CKC_STANDALONE`` (``native/python_shim_loader.h``): in a host that
is not a Python process it loads that libpython and starts it isolated (``PyConfig``: its
home and module search path are the FMU's runtime folder, no ``PYTHONPATH``/``PYTHONHOME``,
no user site, no site-packages, UTF-8 mode, no bytecode written). In a host that runs Python
of the same version the host's interpreter is used, as for a plain build; a host running
another version is refused at instantiation (fmi2Fatal/fmi3Fatal naming both versions).

``documentation/standalone.txt`` records what was bundled and what the target needs (glibc at
least the newest ``GLIBC_2.x`` symbol version the bundled binaries use, and libstdc++, which
pythonfmu's own binary links); ``documentation/licenses/`` holds CPython's licence, the
library's (pythonfmu's or pythonfmu3's, from its dist-info) and the Debian copyright files of
the bundled shared libraries; ``resources/ckc_standalone.json`` the same for programs (and the
up-to-date check).
"""
from __future__ import annotations

import ast
import functools
import hashlib
import importlib.metadata
import json
import os
import py_compile
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from pathlib import Path
from typing import Optional

from ..core.errors import CkcError
from . import nativehost

#: the folder of standalone FMUs, beside the plain builds
FOLDER = "standalone"
RECORD = "documentation/standalone.txt"
LICENSES = "documentation/licenses/"
INFO = "resources/ckc_standalone.json"
TRACER = Path(__file__).with_name("standalone_trace.py")
#: the libraries that count as the C library: the target machine has them (glibc)
GLIBC = ("libc.so", "libm.so", "libmvec.so", "libpthread.so", "libdl.so", "librt.so", "libutil.so",
         "libresolv.so", "libanl.so", "ld-linux", "linux-vdso", "libnsl.so", "libcrypt.so")
#: the C++ runtime pythonfmu's binary links (not bundled: a second copy in a C++ host would clash)
CXX = ("libstdc++.so", "libgcc_s.so")
#: steps of the traced simulation
TRACE_STEPS = 10


class StandaloneError(CkcError):
    """A standalone FMU cannot be made (a module outside the standard library, no strip, ...)."""


# ------------------------------------------------------------------------------------------
# the runtime's pieces

def version() -> str:
    return f"{sys.version_info.major}.{sys.version_info.minor}"


def runtime_dir() -> str:
    """The runtime's folder name beside the FMU's binary: ``python3.11``."""
    return f"python{version()}"


def _stdlib() -> Path:
    return Path(sysconfig.get_paths()["stdlib"]).resolve()


def _dynload() -> Path:
    return Path(sysconfig.get_config_var("DESTSHARED") or _stdlib() / "lib-dynload").resolve()


def _site_dirs() -> list[Path]:
    paths = sysconfig.get_paths()
    return [Path(paths[k]).resolve() for k in ("purelib", "platlib")]


def _within(path: Path, folder: Path) -> bool:
    try:
        path.relative_to(folder)
        return True
    except ValueError:
        return False


def _run_tracer(args: list[str], out: Path, what: str, timeout: float = 120) -> dict:
    cmd = [sys.executable, "-I", "-S", str(TRACER), *args[:2], str(out), *args[2:]]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                              env={"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "LC_ALL": "C.UTF-8"})
    except subprocess.TimeoutExpired:
        raise StandaloneError(f"{what}: tracing the FMU's imports did not finish in {timeout:g} s") from None
    if proc.returncode != 0 or not out.is_file():
        tail = "\n".join((proc.stderr or proc.stdout).strip().splitlines()[-15:])
        raise StandaloneError(f"{what}: tracing the FMU's imports failed (exit {proc.returncode}):\n{tail}")
    return ast.literal_eval(out.read_text())


def trace_modules(resources: Path, what: str = "FMU") -> tuple[dict[str, Optional[str]], list[str],
                                                                dict[str, list[str]]]:
    """The modules the FMU's Python code (in folder ``resources``) needs outside its own
    resources: name -> file (None for built-in and frozen modules); the calls of the traced
    simulation that raised; and the modules outside the standard library that the FMU's code
    imports only inside functions the simulation did not call (top-level name -> importers:
    not bundled, recorded). StandaloneError names any module outside the standard library
    that the FMU's code imports at module level or that the traced simulation imported."""
    stdlib_names = set(sys.stdlib_module_names)
    with tempfile.TemporaryDirectory(prefix="ckc_trace_") as tmp:
        static = _run_tracer(["static", str(resources)], Path(tmp) / "static.txt", what)
        outside, lazy = [], {}
        for name, file in sorted(static["modules"].items()):
            top = name.split(".")[0]
            path = Path(file).resolve() if file else None
            if top not in stdlib_names or (path and any(_within(path, d) for d in _site_dirs())):
                importers = static["importers"].get(name) or []
                eager = static["eager"].get(top, [])
                if eager:
                    outside.append(f"{name!r} (imported by {', '.join(eager)})")
                else:  # only inside functions: fine unless the traced simulation calls one
                    lazy.setdefault(top, sorted(set(lazy.get(top, [])) | set(importers)))
        if outside:
            raise StandaloneError(f"{what}: the FMU's code imports {', '.join(outside)}, outside the standard "
                                  f"library and the FMU's vendored package; a standalone FMU carries only "
                                  f"those (numpy and other installed packages are not bundled)")
        imports = sorted(n for n, f in static["modules"].items() if f and n.split(".")[0] not in lazy)
        ran = _run_tracer(["run", str(resources), ",".join(imports)], Path(tmp) / "run.txt", what)
    res = Path(resources).resolve()
    needed = sorted({f"{name!r} (from {Path(file).name})" for name, file in ran["missing"]
                     if file and _within(Path(file).resolve(), res) and name.split(".")[0] not in stdlib_names})
    if needed:
        raise StandaloneError(f"{what}: the FMU's code imported {', '.join(needed)} during the traced "
                              f"simulation, outside the standard library and the FMU's vendored package; a "
                              f"standalone FMU carries only those (numpy and other installed packages are not "
                              f"bundled)")
    res = Path(resources).resolve()
    modules: dict[str, Optional[str]] = {}
    for name, info in sorted(ran["modules"].items()):
        file, origin = info["file"], info["origin"]
        if name == "__main__":
            continue  # the tracer itself
        if origin in ("built-in", "frozen") or not file:
            modules[name] = None
            continue
        path = Path(file).resolve()
        if _within(path, res):
            continue  # the FMU's own
        if any(_within(path, d) for d in _site_dirs()) or not _within(path, _stdlib()) and not _within(path, _dynload()):
            raise StandaloneError(f"{what}: the traced simulation imported {name!r} from {path}, outside the "
                                  f"standard library and the FMU's vendored package")
        modules[name] = str(path)
    return modules, list(ran["errors"]), lazy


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


def _resource_bytecode(unzipped: Path) -> dict[str, bytes]:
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


def _entry(name: str, mode: int = 0o644, compress: int = zipfile.ZIP_DEFLATED) -> zipfile.ZipInfo:
    info = zipfile.ZipInfo(name, ZIP_DATE)
    info.external_attr = (0o100000 | mode) << 16
    info.compress_type = compress
    return info


def stdlib_zip(modules: dict[str, Optional[str]], dest: Path) -> list[str]:
    """Write the zip of the standard-library modules (sources compiled) to dest, with the whole
    ``encodings`` package; returns the module names stored."""
    stdlib = _stdlib()
    files = {}
    for name, file in modules.items():
        if file and file.endswith(".py") and _within(Path(file), stdlib):
            files[name] = Path(file)
    for f in sorted((stdlib / "encodings").glob("*.py")):
        files.setdefault("encodings" + ("" if f.stem == "__init__" else "." + f.stem), f)
    with zipfile.ZipFile(dest, "w", zipfile.ZIP_STORED) as z:
        for name in sorted(files):
            rel = files[name].relative_to(stdlib).as_posix()
            z.writestr(_entry(rel[:-3] + ".pyc", compress=zipfile.ZIP_STORED),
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


@functools.lru_cache(maxsize=256)
def _ldd(binary: Path) -> dict[str, Optional[Path]]:
    """The shared libraries binary needs (soname -> resolved path), transitively, from ldd."""
    try:
        proc = subprocess.run(["ldd", str(binary)], capture_output=True, text=True, timeout=60)
    except OSError as exc:
        raise StandaloneError(f"running ldd on {binary} failed: {exc}") from None
    out = {}
    for line in proc.stdout.splitlines():
        m = re.match(r"\s*(\S+)\s+=>\s+(\S+)?", line)
        if m:
            out[m.group(1)] = Path(m.group(2)) if m.group(2) and m.group(2) != "not" else None
    return out


def _is_system(soname: str) -> bool:
    return soname.startswith(GLIBC) or soname.startswith(CXX)


def dependencies(binaries: list[Path]) -> list[tuple[str, Path]]:
    """(soname, path) of the non-glibc shared libraries the binaries need, each after the ones
    it needs itself (the shim loads them in this order)."""
    needs: dict[str, tuple[Path, set[str]]] = {}
    todo = [(None, b) for b in binaries]
    while todo:
        soname, path = todo.pop()
        deps = {n: p for n, p in _ldd(path).items() if not _is_system(n)}
        missing = [n for n, p in deps.items() if p is None]
        if missing:
            raise StandaloneError(f"{path} needs {', '.join(missing)}, which the loader cannot find here")
        if soname is not None:
            needs[soname] = (path, set(deps))
        todo += [(n, p) for n, p in deps.items() if n not in needs and n != soname]
    order: list[str] = []

    def visit(name: str, seen: tuple = ()) -> None:
        if name in order or name in seen:
            return
        for dep in sorted(needs[name][1]):
            if dep in needs:
                visit(dep, seen + (name,))
        order.append(name)

    for name in sorted(needs):
        visit(name)
    return [(n, needs[n][0]) for n in order]


_GLIBC_RE = re.compile(rb"GLIBC_(2\.[0-9]+(?:\.[0-9]+)?)\x00")
_GLIBCXX_RE = re.compile(rb"GLIBCXX_(3\.4(?:\.[0-9]+)*)\x00")


def _newest(data: bytes, pattern: re.Pattern) -> Optional[str]:
    found = {m.decode() for m in pattern.findall(data)}
    return max(found, key=lambda v: tuple(int(p) for p in v.split("."))) if found else None


def symbol_versions(blobs: list[bytes]) -> dict[str, Optional[str]]:
    """The newest GLIBC_ and GLIBCXX_ symbol versions the binaries ask for."""
    data = b"\x00".join(blobs)
    return {"glibc": _newest(data, _GLIBC_RE), "glibcxx": _newest(data, _GLIBCXX_RE)}


@functools.lru_cache(maxsize=64)
def _debian_copyright(path: Path) -> Optional[tuple[str, str]]:
    """(package, copyright text) of the Debian package that installed path, if any."""
    if shutil.which("dpkg") is None:
        return None
    candidates = []
    for p in (str(path), str(path.resolve())):  # with and without /usr (a merged /usr)
        candidates += [p, p[4:] if p.startswith("/usr/") else "/usr" + p]
    for candidate in dict.fromkeys(candidates):
        proc = subprocess.run(["dpkg", "-S", candidate], capture_output=True, text=True)
        if proc.returncode == 0 and ":" in proc.stdout:
            pkg = proc.stdout.split(":")[0].strip()
            doc = Path("/usr/share/doc") / pkg / "copyright"
            if doc.is_file():
                return pkg, doc.read_text(errors="replace")
    return None


def _library_license(library: str) -> tuple[str, str]:
    """(file name, text) of pythonfmu's (or pythonfmu3's) licence from its dist-info."""
    dist = importlib.metadata.distribution(library)
    for f in dist.files or ():
        if f.name.upper().startswith(("LICENSE", "LICENCE", "COPYING")):
            return f.name, Path(dist.locate_file(f)).read_text(errors="replace")
    raise StandaloneError(f"the licence file of {library} {dist.version} was not found in its dist-info")


def _cpython_license() -> str:
    for f in (_stdlib() / "LICENSE.txt", Path(sys.base_prefix) / "LICENSE.txt"):
        if f.is_file():
            return f.read_text(errors="replace")
    raise StandaloneError(f"CPython's LICENSE.txt was not found in {_stdlib()}")


# ------------------------------------------------------------------------------------------
# the up-to-date check

@functools.lru_cache(maxsize=1)
def builder_digest() -> str:
    """sha256 over what a standalone build is made from besides the FMU: this module, the
    tracer, the shim sources, the interpreter (version, libpython) and the C compiler."""
    h = hashlib.sha256()
    native = Path(nativehost.__file__).with_name("native")
    for f in [Path(__file__), TRACER, Path(nativehost.__file__), *sorted(native.glob("*"))]:
        h.update(f.name.encode() + b"\0" + f.read_bytes())
    rt = nativehost.discover_python()
    lib = rt.libpython
    h.update(repr((sys.version, str(lib), lib.stat().st_mtime_ns if lib else None,
                   nativehost.find_compiler())).encode())
    return h.hexdigest()


def read_info(fmu: Path) -> Optional[dict]:
    """The standalone record of an FMU (None when it is not a standalone build)."""
    try:
        with zipfile.ZipFile(fmu) as z:
            return json.loads(z.read(INFO))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None


def is_standalone(fmu: Path) -> bool:
    return read_info(fmu) is not None


def standalone_path(fmu: Path) -> Path:
    """Where the standalone form of the built FMU fmu goes: ``<its folder>/standalone/<name>``."""
    return Path(fmu).parent / FOLDER / Path(fmu).name


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


# ------------------------------------------------------------------------------------------
# the build

def _flavour(fmi: int) -> nativehost.Flavour:
    if fmi not in (2, 3):
        raise StandaloneError(f"FMI version {fmi}: expected 2 or 3")
    return nativehost.FMI2 if fmi == 2 else nativehost.FMI3


def config_header(preload: list[str], search: list[str]) -> str:
    """The ckc_shim_config.h of a standalone shim: the runtime folder and its files."""
    rt = nativehost.discover_python()
    c = nativehost._c_string
    items = ", ".join(c(p) for p in preload)
    paths = ", ".join(c(p) for p in search)
    return ("/* generated by ckc_fmu.export.standalone: the FMU's own Python runtime */\n"
            "#define CKC_STANDALONE 1\n"
            f"#define CKC_RUNTIME_DIR {c(runtime_dir())}\n"
            f"#define CKC_LIBPYTHON {c(runtime_dir() + '/' + rt.soname)}\n"
            f"#define CKC_LIBPYTHON_SONAME {c(rt.soname)}\n"
            f"#define CKC_PRELOAD {{{items + ', ' if items else ''}NULL}}\n"
            f"#define CKC_SEARCH_PATH {{{paths}, NULL}}\n")


@functools.lru_cache(maxsize=8)
def _shim(source: str, config: str, cc: Optional[str]) -> bytes:
    """The standalone shim compiled from native/source with the header config (the same for
    every FMU of one runtime: the shim finds its model identifier at run time)."""
    with tempfile.TemporaryDirectory(prefix="ckc_shim_") as tmp:
        out = Path(tmp) / "shim.so"
        nativehost.compile_shim(out, nativehost.discover_python(), cc, source, config=config)
        return out.read_bytes()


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
            modules, trace_errors, lazy = trace_modules(unzipped / "resources", what)
            files = _runtime_files(modules, tmp / "runtime")
            rdir = f"{plat}{runtime_dir()}/"
            shim = tmp / f"{mid}.so"
            shim.write_bytes(_shim(flavour.source, config_header(files["preload"], files["search"]), cc))
            versions = symbol_versions([p.read_bytes() for p in files["binaries"].values()]
                                       + [shim.read_bytes(), z.read(real)])
            licenses = _licenses(flavour.library, files["deps"])
            record = {
                "model_identifier": mid, "fmi": fmi, "source_sha256": source_hash, "builder": digest,
                "python": sys.version.split()[0], "runtime": rdir.rstrip("/"),
                "libpython": rt.soname, "stdlib_zip": files["search"][0],
                "stdlib_modules": files["zipped"], "extension_modules": sorted(files["extensions"]),
                "shared_libraries": [s for s, _p in files["deps"]],
                "requires": {"glibc": versions["glibc"], "glibcxx": versions["glibcxx"]},
                "build_machine": {"libc": " ".join(os.confstr("CS_GNU_LIBC_VERSION").split()[1:])
                                  if hasattr(os, "confstr") else None, "platform": sys.platform},
                "licenses": sorted(licenses), "trace_errors": trace_errors,
                "not_bundled_lazy_imports": lazy,
            }
            new = tmp / "new.fmu"
            with zipfile.ZipFile(new, "w", zipfile.ZIP_DEFLATED) as zout:
                for item in z.infolist():
                    if item.filename in (f"{plat}{mid}.so", nativehost.RECORD, INFO, RECORD) \
                            or item.filename.startswith((rdir, LICENSES)) or "/__pycache__/" in item.filename:
                        continue
                    zout.writestr(item, z.read(item.filename))
                zout.write(shim, f"{plat}{mid}.so")
                for rel, path in sorted(files["binaries"].items()):
                    zout.writestr(_entry(rdir + rel, 0o755 if path.suffix == ".so" or ".so." in path.name else 0o644),
                                  path.read_bytes())
                for name, data in _resource_bytecode(unzipped).items():
                    zout.writestr(_entry(name), data)
                for name, text in sorted(licenses.items()):
                    zout.writestr(_entry(LICENSES + name), text)
                zout.writestr(_entry(RECORD), _record_text(record, flavour))
                zout.writestr(_entry(INFO), json.dumps(record, indent=1))
            target.parent.mkdir(parents=True, exist_ok=True)
            partial = target.with_name(f".{target.name}.partial")
            shutil.move(str(new), str(partial))
            os.replace(partial, target)
    return target, True


def standalone_scenario(scenario, folder: Path, force: bool = False):
    """A copy of the validated scenario whose components run the standalone forms of their FMUs,
    written into folder (each distinct FMU once, under its own file name); for the system
    exports (``export-fmu``, ``export-ssp``, ``export-crosscheck`` with ``--standalone``)."""
    import dataclasses

    folder = Path(folder)
    made: dict[Path, Path] = {}
    components = []
    for c in scenario.components:
        src = Path(c.fmu).resolve()
        if src not in made:
            taken = {p.name for p in made.values()}
            dest = folder / (src.name if src.name not in taken else f"{len(made)}/{src.name}")
            fmi = 3 if str(c.fmi_version).startswith("3") else 2
            made[src] = make_standalone(src, dest, fmi=fmi, force=force)[0]
        components.append(dataclasses.replace(c, fmu=made[src]))
    return dataclasses.replace(scenario, components=tuple(components))


def _runtime_files(modules: dict[str, Optional[str]], folder: Path) -> dict:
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
        if file and _within(Path(file), _dynload()):
            dest = folder / Path(file).name
            _strip(Path(file), dest)
            binaries[f"{dyn_rel}/{Path(file).name}"] = dest
            extensions[name] = Path(file)
    deps = dependencies([rt.libpython, *extensions.values()])
    preload = []
    for soname, path in deps:
        dest = folder / soname
        _strip(path, dest)
        binaries[f"lib/deps/{soname}"] = dest
        preload.append(f"lib/deps/{soname}")
    return {"binaries": binaries, "preload": preload, "search": [zip_rel, dyn_rel], "zipped": zipped,
            "extensions": extensions, "deps": deps}


def _licenses(library: str, deps: list[tuple[str, Path]]) -> dict[str, str]:
    out = {"CPython-LICENSE.txt": _cpython_license()}
    name, text = _library_license(library)
    out[f"{library}-{name}"] = text
    for soname, path in deps:
        found = _debian_copyright(path)
        if found:
            pkg, text = found
            out[f"{pkg}-copyright.txt"] = text
        else:
            out[f"{soname}-NOTICE.txt"] = (f"{soname} ({path}) was bundled from the build machine; its licence "
                                           f"text was not found there (no Debian package owns it).\n")
    return out


def _record_text(r: dict, flavour: nativehost.Flavour) -> str:
    req = r["requires"]
    cxx = f", libstdc++ with GLIBCXX_{req['glibcxx']}" if req.get("glibcxx") else ""
    return (f"A standalone FMU: it carries the Python runtime its code needs.\n\n"
            f"binaries/{flavour.platform}/{r['model_identifier']}.so is a loader shim built by ckc-fmu; "
            f"{flavour.library}'s binary\nis {r['model_identifier']}{nativehost.REAL_SUFFIX} beside it. In a "
            f"host that is not a Python process the shim starts\nthe FMU's own CPython {r['python']} from "
            f"{r['runtime']}/ (isolated: that folder's modules only,\nno PYTHONPATH/PYTHONHOME, no user site, "
            f"no site-packages). In a Python {version()} host the\nhost's interpreter runs the FMU's code; a host "
            f"running another Python version is refused\nat instantiation with a message naming both.\n\n"
            f"The target machine needs: Linux x86_64, glibc {req['glibc']} or newer{cxx}\n"
            f"(built on {r['build_machine']['libc'] or 'an unknown C library'}).\n\n"
            f"Bundled:\n"
            f"  {r['runtime']}/{r['libpython']} (stripped)\n"
            f"  {r['runtime']}/{r['stdlib_zip']}: {len(r['stdlib_modules'])} standard-library modules, compiled\n"
            f"  extension modules: {', '.join(r['extension_modules']) or 'none'}\n"
            f"  shared libraries: {', '.join(r['shared_libraries']) or 'none'}\n"
            + "".join(f"  not bundled: {top}, imported only inside functions of {', '.join(by)} that the FMU\n"
                      f"    does not call while it simulates (calling one would raise ImportError)\n"
                      for top, by in r["not_bundled_lazy_imports"].items())
            + "\n"
            f"Licences (documentation/licenses/): {', '.join(r['licenses'])}. The extension modules\n"
            f"that embed third-party code (pyexpat: expat; _decimal: libmpdec; the hash modules: HACL*)\n"
            f"are under the terms CPython distributes them with (its documentation, \"History and License\").\n")
