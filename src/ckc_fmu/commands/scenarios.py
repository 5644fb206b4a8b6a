"""``ckc-fmu scenarios [--copy DIR [--force]]``: list the bundled scenarios, or copy them to edit.

The bundled scenarios are the report's studies and their variants (``ckc_fmu.bundled``:
package data in a wheel, the clone's ``scenarios/`` folder otherwise). The list shows each
one's name (what ``ckc-fmu run NAME`` takes) and its ``description``. ``--copy DIR`` copies
the scenario files into DIR (created if needed) and refuses to overwrite any file already
there unless ``--force`` is given.
"""
from __future__ import annotations

import argparse
import shutil
import tomllib
from pathlib import Path

from .. import bundled
from ..core.errors import InputError
from .common import output_dir


def register(sub: argparse._SubParsersAction) -> None:
    ap = sub.add_parser("scenarios", help="list the bundled scenarios (or copy them to edit with --copy DIR)",
                        description="List the scenarios bundled with ckc-fmu (name and description; "
                                    "'ckc-fmu run NAME' runs one), or copy their files into DIR to edit.")
    ap.add_argument("--copy", metavar="DIR", type=Path, help="copy the bundled scenario files into DIR")
    ap.add_argument("--force", action="store_true", help="with --copy: overwrite files that exist in DIR")
    ap.set_defaults(func=run)


def describe(path: Path) -> str:
    """The ``description`` of a scenario file ('' when it has none or cannot be read)."""
    try:
        value = tomllib.loads(path.read_text(encoding="utf-8")).get("description", "")
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return ""
    return value if isinstance(value, str) else ""


def copy_scenarios(dest: Path, force: bool = False) -> list[Path]:
    """Copy every bundled scenario file and the format's README.md into ``dest`` (created);
    returns the files written.

    InputError naming ``--copy`` when dest cannot be a folder or (without force) when a
    file of the same name is already there; nothing is copied then.
    """
    dest = output_dir(dest, "--copy")
    readme = bundled.scenarios_dir() / "README.md"
    files = [*bundled.scenario_files().values(), *([readme] if readme.is_file() else [])]
    taken = [src.name for src in files if (dest / src.name).exists()]
    folders = [name for name in taken if (dest / name).is_dir()]
    if folders:
        raise InputError(f"--copy {dest}: {', '.join(folders)} there are folders, not scenario files")
    if taken and not force:
        raise InputError(f"--copy {dest}: {', '.join(taken)} already exist there (--force overwrites them)")
    return [Path(shutil.copyfile(src, dest / src.name)) for src in files]


def run(args: argparse.Namespace) -> int:
    if args.copy is not None:
        written = copy_scenarios(args.copy, args.force)
        n = sum(p.suffix == ".toml" for p in written)
        print(f"copied {n} scenario files{' and their format, README.md,' if n < len(written) else ''} to "
              f"{args.copy} (edit one, then: ckc-fmu run {Path(args.copy) / 'NAME.toml'})")
        return 0
    files = bundled.scenario_files()
    width = max(map(len, files), default=0)
    for name, path in files.items():
        print(f"{name:<{width}}  {describe(path)}")
    print(f"(in {bundled.scenarios_dir()}; the format: README.md there; run one: ckc-fmu run NAME)")
    return 0
