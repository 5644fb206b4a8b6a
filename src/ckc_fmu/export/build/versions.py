"""The FMI versions that can be built, and the choice among them the commands make.

:data:`BUILDERS` is the table of builders by FMI major version; adding a version is one builder
module (like :mod:`.v3`) and one entry here. The commands only call this module: they parse a
``--fmi`` option (:func:`parse_fmi`, :func:`parse_one`), ask what can be built here
(:func:`buildable`) and get the builders (:func:`select`, :func:`builder`), and a scenario's
model names resolve to builds through :func:`resolve_model`.
"""
from __future__ import annotations

from pathlib import Path
from typing import Iterable, Optional

from ...core.errors import CkcError, InputError, RunError
from . import v2, v3
from .builder import Builder
from .folder import build_lock, default_build_dir

#: the builder of each FMI major version
BUILDERS: dict[int, Builder] = {2: v2.BUILDER, 3: v3.BUILDER}
#: the version of FMUs named by model name when none is asked for
DEFAULT_FMI = 2


def _either(choices: Iterable[str]) -> str:
    *first, last = list(choices)
    return f"{', '.join(first)} or {last}" if first else last


def parse_fmi(text: str, option: str = "--fmi") -> tuple[int, ...]:
    """'2', '3' or '2,3' -> the FMI major versions (sorted, each once); InputError otherwise."""
    known = [str(v) for v in BUILDERS]
    parts = [p.strip() for p in str(text).split(",")]
    if not parts or any(p not in known for p in parts):
        raise InputError(f"{option} {text}: unsupported FMI version; expected {_either([*known, ','.join(known)])}")
    return tuple(sorted({int(p) for p in parts}))


def parse_one(text: str, option: str = "--fmi", why: str = "one FMI version is expected") -> int:
    """One FMI major version of ``text`` ('2' or '3'); InputError saying ``why`` for a list."""
    versions = parse_fmi(text, option)
    if len(versions) != 1:
        raise InputError(f"{option} {text}: {why}; expected {_either(str(v) for v in BUILDERS)}")
    return versions[0]


def builder(fmi: int) -> Builder:
    """The builder of FMI major version ``fmi``; InputError for a version without one."""
    try:
        return BUILDERS[fmi]
    except KeyError:
        raise InputError(f"FMI {fmi}: unsupported FMI version; expected "
                         f"{_either(str(v) for v in BUILDERS)}") from None


def select(versions: Iterable[int]) -> list[Builder]:
    """The builders of ``versions``, each one's library checked first (InputError naming what
    to install before anything is built)."""
    out = [builder(v) for v in versions]
    for b in out:
        b.require()
    return out


def buildable() -> tuple[tuple[int, ...], dict[int, str]]:
    """The FMI versions that can be built here (their library is installed), and why each
    other one cannot ({version: the install hint})."""
    ok, missing = [], {}
    for fmi, b in BUILDERS.items():
        try:
            b.require()
            ok.append(fmi)
        except InputError as exc:
            missing[fmi] = str(exc)
    return tuple(ok), missing


def build_command(fmi: int, out: Optional[Path] = None) -> str:
    """The command line that builds the FMI ``fmi`` FMUs (into ``out``)."""
    flag = "" if fmi == DEFAULT_FMI else f" --fmi {fmi}"
    return f"ckc-fmu build{flag}" + (f" --out {out}" if out is not None else "")


def resolve_model(name: str, where: str, fmi: int = DEFAULT_FMI) -> Path:
    """The built FMU of model ``name`` (a table of the FMI ``fmi`` builder) in the default build
    folder, built first when missing or out of date (an up-to-date one is kept: a few ms),
    under a file lock.

    ``where`` names the scenario key asking (for the messages): InputError for an unknown
    name (listing the known ones) or a missing FMI library, RunError when the build fails.
    """
    b = builder(fmi)
    tables = b.tables()
    if name not in tables:
        raise InputError(f"{where}: unknown FMU model {name!r}; expected a built model name "
                         f"({', '.join(sorted(tables))}) or a path ending in .fmu")
    try:
        b.require()
        build_dir = default_build_dir()
        with build_lock(build_dir):
            return b.build_one(tables[name], build_dir)[0]
    except CkcError:
        raise
    except Exception as exc:
        what = f"the {b.label} FMU" if b.label else "FMU"
        raise RunError(f"{where}: building {what} {name} failed: {exc}") from None


def stale_build(name: str, fmi: int = DEFAULT_FMI) -> Optional[Path]:
    """The default build folder's FMU of model ``name`` when :func:`resolve_model` would build it
    (missing or stale), else None (None too when that cannot be told: the resolver then reports
    what is wrong)."""
    try:
        b = builder(fmi)
        tables = b.tables()
        if name not in tables:
            return None
        target = b.folder() / f"{name}.fmu"
        return None if b.is_up_to_date(tables[name], target) else target
    except Exception:  # noqa: BLE001 - only a message depends on it
        return None
