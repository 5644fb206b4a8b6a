"""``ckc-fmu reproduce [--out DIR] [--quick]``: every number of the report beside ours.

Runs the linearization, the gain design, the three simulated paths and the 3 samples/s
experiment on the lab emulator (each run is ``ckc-fmu run`` in a subprocess), writes
``report_table.md`` and ``report_table.json`` into DIR and prints the Markdown table.
With ``--quick`` the lab circle runs stop early; their rows are not compared (no
difference; the reason says to how many seconds of how many the run was shortened).
Exit status 0; 2 for an output folder that cannot be made (one line); 1 when a run the
table needs fails in a way its rows cannot describe.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .common import output_dir


def register(sub: argparse._SubParsersAction) -> None:
    ap = sub.add_parser("reproduce", help="every number of the report beside ours, with the reason for each difference",
                        description="Re-run every study the report publishes (linearization, gains, eigenvalues, "
                                    "the line, sinusoid and circle in simulation, the 3 samples/s experiment on "
                                    "the lab emulator) and write report_table.md and report_table.json: one row "
                                    "per published number with the report's value, ours, the difference and the "
                                    "reason, linking the docs section that argues it.")
    ap.add_argument("--out", metavar="DIR", default="results/reproduce",
                    help="output folder (default results/reproduce); the runs go to DIR/runs/")
    ap.add_argument("--quick", action="store_true",
                    help="shortened lab circle runs (about a minute); the rows they feed show their value, "
                         "marked, with no difference: 'not comparable', shortened to N s of M s")
    ap.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..analysis.report import markdown, reproduce

    out = output_dir(Path(args.out), "--out")
    print(f"ckc-fmu reproduce: runs into {out / 'runs'}{' (--quick)' if args.quick else ''}", file=sys.stderr)
    rows = reproduce(out, quick=args.quick, progress=lambda name: print(f"  run {name}", file=sys.stderr, flush=True))
    print(markdown(rows))
    print(f"wrote {out / 'report_table.md'}, {out / 'report_table.json'}")
    return 0
