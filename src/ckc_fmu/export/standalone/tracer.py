"""What a pythonfmu FMU's Python code imports: run by :mod:`ckc_fmu.export.standalone.imports` as a
script (never imported) with the build interpreter in isolated mode without site
(``python -I -S tracer.py MODE RESOURCES OUT``), so that only the standard library
and the FMU's own ``resources/`` folder are importable, as in the standalone runtime.

``static``: :mod:`modulefinder` over every module in ``resources/`` (the FMU's script, its
vendored package, the library's Python package), following imports *out of* those modules
only (function-local ones included), not into the standard library. OUT gets the modules they
name, each with the FMU modules that import it and where it was found (``None``: not found),
and which top-level names each FMU module imports eagerly (outside any function).

``run``: a fresh interpreter imports the modules the static pass found in the standard
library, then instantiates the FMU's slave class as pythonfmu's binary does and runs a short
simulation through the methods the binary calls (setup, initialization, outputs read, steps,
the FMU state saved, serialized and restored, terminate). OUT gets every module then in
``sys.modules`` with its file and spec origin, the calls that raised, and every import that
no finder could satisfy with the file of the code that asked for it.

OUT is written as a Python literal (read with ``ast.literal_eval``). This file imports only
``sys`` at the top, so the ``run`` trace holds what the interpreter needs at start-up and
what the FMU's code imports, nothing of the tracer's own.
"""
import sys


def _module_names(resources):
    """Dotted names of the modules under resources (packages by their __init__.py)."""
    import os

    out = []
    for folder, dirs, files in os.walk(resources):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        rel = os.path.relpath(folder, resources)
        parts = [] if rel == "." else rel.split(os.sep)
        if parts and "__init__.py" not in files:
            dirs[:] = []  # not a package: its modules are not importable by name
            continue
        for f in sorted(files):
            if f.endswith(".py"):
                stem = f[:-3]
                out.append(".".join(parts if stem == "__init__" else parts + [stem]))
    return [n for n in out if n]


def static(resources, out):
    import modulefinder
    import os

    resources = os.path.realpath(resources)

    def inside(path):
        return bool(path) and os.path.realpath(path).startswith(resources + os.sep)

    importers = {}  # top-level name imported absolutely by an FMU module -> those modules

    class Finder(modulefinder.ModuleFinder):
        """A ModuleFinder that scans the FMU's own modules only."""

        def load_module(self, fqname, fp, pathname, file_info):
            if pathname and not inside(pathname) and file_info[2] != modulefinder._PKG_DIRECTORY:
                m = self.add_module(fqname)  # found, not scanned
                m.__file__ = pathname
                return m
            return super().load_module(fqname, fp, pathname, file_info)

        def import_hook(self, name, caller=None, fromlist=None, level=-1):
            if caller is not None and inside(caller.__file__) and level <= 0:
                importers.setdefault(name.split(".")[0], set()).add(caller.__name__)
            return super().import_hook(name, caller, fromlist, level)

    finder = Finder(path=[resources] + sys.path)
    for name in _module_names(resources):
        try:
            finder.import_hook(name)
        except ImportError:
            pass
    ours = {n for n, m in finder.modules.items() if inside(m.__file__)}
    found = {n: m.__file__ for n, m in finder.modules.items() if n not in ours}
    for name, callers in finder.badmodules.items():  # imports that were not found
        if any(c in ours for c in callers) and name.split(".")[0] not in {n.split(".")[0] for n in ours}:
            found.setdefault(name, None)
    by = {n: sorted(importers.get(n.split(".")[0], ())) for n in found}
    with open(out, "w") as f:
        f.write(repr({"modules": found, "importers": by, "fmu_modules": sorted(ours),
                      "eager": _eager_imports({n: finder.modules[n].__file__ for n in ours})}))


def _eager_imports(files):
    """Top-level names the FMU modules (name -> file) import when they are imported: at module
    or class level, not inside a function (a function-local import runs only when called)."""
    import ast

    eager = {}

    def visit(node, module):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                continue
            names = []
            if isinstance(child, ast.Import):
                names = [a.name for a in child.names]
            elif isinstance(child, ast.ImportFrom) and not child.level and child.module:
                names = [child.module]
            for n in names:
                eager.setdefault(n.split(".")[0], set()).add(module)
            visit(child, module)

    for module, file in files.items():
        if file and file.endswith(".py"):
            with open(file, "rb") as f:
                visit(ast.parse(f.read(), file), module)
    return {k: sorted(v) for k, v in eager.items()}


def _slave_class(module):
    bases = {"Fmi2Slave", "Fmi3Slave", "Fmi3SlaveBase"}
    for value in vars(module).values():
        if (isinstance(value, type) and value.__module__ == module.__name__
                and any(b.__name__ in bases for b in value.__mro__[1:])):
            return value
    raise LookupError(f"no pythonfmu slave class in {module.__name__}")


def run(resources, out, imports, steps=10, h=0.001):
    errors = []

    def call(what, f, *args):
        try:
            return f(*args)
        except BaseException as exc:  # noqa: BLE001 - a failing call is recorded, not fatal
            errors.append(f"{what}: {type(exc).__name__}: {exc}")
            return None

    missing = []  # (module name, file of the code importing it) of every import not found

    class Missing:
        """The last finder on sys.meta_path: asked only for modules no other finder has."""

        @staticmethod
        def find_spec(name, path=None, target=None):
            frame = sys._getframe(1)
            while frame is not None and frame.f_code.co_filename.startswith("<frozen"):
                frame = frame.f_back
            missing.append((name, frame.f_code.co_filename if frame is not None else None))
            return None

    sys.meta_path.append(Missing)
    for name in imports:
        call(f"import {name}", __import__, name)
    sys.path.insert(0, resources)
    with open(resources + "/slavemodule.txt") as f:
        module_name = f.readline().strip()
    __import__(module_name)
    cls = _slave_class(sys.modules[module_name])
    inst = cls(instance_name="ckc_trace", resources=resources, visible=False, logger=None)
    getter = "get_real" if hasattr(inst, "get_real") else "get_float64"
    kind = "Real" if getter == "get_real" else "Float64"
    reals = [vr for vr, v in inst.vars.items() if type(v).__name__ == kind]
    call("_get_log_queue", inst._get_log_queue)
    call("setup_experiment", inst.setup_experiment, 0.0)
    call("enter_initialization_mode", inst.enter_initialization_mode)
    call("exit_initialization_mode", inst.exit_initialization_mode)
    for name in ("get_number_of_continuous_states", "get_continuous_states", "get_derivatives",
                 "get_number_of_event_indicators", "get_event_indicators"):
        if hasattr(inst, name):
            call(name, getattr(inst, name))
    for k in range(steps):
        call(getter, getattr(inst, getter), reals)
        if call("do_step", inst.do_step, k * h, h) is None and errors:
            break
    state = call("_get_fmu_state", inst._get_fmu_state)
    if state is not None:
        data = call("_fmu_state_to_bytes", cls._fmu_state_to_bytes, state)
        if data is not None:
            back = call("_fmu_state_from_bytes", cls._fmu_state_from_bytes, data)
            call("_set_fmu_state", inst._set_fmu_state, back if back is not None else state)
    call("terminate", inst.terminate)
    call("_get_log_queue", inst._get_log_queue)
    modules = {}
    for name, mod in list(sys.modules.items()):
        spec = getattr(mod, "__spec__", None)
        modules[name] = {"file": getattr(mod, "__file__", None), "origin": getattr(spec, "origin", None)}
    with open(out, "w") as f:
        f.write(repr({"modules": modules, "errors": errors, "missing": missing}))


if __name__ == "__main__":
    mode, resources, out = sys.argv[1:4]
    if mode == "static":
        static(resources, out)
    else:
        run(resources, out, [n for n in sys.argv[4].split(",") if n])
