"""``ckc-fmu export-crosscheck DIR [--fmi 2|3|2,3] [--scenario S] [--standalone]``: the FMUs in the
fmi-cross-check layout (with ``--standalone`` their standalone forms).

Builds the FMUs of the versions asked for (missing or out of date ones), runs the scenario
(default: the line study) on the FMI 2.0 builds to record the inputs, and writes one
cross-check folder per FMU (see ckc_fmu.export.crosscheck and docs/export.md).
"""
from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    ap = sub.add_parser("export-crosscheck", help="lay the FMUs out for the FMI cross-check (fmi-cross-check layout)",
                        description="Write DIR/fmus/<fmi version>/<cs|me>/<platform>/ckc-fmu/<version>/<Model>/ "
                                    "with <Model>.fmu, <Model>_in.csv (inputs recorded in the scenario's run), "
                                    "<Model>_ref.csv (fmpy's run under them), <Model>_ref.opt and ReadMe.md for "
                                    "every FMU of the FMI versions asked for (HardwarePlant left out: it needs a "
                                    "robot server). Check it with python -m fmpy.cross_check.validate_vendor_repo DIR.")
    ap.add_argument("dir", metavar="DIR", type=Path, help="the vendor folder to write (created)")
    ap.add_argument("--fmi", metavar="VERSIONS",
                    help="FMI versions: 2, 3 or 2,3 (3 needs pythonfmu3; default: those that can be built "
                         "here, 2,3 with pythonfmu3 installed, else 2 and a note)")
    ap.add_argument("--scenario", default="line", metavar="SCENARIO",
                    help="the run whose recorded signals are the inputs (default: the bundled line study)")
    ap.add_argument("--stop", type=float, metavar="T", help="stop time [s] of the run and the references")
    ap.add_argument("--standalone", action="store_true",
                    help="lay out the standalone forms of the FMUs (they carry their own Python runtime, see "
                         "'ckc-fmu build --standalone'; the references are the same)")
    ap.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..core.interfaces import MODEL_EXCHANGE
    from ..cosim.master import simulate
    from ..cosim.scenario import Overrides
    from ..export.build.folder import default_build_dir
    from ..export.build.versions import parse_fmi, select
    from ..export.crosscheck import LEFT_OUT, Entry, export
    from .common import load_scenario, output_dir

    builders = select(parse_fmi(args.fmi) if args.fmi is not None else _buildable())
    root = output_dir(args.dir, "DIR")
    scenario = load_scenario(args.scenario, Overrides(stop=args.stop))
    entries = []
    for b in builders:
        for name, table in b.tables().items():
            if name in LEFT_OUT:
                print(f"left out   {name} (FMI {b.version}): {LEFT_OUT[name]}")
                continue
            path, _built = b.build_one(table, default_build_dir())
            if args.standalone:
                from ..export.standalone import make_standalone

                path, _built = make_standalone(path, fmi=b.fmi)
            kind = "me" if name in MODEL_EXCHANGE else "cs"
            entries.append(Entry(name, b.version, kind, path, b.library))
    result = simulate(scenario)
    for folder in export(root, entries, scenario, result):
        print(f"wrote      {folder}")
    print(f"{len(entries)} FMU(s) in {root.resolve()}; check with: python -m fmpy.cross_check.validate_vendor_repo {root}")
    return 0


def _buildable() -> tuple[int, ...]:
    """The FMI versions that can be built here (each other one left out with a note on stderr
    saying how to add it)."""
    import sys

    from ..export.build.versions import BUILDERS, buildable

    versions, missing = buildable()
    every = ",".join(str(v) for v in BUILDERS)
    for fmi, why in missing.items():
        print(f"ckc-fmu export-crosscheck: note: FMI {BUILDERS[fmi].version} left out ({why}; then --fmi {every})",
              file=sys.stderr)
    return versions
