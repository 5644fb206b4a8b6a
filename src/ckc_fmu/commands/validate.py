"""``ckc-fmu validate [DIR]``: fmpy's validation (plus the house checks) of every built FMU."""
from __future__ import annotations

import argparse
from pathlib import Path

from .build import BUILD_DIR_HELP


def register(sub: argparse._SubParsersAction) -> None:
    ap = sub.add_parser("validate", help="validate the built FMUs (zero problems expected)",
                        description="Validate every *.fmu in DIR with fmpy's validation and the house checks "
                                    "(unit on every Real, descriptions, explicit variabilities, model version, "
                                    "DefaultExperiment, ports and output dependencies of the interface table). "
                                    "Exits 1 and lists the problems if there are any.")
    ap.add_argument("dir", metavar="DIR", nargs="?", type=Path,
                    help=f"folder of FMUs (default: where 'ckc-fmu build' builds, {BUILD_DIR_HELP})")
    ap.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..export.fmubuild import validate_dir

    results = validate_dir(args.dir)
    bad = 0
    for name, problems in results.items():
        print(f"{name}: {'ok' if not problems else f'{len(problems)} problem(s)'}")
        for p in problems:
            print(f"  - {p}")
        bad += len(problems)
    if bad:
        print(f"{bad} problem(s) in {sum(1 for p in results.values() if p)} of {len(results)} FMU(s)")
        return 1
    print(f"{len(results)} FMU(s) valid")
    return 0
