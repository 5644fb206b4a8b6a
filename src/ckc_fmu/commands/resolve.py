"""Model names in scenarios (``fmu = "CkcPlant"``) resolved to built FMUs, built on demand.

The co-simulation layer builds nothing: :func:`ckc_fmu.cosim.scenario.load` takes a
``resolve_model(name, where) -> Path`` from its caller, and the commands pass
:func:`resolve_model`.
"""
from __future__ import annotations

from pathlib import Path

from ..core.errors import CkcError, InputError, RunError
from ..core.interfaces import REGISTRY


def resolve_model(name: str, where: str) -> Path:
    """The built FMU of model ``name`` in the default build folder, built first if missing or
    out of date (an up-to-date one is kept: a few ms), under a file lock so that runs in
    parallel do not race a build. InputError (naming ``where``) for an unknown name,
    RunError when the build fails."""
    if name not in REGISTRY:
        raise InputError(f"{where}: unknown FMU model {name!r}; expected a built model name "
                         f"({', '.join(sorted(REGISTRY))}) or a path ending in .fmu")
    from ..export import fmubuild

    try:
        build_dir = Path(fmubuild.default_build_dir())
        build_dir.mkdir(parents=True, exist_ok=True)
        with open(build_dir / ".build.lock", "w") as lock:
            _lock(lock)
            return Path(fmubuild.build_all(names=[name])[name])
    except CkcError:
        raise
    except Exception as exc:
        raise RunError(f"{where}: building FMU {name} failed: {exc}") from None


def _lock(file) -> None:
    """An exclusive lock on an open file, held until it is closed (POSIX; elsewhere none)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        return
    fcntl.flock(file, fcntl.LOCK_EX)
