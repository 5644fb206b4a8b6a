"""``ckc-fmu build [--out DIR] [--force] [--only NAME ...]``: build the FMUs."""
from __future__ import annotations

import argparse
from pathlib import Path

#: where FMUs go without --out (ckc_fmu.export.fmubuild.default_build_dir)
BUILD_DIR_HELP = ("CKC_FMU_BUILD_DIR if set, else <repo>/fmus/build in a clone, else "
                  "${XDG_CACHE_HOME:-~/.cache}/ckc-fmu/<version>/fmus")


def register(sub: argparse._SubParsersAction) -> None:
    ap = sub.add_parser("build", help="build every FMU into DIR (default: fmus/build in a clone)",
                        description="Build the FMUs (CkcPlant, CartesianPD, PathGenerator, ...) with pythonfmu, "
                                    "self-contained (vendored core), with complete model descriptions, and "
                                    "validate them. FMUs whose inputs did not change are kept.")
    ap.add_argument("--out", metavar="DIR", type=Path,
                    help=f"output folder (default: {BUILD_DIR_HELP})")
    ap.add_argument("--force", action="store_true", help="rebuild even when an FMU is up to date")
    ap.add_argument("--only", metavar="NAME", nargs="+", help="build only these FMUs (model names)")
    ap.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..export.fmubuild import REGISTRY, build_one, default_build_dir
    from ..core.errors import InputError
    from .common import output_dir

    out = output_dir(args.out or default_build_dir(), "--out")
    names = args.only or list(REGISTRY)
    unknown = [n for n in names if n not in REGISTRY]
    if unknown:
        raise InputError(f"--only {' '.join(unknown)}: unknown FMU; known: {', '.join(REGISTRY)}")
    for name in names:
        path, built = build_one(REGISTRY[name], out, args.force)
        print(f"{'built     ' if built else 'up to date'}  {path}")
    print(f"{len(names)} FMU(s) in {out.resolve()}")
    return 0
