"""Where FMUs are built, and the lock that keeps parallel runs from racing one build.

A build folder holds the FMI 2.0 builds; each other FMI version's builds are in a sub-folder
of it (:attr:`.builder.Builder.subdir`: ``fmi3/``).
"""
from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Iterator

from ... import __version__, bundled

#: the environment variable that chooses the default build folder
BUILD_DIR_VARIABLE = "CKC_FMU_BUILD_DIR"


def default_build_dir() -> Path:
    """Where FMUs are built unless a folder is given: ``$CKC_FMU_BUILD_DIR`` if set; else in a
    clone ``<repo>/fmus/build`` (git-ignored), and installed from a wheel (the package folder
    is no place for builds) the per-user cache ``${XDG_CACHE_HOME:-~/.cache}/ckc-fmu/<version>/fmus``."""
    chosen = os.environ.get(BUILD_DIR_VARIABLE)
    if chosen:
        return Path(chosen).expanduser()
    if bundled.in_clone():
        return bundled.adapters_dir() / "build"
    return bundled.user_cache_dir() / __version__ / "fmus"


@contextlib.contextmanager
def build_lock(build_dir: Path) -> Iterator[None]:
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
