"""``ckc-fmu compare RUN_DIR RUN_DIR...``: several runs of one path overlaid, and their metrics table.

Exit status 0 on success; 2 for bad input (a folder that is not a run, runs of different
paths, labels that do not match, an output that cannot be written, a suffix other than .png).
"""
from __future__ import annotations

import argparse
from pathlib import Path

from ..core.errors import InputError
from .animate import writable


#: compare's figure without -o (under results/, never the current folder itself)
DEFAULT_OUT = "results/compare/compare.png"


def register(sub: argparse._SubParsersAction) -> None:
    ap = sub.add_parser("compare", help="compare runs of one path: paths, deviation and metrics side by side",
                        description="Overlay the x-y paths (full and a millimetre zoom) and the deviation over "
                                    "time of several run folders that follow the same desired path, print their "
                                    "metrics table (one column per run) and write it as Markdown beside the "
                                    "figure. See docs/viewer.md.")
    ap.add_argument("run_dirs", nargs="+", metavar="RUN_DIR", help="run folders (results.csv + metrics.json)")
    ap.add_argument("-o", "--out", metavar="FILE.png", default=DEFAULT_OUT,
                    help=f"the figure (default {DEFAULT_OUT}, its folder created); the table goes beside it "
                         "as FILE.md")
    ap.add_argument("--labels", metavar="A,B,...", help="a label per run, comma-separated (default: folder names)")
    ap.set_defaults(func=run)


def labels_of(text, folders) -> list[str]:
    """The --labels list (one per run, unique), or the folder names (their paths if names repeat)."""
    if text is None:
        names = [Path(f).resolve().name for f in folders]
        return names if len(set(names)) == len(names) else [str(f) for f in folders]
    labels = [s.strip() for s in text.split(",")]
    if len(labels) != len(folders) or not all(labels) or len(set(labels)) != len(labels):
        raise InputError(f"--labels {text!r}: expected {len(folders)} different, non-empty labels "
                         f"(one per RUN_DIR), comma-separated")
    return labels


def run(args: argparse.Namespace) -> int:
    from ..analysis import compare, rundir
    from ..export.build.versions import resolve_model

    if len(args.run_dirs) < 2:
        raise InputError(f"{args.run_dirs[0]}: compare needs at least two run folders")
    out = Path(args.out)
    if out.suffix.lower() != ".png":
        raise InputError(f"-o {out}: unknown figure format {out.suffix or '(no suffix)'!r}; expected .png")
    labels = labels_of(args.labels, args.run_dirs)
    runs = [rundir.load(f, resolve_model) for f in args.run_dirs]
    writable(out, "-o")
    writable(out.with_suffix(".md"), "-o")
    png, md, table = compare.compare(runs, labels, out)
    print(table)
    print(f"  wrote {png}, {md}")
    return 0
