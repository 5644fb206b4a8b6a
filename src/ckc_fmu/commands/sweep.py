"""``ckc-fmu sweep SWEEP.toml``: many runs of one scenario on Dask, one row per run.

Writes ``runs.csv`` (appended as runs finish; each row carries its experiment and a
digest of what determines it), ``runs.parquet``, ``sweep.json`` (the sweep's definition)
and plots into ``--out`` (default ``results/<sweep name>/``); ``--resume`` keeps the rows
whose digest this sweep reproduces and refuses a folder of another sweep definition;
with ``--keep-results`` each run's results.csv under ``runs/<id>/``. Without ``--scheduler``
a LocalCluster of ``--workers`` processes is started and stopped; with ``--scheduler
tcp://HOST:PORT`` the runs go to that cluster. ``--fmi 3`` runs the FMI 3.0 builds of the
model names, as ``ckc-fmu run --fmi 3`` does. SWEEP may be a bundled sweep's name
(``rate_vs_gain``, ``payload_noise``).
"""
from __future__ import annotations

import argparse
import functools
import os
import sys
from pathlib import Path

from .common import add_fmi_option, fmi_version, output_dir


def register(sub) -> None:
    ap = sub.add_parser("sweep", help="many runs of a scenario (grid, random, latin hypercube) on Dask",
                        description=__doc__.replace("``", "'"),  # the docstring, without its markup
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sweep", metavar="SWEEP.toml", help="sweep file (format: sweeps/README.md), or the name "
                    "of a bundled sweep, e.g. rate_vs_gain")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1, metavar="N",
                    help="LocalCluster worker processes (default: the number of cores)")
    ap.add_argument("--scheduler", metavar="ADDRESS", help="run on an existing Dask cluster, e.g. tcp://host:8786")
    ap.add_argument("--out", metavar="DIR", help="output folder (default results/<sweep name>)")
    ap.add_argument("--resume", action="store_true", help="keep the rows of DIR/runs.csv this sweep would make "
                    "(same digest), run the rest; refuse a folder of another sweep")
    ap.add_argument("--keep-results", action="store_true", help="also write each run's results.csv under DIR/runs/<id>/")
    add_fmi_option(ap)
    ap.add_argument("--no-plots", action="store_true", help="do not draw the plots")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    ap.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..core.errors import InputError
    from ..sweep import execute as X
    from ..sweep.spec import describe, load
    from ..sweep.table import RunTable
    from ..export.build.versions import resolve_model

    if args.workers < 1:
        raise InputError(f"--workers {args.workers}: expected at least 1")
    resolve = functools.partial(resolve_model, fmi=fmi_version(args))  # --fmi 3: the FMI 3.0 builds
    sweep = load(find_sweep(args.sweep), resolve)
    out = output_dir(args.out or Path("results") / sweep.name, "--out")
    table = RunTable(out, sweep, args.resume)
    for note in table.notes:
        print(f"ckc-fmu sweep --resume: {note}", file=sys.stderr)
    todo = [i for i in range(len(sweep.runs)) if i not in table.done]
    prepared = X.prepare(sweep, todo, resolve)
    where = args.scheduler or f"a local cluster of {args.workers} worker process(es)"
    print(f"ckc-fmu sweep: {describe(sweep)}; {len(todo)} to run on {where} -> {out}",
          file=sys.stderr if args.quiet else sys.stdout)
    if todo:
        client, cluster = X.connect(args.scheduler, args.workers)
        try:
            X.execute(sweep, prepared, table, client, out / "runs" if args.keep_results else None,
                      X.Progress(args.quiet, len(table.rows)))
        except KeyboardInterrupt as exc:  # instead of the CLI's "interrupted": what was kept, how to go on
            from ..cosim.interrupt import Reported

            print(f"ckc-fmu sweep: interrupted: kept {len(table.rows)} of {len(sweep.runs)} runs in {table.csv}; "
                  "the same command with --resume runs the rest", file=sys.stderr, flush=True)
            raise Reported(str(exc)) from exc
        finally:
            table.write_parquet()
            X.disconnect(client, cluster)
    else:
        table.write_parquet()
    return _report(sweep, table, out, args, {inst: prepared.files[d] for inst, d in prepared.digests.items()})


def find_sweep(text: str) -> Path:
    """The sweep a command-line argument names: an existing file as given; else, for a bare name
    (no folder, no suffix, e.g. ``rate_vs_gain``; a folder of that name here does not count), the
    bundled ``<name>.toml``
    (:func:`ckc_fmu.bundled.sweeps_dir`), an InputError listing the bundled names if there is
    none; anything else as given (the loader then reports it missing)."""
    from .. import bundled
    from ..core.errors import InputError

    path = Path(text)
    # a folder of that name (the output of an earlier 'run NAME --out NAME') is not the file meant
    if path.is_file() or path.suffix or len(path.parts) != 1 or "/" in str(text) or "\\" in str(text):
        return path
    named = bundled.sweep_files()
    if path.name in named:
        return named[path.name]
    from ..cosim.scenario import did_you_mean

    raise InputError(f"{text}: no such sweep file, and no bundled sweep of that name"
                     f"{did_you_mean(path.name, list(named))}; expected a file, or "
                     f"one of the bundled sweeps: {', '.join(named) or '(none)'}")


def _report(sweep, table, out: Path, args, fmus) -> int:
    from ..sweep.table import best

    written = []
    if not args.no_plots:
        from ..sweep.plots import plot_sweep, units_of

        written = plot_sweep(sweep, table.sorted_rows(), out, units_of(sweep.keys, fmus))
    c = table.counts()
    print(f"  {len(table.rows)} runs: {c['ok']} ok, {c['diverged']} diverged, {c['failed']} failed")
    b = best(table.sorted_rows())
    if b is not None:
        values = ", ".join(f"{k} = {b[k]!r}" for k in sweep.keys)
        print(f"  smallest max path deviation: {b['max_path_deviation_mm']:.3f} mm (run {b['run']}: {values})")
    print(f"  wrote {table.csv}, {table.parquet}" + (", " + ", ".join(p.name for p in written) if written else ""))
    return 0
