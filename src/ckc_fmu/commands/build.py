"""``ckc-fmu build [--out DIR] [--force] [--only NAME ...] [--fmi 2|3|2,3] [--standalone]``: build
the FMUs (with ``--standalone`` also their standalone forms, which carry their own Python)."""
from __future__ import annotations

import argparse
from pathlib import Path

#: where FMUs go without --out (ckc_fmu.export.build.folder.default_build_dir)
BUILD_DIR_HELP = ("CKC_FMU_BUILD_DIR if set, else <repo>/fmus/build in a clone, else "
                  "${XDG_CACHE_HOME:-~/.cache}/ckc-fmu/<version>/fmus")


def register(sub: argparse._SubParsersAction) -> None:
    ap = sub.add_parser("build",
                        help="build every FMU into DIR (default: fmus/build in a clone, else the per-user cache)",
                        description="Build the FMUs (CkcPlant, CartesianPD, PathGenerator, ...) with pythonfmu, "
                                    "self-contained (vendored core), with complete model descriptions, and "
                                    "validate them. FMUs whose inputs did not change are kept.")
    ap.add_argument("--out", metavar="DIR", type=Path,
                    help=f"output folder (default: {BUILD_DIR_HELP})")
    ap.add_argument("--force", action="store_true", help="rebuild even when an FMU is up to date")
    ap.add_argument("--only", metavar="NAME", nargs="+", help="build only these FMUs (model names)")
    ap.add_argument("--fmi", metavar="VERSIONS", default="2",
                    help="FMI versions to build: 2 (default), 3 (into DIR/fmi3/, needs pythonfmu3; adds the "
                         "model-exchange CkcPlantME) or 2,3")
    ap.add_argument("--standalone", action="store_true",
                    help="also write each FMU's standalone form into DIR/standalone/ (DIR/fmi3/standalone/): "
                         "it carries its own Python runtime (libpython, the standard-library modules it uses) "
                         "and runs on a Linux machine without Python (see docs/export.md)")
    ap.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..core.errors import InputError
    from ..export.build.folder import default_build_dir
    from ..export.build.versions import parse_fmi, select
    from .common import output_dir

    builders = select(parse_fmi(args.fmi))
    out = output_dir(args.out or default_build_dir(), "--out")
    known = {n: None for b in builders for n in b.tables()}
    names = args.only or list(known)
    unknown = [n for n in names if n not in known]
    if unknown:
        raise InputError(f"--only {' '.join(unknown)}: unknown FMU; known: {', '.join(known)}")
    where = {}  # folder -> FMUs built or kept there (FMI 3 in out/fmi3)
    for b in builders:
        tables = b.tables()
        for name in (n for n in names if n in tables):
            path, built = b.build_one(tables[name], out, args.force)
            print(f"{'built     ' if built else 'up to date'}  {path}")
            where[path.parent.resolve()] = where.get(path.parent.resolve(), 0) + 1
            if args.standalone:  # its standalone form, in a folder of its own
                from ..export.standalone import make_standalone

                path, built = make_standalone(path, fmi=b.fmi, force=args.force)
                print(f"{'built     ' if built else 'up to date'}  {path}")
                where[path.parent.resolve()] = where.get(path.parent.resolve(), 0) + 1
    print(", ".join(f"{n} FMU(s) in {folder}" for folder, n in where.items()) or f"0 FMU(s) in {out.resolve()}")
    return 0
