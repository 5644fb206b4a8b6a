"""FMUs that load in FMI hosts which are not Python processes (C/C++ importers, Simulink,
OMSimulator).

The problem. pythonfmu's Linux binary calls the Python C API but does not link libpython.
Inside a Python process (fmpy, PyFMI, libcosimpy) the symbols are already present; a C
host's ``dlopen(binary, RTLD_LOCAL)`` fails with ``undefined symbol: _Py_NoneStruct``.
Loading libpython first is not enough either: it must be loaded with *global* symbol
visibility, because the interpreter's own C extension modules (``math``, numpy) do not link
libpython and resolve its symbols from the global scope; and an interpreter started inside
a host whose executable is not Python cannot find its standard library or site-packages.

The fix, applied at build time by :func:`make_native_loadable`. The FMU's
``binaries/linux64/<id>.so`` becomes a small C shim (``native/fmi2_python_shim.c``),
compiled with the system C compiler against the build-time interpreter's headers, and
pythonfmu's binary is kept beside it as ``<id>_pythonfmu.so``. On the first
``fmi2Instantiate`` the shim loads the build-time libpython with ``RTLD_NOW | RTLD_GLOBAL``,
starts the interpreter from an isolated configuration naming the build-time executable
(so a virtual environment is found through ``pyvenv.cfg``), adds the recorded
site-packages directories, releases the GIL and forwards every ``fmi2*`` call to
pythonfmu's binary. In a host that already is a Python process the shim loads nothing and
uses the host's interpreter, so Python hosts behave exactly as before; a host running another
Python version (major.minor) is refused at instantiation with a message naming both.
:mod:`ckc_fmu.export.standalone.shim` compiles the same shim with its own configuration header
(:func:`compile_shim`'s ``config``) to start the FMU's own runtime instead.

The target machine therefore needs the same Python (same path, same minor version, shared
libpython) and the packages the FMU imports (numpy) in the recorded site-packages;
``documentation/native_host.txt`` inside the FMU records them.

When no C compiler, no Python headers or no shared libpython exist, the FMU is left as
pythonfmu built it (it still runs in Python hosts) and a :class:`NativeHostWarning` says
why; ``strict=True`` turns that into an error.
"""
from __future__ import annotations

import dataclasses
import functools
import os
import shutil
import site
import subprocess
import sys
import sysconfig
import tempfile
import warnings
import zipfile
from importlib import resources
from pathlib import Path
from xml.etree import ElementTree

from ..core.errors import CkcError

#: platform folder of the FMU binaries the shim replaces
PLATFORM = "linux64"
#: suffix of pythonfmu's original binary inside the patched FMU: <id>_pythonfmu.so
REAL_SUFFIX = "_pythonfmu.so"
#: the record of the interpreter an FMU needs, inside the patched FMU
RECORD = "documentation/native_host.txt"
SHIM_SOURCE = "fmi2_python_shim.c"
#: the FMI 3.0 shim (pythonfmu3 FMUs) and the loader both shims include
SHIM3_SOURCE = "fmi3_python_shim.c"
SHIM_LOADER = "python_shim_loader.h"


@dataclasses.dataclass(frozen=True)
class Flavour:
    """What differs between the FMI versions' shims: the binaries' platform folder, the shim
    source, a symbol that marks the library's binary, and the library's name."""

    platform: str
    source: str
    marker: bytes
    library: str


FMI2 = Flavour(PLATFORM, SHIM_SOURCE, b"fmi2Instantiate", "pythonfmu")
FMI3 = Flavour("x86_64-linux", SHIM3_SOURCE, b"fmi3InstantiateCoSimulation", "pythonfmu3")


class NativeHostWarning(UserWarning):
    """The FMU could not be made loadable in non-Python hosts (it still runs in Python hosts)."""


class NativeHostError(CkcError):
    """Making an FMU loadable in non-Python hosts failed (raised only with strict=True)."""


@dataclasses.dataclass(frozen=True)
class PythonRuntime:
    """The interpreter an FMU built in this process needs on the target machine.

    executable : str      sys.executable (a virtual environment's python is kept as is)
    version : str         "3.11"
    libpython : Path|None the shared libpython to load, or None when none exists
    soname : str          its soname, tried through the loader's search path as a fallback
    include_dir : Path|None  directory of Python.h (needed at build time only)
    site_dirs : tuple[str, ...]  site-packages directories added to sys.path in the host
    shared : bool         whether the interpreter itself was built with --enable-shared
    """

    executable: str
    version: str
    libpython: Path | None
    soname: str
    include_dir: Path | None
    site_dirs: tuple[str, ...]
    shared: bool

    def problems(self) -> list[str]:
        """Why the shim cannot be built for this interpreter (empty when it can)."""
        out = []
        if self.libpython is None:
            how = ("is built without --enable-shared" if not self.shared
                   else "reports a shared libpython that does not exist")
            out.append(f"the interpreter {self.executable} {how} and no shared libpython{self.version} "
                       f"was found (install it, e.g. Debian's libpython{self.version} package, or use a "
                       f"Python built with --enable-shared, e.g. pyenv with "
                       f"PYTHON_CONFIGURE_OPTS=--enable-shared)")
        if self.include_dir is None:
            out.append(f"the Python headers (Python.h) of {self.executable} are missing (install the "
                       f"development package, e.g. Debian's python{self.version}-dev)")
        return out


def _find_libpython(version: str) -> tuple[Path | None, str, bool]:
    """(path of the shared libpython or None, its soname, interpreter built shared)."""
    cv = sysconfig.get_config_var
    shared = bool(cv("Py_ENABLE_SHARED"))
    abiflags = getattr(sys, "abiflags", "") or ""
    soname = cv("INSTSONAME") or f"libpython{version}{abiflags}.so.1.0"
    if not soname.endswith(".so") and ".so" not in soname:  # static builds report a .a
        soname = f"libpython{version}{abiflags}.so.1.0"
    names = [n for n in (soname, cv("LDLIBRARY") or "", f"libpython{version}{abiflags}.so") if ".so" in n]
    libdir = cv("LIBDIR") or ""
    dirs = [d for d in (libdir, os.path.join(libdir, cv("MULTIARCH") or ""),
                        os.path.join(sys.base_prefix, "lib")) if d]
    for d in dirs:
        for n in names:
            p = Path(d) / n
            if p.is_file():
                return p.resolve(), soname, shared
    return None, soname, shared


def discover_python() -> PythonRuntime:
    """Describe the running interpreter: where its libpython, headers and packages are."""
    version = f"{sys.version_info.major}.{sys.version_info.minor}"
    lib, soname, shared = _find_libpython(version)
    inc = sysconfig.get_config_var("INCLUDEPY") or sysconfig.get_paths().get("include", "")
    include = Path(inc) if inc and (Path(inc) / "Python.h").is_file() else None
    dirs = []
    for d in [*site.getsitepackages(), sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]]:
        if d not in dirs and os.path.isdir(d):
            dirs.append(d)
    return PythonRuntime(executable=_executable(version), version=version, libpython=lib, soname=soname,
                         include_dir=include, site_dirs=tuple(dirs), shared=shared)


def _executable(version: str) -> str:
    """sys.executable under one name: ``python``, ``python3`` and ``python3.11`` of one folder
    that are the same interpreter are one executable for the shim (the ``ckc-fmu`` script runs
    ``python3``, ``python -m ckc_fmu`` runs ``python``; the FMU built by one is the other's)."""
    exe = Path(sys.executable)
    for name in (f"python{version}", "python3", "python"):
        candidate = exe.with_name(name)
        if candidate.exists() and os.path.realpath(candidate) == os.path.realpath(exe):
            return str(candidate)
    return str(exe)


def find_compiler() -> str | None:
    """The system C compiler: $CC if set, else the first of cc, gcc, clang on PATH."""
    cc = os.environ.get("CC")
    if cc:
        return shutil.which(cc.split()[0]) and cc
    for name in ("cc", "gcc", "clang"):
        path = shutil.which(name)
        if path:
            return path
    return None


def c_string(text: str) -> str:
    """A C string literal of the UTF-8 bytes of text (octal escapes outside printable ASCII)."""
    out = []
    for b in text.encode("utf-8"):
        c = chr(b)
        if c in '"\\':
            out.append("\\" + c)
        elif 32 <= b < 127 and c != "?":
            out.append(c)
        else:
            out.append(f"\\{b:03o}")
    return '"' + "".join(out) + '"'


def config_header(rt: PythonRuntime) -> str:
    """The generated ckc_shim_config.h for runtime rt."""
    sites = ", ".join(c_string(repr(d)) for d in rt.site_dirs)
    return ("/* generated by ckc_fmu.export.nativehost: the build-time Python interpreter */\n"
            f"#define CKC_LIBPYTHON {c_string(str(rt.libpython))}\n"
            f"#define CKC_LIBPYTHON_SONAME {c_string(rt.soname)}\n"
            f"#define CKC_EXECUTABLE {c_string(rt.executable)}\n"
            f"#define CKC_SITE_DIRS {{{sites + ', ' if sites else ''}NULL}}\n")


def compile_shim(out: Path, rt: PythonRuntime | None = None, cc: str | None = None,
                 source: str = SHIM_SOURCE, config: str | None = None) -> Path:
    """Compile the loader shim ``source`` (a file of native/) for runtime rt (default: this
    interpreter) into file out; ``config`` is the text of its ``ckc_shim_config.h`` (default
    :func:`config_header` of rt; a standalone build passes its own).

    Raises NativeHostError when there is no compiler, no libpython, no headers, or the
    compilation fails.
    """
    rt = rt or discover_python()
    cc = cc or find_compiler()
    problems = rt.problems()
    if cc is None:
        problems.append("no C compiler was found (set CC, or install gcc or clang)")
    elif shutil.which(cc.split()[0]) is None:
        problems.append(f"the C compiler {cc!r} was not found")
    if problems:
        raise NativeHostError("; ".join(problems))
    native = resources.files("ckc_fmu.export").joinpath("native")
    with tempfile.TemporaryDirectory(prefix="ckc_shim_") as tmp:
        tmpd = Path(tmp)
        (tmpd / "ckc_shim_config.h").write_text(config if config is not None else config_header(rt),
                                                encoding="ascii")
        for name in (source, SHIM_LOADER):
            (tmpd / name).write_text(native.joinpath(name).read_text(encoding="utf-8"), encoding="utf-8")
        c_file = tmpd / source
        cmd = [*cc.split(), "-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-Wall",
               f"-I{tmpd}", f"-I{rt.include_dir}", str(c_file), "-o", str(out),
               "-Wl,-z,defs", "-ldl", "-lpthread"]
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        except (OSError, subprocess.TimeoutExpired) as exc:
            raise NativeHostError(f"running the C compiler failed ({' '.join(cmd)}): {exc}") from exc
        if proc.returncode != 0:
            raise NativeHostError(f"compiling the native-host shim failed ({' '.join(cmd)}):\n"
                                  f"{proc.stderr.strip()}")
    return out


def model_identifier(fmu: zipfile.ZipFile) -> str:
    """The co-simulation (else the model-exchange) modelIdentifier of an FMU archive."""
    root = ElementTree.fromstring(fmu.read("modelDescription.xml"))
    kind = root.find("CoSimulation")
    if kind is None:
        kind = root.find("ModelExchange")
    if kind is None:
        raise NativeHostError("the FMU has no CoSimulation or ModelExchange element in modelDescription.xml")
    return kind.get("modelIdentifier")


def is_native_loadable(fmu_path: Path, flavour: Flavour = FMI2) -> bool:
    """Whether fmu_path already carries the shim (and pythonfmu's binary beside it)."""
    with zipfile.ZipFile(fmu_path) as z:
        mid = model_identifier(z)
        return f"binaries/{flavour.platform}/{mid}{REAL_SUFFIX}" in z.namelist()


def _record(rt: PythonRuntime, mid: str, flavour: Flavour = FMI2) -> str:
    sites = "\n".join(f"  {d}" for d in rt.site_dirs)
    lib, where = flavour.library, flavour.platform
    return (f"This FMU runs Python code through {lib}.\n\n"
            f"binaries/{where}/{mid}.so is a loader shim built by ckc-fmu; {lib}'s binary is\n"
            f"binaries/{where}/{mid}{REAL_SUFFIX}. In a host that is not a Python process the shim\n"
            f"loads this interpreter with global symbols and starts it:\n\n"
            f"  Python {rt.version} ({sys.version.split()[0]} at build time)\n"
            f"  executable: {rt.executable}\n"
            f"  libpython:  {rt.libpython} (soname {rt.soname})\n"
            f"  site directories added to sys.path:\n{sites}\n\n"
            f"The target machine needs this interpreter at these paths, with the packages the\n"
            f"FMU imports (numpy). In a Python host (fmpy, PyFMI, libcosimpy) the host's own\n"
            f"interpreter is used instead.\n")


def make_native_loadable(fmu_path: Path, *, strict: bool = False, cc: str | None = None,
                         flavour: Flavour = FMI2) -> bool:
    """Rewrite the FMU at fmu_path so that non-Python FMI hosts can load it on Linux.

    Returns True when the FMU was patched. When the shim cannot be built (no compiler,
    no shared libpython, no headers) the FMU is left unchanged, a NativeHostWarning names
    the reason and False is returned; with strict=True a NativeHostError is raised instead.
    Applying it twice is harmless (the shim is replaced, pythonfmu's binary kept).
    """
    fmu_path = Path(fmu_path)
    if not sys.platform.startswith("linux"):
        msg = f"{fmu_path.name}: the native-host shim is built on Linux only (this is {sys.platform})"
        if strict:
            raise NativeHostError(msg)
        warnings.warn(msg, NativeHostWarning, stacklevel=2)
        return False
    with zipfile.ZipFile(fmu_path) as z:
        mid = model_identifier(z)
        names = z.namelist()
        binary = f"binaries/{flavour.platform}/{mid}.so"
        real = f"binaries/{flavour.platform}/{mid}{REAL_SUFFIX}"
        if binary not in names:
            raise NativeHostError(f"{fmu_path}: no {binary} in the FMU")
        original = z.read(real if real in names else binary)
        if b"PyGILState_Ensure" not in original or flavour.marker not in original:
            raise NativeHostError(f"{fmu_path}: {binary} is not a {flavour.library} binary (it does not call "
                                  f"the Python C API); only {flavour.library} FMUs need the native-host shim")
        rt = discover_python()
        with tempfile.TemporaryDirectory(prefix="ckc_native_") as tmp:
            shim = Path(tmp) / f"{mid}.so"
            try:
                compile_shim(shim, rt, cc, flavour.source)
            except NativeHostError as exc:
                if strict:
                    raise
                warnings.warn(f"{fmu_path.name} will load in Python hosts only: {exc}",
                              NativeHostWarning, stacklevel=2)
                return False
            new = Path(tmp) / "new.fmu"
            with zipfile.ZipFile(new, "w", zipfile.ZIP_DEFLATED) as out:
                for info in z.infolist():
                    if info.filename in (real, RECORD):
                        continue
                    data = z.read(info.filename)
                    if info.filename == binary:
                        # pythonfmu's binary (or, when re-applied, the old shim: keep the real one)
                        if real in names:
                            out.writestr(real, z.read(real))
                        else:
                            out.writestr(real, data)
                        out.write(shim, binary)
                        continue
                    out.writestr(info, data)
                out.writestr(RECORD, _record(rt, mid, flavour))
            z.close()  # the new archive is complete: replace the old one
            shutil.move(str(new), str(fmu_path))
    return True


def shim_inputs(flavour: Flavour = FMI2) -> tuple[list[str], dict[str, str]]:
    """What the shim step of ``flavour`` adds to an FMU build's inputs: its files (paths inside
    the ckc_fmu package folder: this module, the shim source and the loader it includes) and its
    values: the interpreter the shim loads, the Python version the FMU's record names, and the
    C compiler."""
    files = ["export/nativehost.py", f"export/native/{flavour.source}", f"export/native/{SHIM_LOADER}"]
    return files, {"interpreter": _runtime_repr(sys.executable, sys.prefix), "python": sys.version,
                   "compiler": str(find_compiler())}


@functools.lru_cache(maxsize=4)
def _runtime_repr(executable: str, prefix: str) -> str:
    """repr(discover_python()), once per interpreter (its cost, about 2 ms, is most of an
    up-to-date check)."""
    return repr(discover_python())
