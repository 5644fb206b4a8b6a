"""The build interpreter as a standalone FMU's runtime is made from it: its version and the
runtime folder's name, where its standard library, extension modules and installed packages
live; and the error every step of a standalone build raises."""
from __future__ import annotations

import sys
import sysconfig
from pathlib import Path

from ...core.errors import CkcError


class StandaloneError(CkcError):
    """A standalone FMU cannot be made (a module outside the standard library, no strip, ...)."""


def version() -> str:
    return f"{sys.version_info.major}.{sys.version_info.minor}"


def runtime_dir() -> str:
    """The runtime's folder name beside the FMU's binary: ``python3.11``."""
    return f"python{version()}"


def stdlib_dir() -> Path:
    return Path(sysconfig.get_paths()["stdlib"]).resolve()


def dynload_dir() -> Path:
    return Path(sysconfig.get_config_var("DESTSHARED") or stdlib_dir() / "lib-dynload").resolve()


def site_dirs() -> list[Path]:
    paths = sysconfig.get_paths()
    return [Path(paths[k]).resolve() for k in ("purelib", "platlib")]


def within(path: Path, folder: Path) -> bool:
    try:
        path.relative_to(folder)
        return True
    except ValueError:
        return False
