"""What an FMU's Python code imports outside its own resources: the two passes of
``tracer.py`` (run as a script by the build interpreter, ``python -I -S``: nothing but the
standard library and the FMU's resources is importable), (1) :mod:`modulefinder` over the
FMU's own Python (its script, its vendored ``ckc_core_<hash>`` package, the library's Python
package in ``resources/``), following the imports out of those modules, function-local ones
included; (2) a fresh interpreter that imports those, instantiates the FMU's slave class as
pythonfmu's binary does and runs a short simulation (initialization, steps, the FMU state saved
and restored) while ``sys.modules`` records what was imported. StandaloneError names the module
and the FMU modules importing it when the FMU's code imports anything outside the standard
library and its vendored packages (numpy included).
"""
from __future__ import annotations

import ast
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Optional

from .interpreter import StandaloneError, dynload_dir, site_dirs, stdlib_dir, within

#: the tracer script, run by the build interpreter (never imported)
TRACER = Path(__file__).with_name("tracer.py")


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
            if top not in stdlib_names or (path and any(within(path, d) for d in site_dirs())):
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
                     if file and within(Path(file).resolve(), res) and name.split(".")[0] not in stdlib_names})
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
        if within(path, res):
            continue  # the FMU's own
        if any(within(path, d) for d in site_dirs()) \
                or not within(path, stdlib_dir()) and not within(path, dynload_dir()):
            raise StandaloneError(f"{what}: the traced simulation imported {name!r} from {path}, outside the "
                                  f"standard library and the FMU's vendored package")
        modules[name] = str(path)
    return modules, list(ran["errors"]), lazy
