"""``ckc-fmu view RUN_DIR``: a run folder (or a sweep folder) as an interactive page in the browser.

The page (docs/viewer.md): zoomable, linked plots of the recorded variables, a time cursor
shared by all of them, the mechanism drawn at the cursor, the metrics table; for a sweep
folder its runs table and heat map / scatter, a row opening a run kept with ``--keep-results``.
``--export FILE.html`` writes the same page as one self-contained file (no server, no network).

Exit status 0; 2 for bad input (not a run or sweep folder, a port in use, an output that
cannot be written), one line naming what was wrong. The server runs until Ctrl-C (exit 0).
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from ..core.errors import InputError
from .common import output_file


def register(sub: argparse._SubParsersAction) -> None:
    ap = sub.add_parser("view", help="explore a run or a sweep folder in the browser (interactive plots)",
                        description="Serve an interactive page of a run folder (written by 'ckc-fmu run') or a "
                                    "sweep folder (written by 'ckc-fmu sweep'): linked, zoomable plots of every "
                                    "recorded variable, a time cursor moving the mechanism, the metrics. "
                                    "The page needs no network (Plotly is inlined). See docs/viewer.md.")
    ap.add_argument("run_dir", metavar="RUN_DIR", help="a run folder (results.csv + metrics.json) or a sweep "
                    "folder (runs.csv + sweep.json)")
    ap.add_argument("--port", type=int, default=0, metavar="P", help="port to serve on (default: a free one)")
    ap.add_argument("--host", default="127.0.0.1", metavar="ADDR",
                    help="address to bind (default 127.0.0.1, this machine only; any other address needs the "
                         "token printed at start in the page's URL)")
    ap.add_argument("--no-browser", action="store_true", help="do not open a browser; print the URL only")
    ap.add_argument("--export", metavar="FILE.html", help="write the page as one self-contained HTML file "
                    "(every script inlined, opens from file:// without a network) and exit")
    ap.set_defaults(func=run)


def pages_for(folder: Path, resolve_model=None) -> tuple[dict, str]:
    """The pages of a run or sweep folder (URL path -> callable returning HTML) and what it is."""
    from ..analysis import rundir
    from ..analysis.view import page

    if (folder / "runs.csv").is_file() and (folder / "sweep.json").is_file():
        from ..sweep import view as sweep_view

        return sweep_view.pages(folder, resolve_model), "sweep"
    run_ = rundir.load(folder, resolve_model)
    data = page.run_page(run_)
    return {"/": lambda: page.html(data)}, "run"


def _write(out: Path, text: str) -> None:
    """Write the exported page whole (a temporary file beside it, then renamed): InputError
    naming the file when it cannot be written; an earlier file of that name is kept then."""
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, out)
    except OSError as exc:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass
        raise InputError(f"--export {out}: cannot be written ({exc.strerror or exc})") from None


def run(args: argparse.Namespace) -> int:
    from ..analysis.view.server import PageServer
    from ..export.build.versions import resolve_model

    folder = Path(args.run_dir)
    if folder.is_file():
        raise InputError(f"{folder}: not a run folder (a file; give the folder holding results.csv and "
                         f"metrics.json, or runs.csv and sweep.json)")
    if not folder.is_dir():
        raise InputError(f"{folder}: not a run folder (no such folder)")
    if not 0 <= args.port <= 65535:
        raise InputError(f"--port {args.port}: expected 0..65535")
    if args.export:
        out = output_file(Path(args.export), "--export")
        pages, kind = pages_for(folder, resolve_model)
        _write(out, pages["/"]())
        print(f"ckc-fmu view: wrote {out} ({out.stat().st_size / 1e6:.1f} MB, the {kind} page of {folder}, "
              f"self-contained)")
        return 0
    pages, kind = pages_for(folder, resolve_model)
    try:
        server = PageServer(pages, host=args.host, port=args.port).start()
    except InputError as exc:
        raise InputError(f"--port {args.port} --host {args.host}: {exc}") from None
    print(f"ckc-fmu view: the {kind} page of {folder} at {server.url}  (Ctrl-C ends it)", flush=True)
    if server.token:
        print("  bound to a non-loopback address: the URL carries the page's token; share it only with "
              "whoever may see this run", flush=True)
    if not args.no_browser:
        import webbrowser

        try:
            webbrowser.open(server.url)
        except Exception as exc:  # no browser on this machine: the URL is printed
            print(f"  (could not open a browser: {exc})", file=sys.stderr)
    try:
        server.thread.join()
    except KeyboardInterrupt:
        pass
    finally:
        server.close()
    return 0
