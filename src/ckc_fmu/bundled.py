"""Where the files shipped with ckc-fmu are: the FMU adapter scripts, the scenarios and the sweeps.

Installed from a wheel, they are package data under ``ckc_fmu/_bundled/fmus``,
``ckc_fmu/_bundled/scenarios`` and ``ckc_fmu/_bundled/sweeps`` (pyproject maps the
repository's top-level ``fmus/``, ``scenarios/`` and ``sweeps/`` there). In a clone (an editable install) they are those top-level folders
themselves. Standard library only: every layer may import this module.
"""
from __future__ import annotations

import os
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
_WHEEL = PACKAGE_DIR / "_bundled"
_CLONE = PACKAGE_DIR.parents[1]


def _find(name: str) -> Path:
    inside = _WHEEL / name
    return inside if inside.is_dir() else _CLONE / name


def adapters_dir() -> Path:
    """The folder of the FMU adapter scripts and their shared glue (``fmu_glue.py``)."""
    return _find("fmus")


def scenarios_dir() -> Path:
    """The folder of the bundled scenario files (``*.toml``)."""
    return _find("scenarios")


def scenario_files() -> dict[str, Path]:
    """The bundled scenario files by name (the file name without ``.toml``), sorted by name."""
    return {p.stem: p for p in sorted(scenarios_dir().glob("*.toml"))}


def sweeps_dir() -> Path:
    """The folder of the bundled sweep files (``*.toml``; their ``scenario = "../scenarios/..."``
    finds the bundled scenarios in a wheel as in a clone)."""
    return _find("sweeps")


def sweep_files() -> dict[str, Path]:
    """The bundled sweep files by name (the file name without ``.toml``), sorted by name."""
    return {p.stem: p for p in sorted(sweeps_dir().glob("*.toml"))}


def in_clone() -> bool:
    """True when running from a clone of the repository (the adapters are not package data)."""
    return not (_WHEEL / "fmus").is_dir()


def user_cache_dir() -> Path:
    """``${XDG_CACHE_HOME:-~/.cache}/ckc-fmu`` (a relative XDG_CACHE_HOME is invalid per the XDG
    spec and ignored): where an installed package builds FMUs and every run caches them."""
    base = Path(os.environ.get("XDG_CACHE_HOME") or "~/.cache").expanduser()
    if not base.is_absolute():
        base = Path("~/.cache").expanduser()
    return base / "ckc-fmu"
