"""``ckc-fmu run SCENARIO``: run a co-simulation; write results.csv, metrics.json and plots.

Exit status 0 on success, 2 for a bad scenario or argument (before any FMU loads), 1 when
the run fails (an FMU error, a divergence) after writing what was recorded, or when the
output folder is in use by another run or an output cannot be written (one line naming the
file and the OS error); 130 when SIGINT (Ctrl-C) or SIGTERM stopped it, after writing what
was recorded. The outputs are written as a whole into a locked folder
(:class:`~ckc_fmu.cosim.results.RunFolder`): it holds the earlier run's or this one's, never
a mix.

Extending (e.g. an option that starts a server around the run): add arguments in
:func:`add_arguments` and wrap :func:`execute` in :func:`run`; both are small on purpose.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Callable, Optional

from ..core.errors import RunError
from ..core.fmitypes import LEVELS, LOG_LEVELS
from . import common
from .common import add_scenario_overrides, load_scenario, output_dir, scenario_overrides


def register(sub: argparse._SubParsersAction) -> None:
    ap = sub.add_parser("run", help="run a co-simulation scenario (results.csv, metrics.json, plots)",
                        description="Run the co-simulation described by a scenario file (TOML, see "
                                    "scenarios/README.md): builds missing FMUs, validates the scenario, "
                                    "steps the FMUs, writes results.csv, metrics.json and PNG plots into "
                                    "--out and prints the metrics.")
    add_arguments(ap)
    ap.set_defaults(func=run)


def add_arguments(ap: argparse.ArgumentParser) -> None:
    add_scenario_overrides(ap)
    ap.add_argument("--out", metavar="DIR", help="output folder (default: results/<scenario name>/)")
    ap.add_argument("--realtime", action="store_true", default=None,
                    help="pace the steps to the wall clock (records deadline misses and step latency)")
    ap.add_argument("--log-level", choices=LOG_LEVELS,
                    help="lowest FMU log status printed (default: the file's, else warning)")
    common.add_fmi_option(ap)
    ap.add_argument("--fmus", metavar="DIR",
                    help="take the FMUs a scenario names by model name from DIR, as 'ckc-fmu build --out DIR' "
                         "wrote them (DIR/fmi3/ with --fmi 3), never building: refused when one is missing or "
                         "not the build of this ckc-fmu (default: build them on demand into the build folder)")
    ap.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    ap.add_argument("--live", nargs="?", const=0, type=int, metavar="PORT",
                    help="watch the run in the browser while it goes on (the 'ckc-fmu view' page, fed live, "
                         "with a Stop button that ends the run as the divergence guard does); serves on PORT "
                         "(default: a free one) of --live-host; see docs/viewer.md")
    ap.add_argument("--live-host", metavar="ADDR",
                    help="with --live: address the live page is served on (default 127.0.0.1: this machine only; "
                         "any other address needs the token printed with the page's URL)")
    ap.add_argument("--no-browser", action="store_true", help="with --live: print the page's URL, open no browser")
    ap.add_argument("--animate", action="store_true",
                    help="also write animation.gif of the mechanism into the output folder (ckc-fmu animate)")
    ap.add_argument("--quiet", action="store_true",
                    help="print only errors (FMU messages below error are dropped) and the line naming the "
                         "files written: no header, no progress, no metrics block (they are in metrics.json)")
    ap.add_argument("--with-server", nargs="?", const="ideal", choices=("ideal", "lab"), metavar="PROFILE",
                    help="start a local emulator robot server (profile ideal or lab, default ideal) for the run "
                         "and point the scenario's HardwarePlant components at it; a key is named once: the "
                         "server takes the key_file the HardwarePlant names (--set plant.key_file=K), or the "
                         "HardwarePlant the server's --server-arg=--key-file=K")
    ap.add_argument("--server-arg", action="append", default=[], metavar="ARG",
                    help="extra 'ckc-fmu robot-server' argument for --with-server, e.g. "
                         "--server-arg=--drop-rate=0.2 (repeatable)")
    ap.add_argument("--rt-priority", type=int, default=0, metavar="N",
                    help="real-time scheduling: SCHED_FIFO priority N (1..99) and locked memory for this "
                         "process (one warning if the OS refuses; the run goes on); --with-server passes it "
                         "to the server it starts. Default 0: off")
    ap.add_argument("--cpus", metavar="LIST",
                    help="pin this process (the master and its in-process FMUs) to these CPUs, e.g. 0 or 0-1 "
                         "(default: any); with --with-server, pin the server apart with --server-arg=--cpus=1")


def run(args: argparse.Namespace) -> int:
    """The verb: SIGTERM is handled as SIGINT while it lasts (see :mod:`ckc_fmu.cosim.interrupt`)."""
    from ..cosim.interrupt import sigterm_raises

    with sigterm_raises():
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    _check_live(args)
    _realtime_priority(args)
    if getattr(args, "with_server", None):
        from ..hardware.launch import ServerRun, run_with_server

        rt = (f"--rt-priority={args.rt_priority}",) if args.rt_priority else ()
        return run_with_server(ServerRun(
            profile=args.with_server, server_args=tuple(args.server_arg or ()) + rt,
            load=lambda sets: load_scenario(args.scenario, scenario_overrides(args, sets), common.fmi_version(args),
                                            getattr(args, "fmus", None), not getattr(args, "quiet", False)),
            execute=lambda scenario, stop_server: execute(scenario, args, finish=stop_server)))
    return execute(load_scenario(args.scenario, scenario_overrides(args), common.fmi_version(args),
                                 getattr(args, "fmus", None), not getattr(args, "quiet", False)), args)


def _check_live(args: argparse.Namespace) -> None:
    """--live's port and --live-host, refused before anything starts or an output folder is made
    (InputError); --live-host without --live would serve nothing."""
    from ..core.errors import InputError

    port = getattr(args, "live", None)
    if port is None:
        if getattr(args, "live_host", None) is not None:
            raise InputError(f"--live-host {args.live_host}: only with --live (the live page it would serve)")
        return
    if not 0 <= port <= 65535:
        raise InputError(f"--live {port}: expected a port 0..65535 (0: a free one)")
    if getattr(args, "live_host", None) is None:
        args.live_host = "127.0.0.1"


def _realtime_priority(args: argparse.Namespace) -> None:
    """--rt-priority N: SCHED_FIFO and mlockall for this process, --cpus LIST: its CPU affinity
    (warnings, not errors, when the OS refuses; InputError for a malformed value)."""
    priority, cpus = getattr(args, "rt_priority", 0), getattr(args, "cpus", None)
    if not priority and cpus is None:
        return
    from ..core.errors import InputError
    from ..hardware.realtime import apply_rt_priority, parse_cpus

    try:
        warnings = apply_rt_priority(priority, parse_cpus(cpus) if cpus is not None else None)
    except ValueError as exc:
        raise InputError(f"--rt-priority {priority} / --cpus {cpus}: {exc}") from None
    for w in warnings:
        print(f"ckc-fmu run: warning: {w}", file=sys.stderr, flush=True)


def out_dir(args: argparse.Namespace, scenario) -> Path:
    """--out, else results/<scenario name>/ (not created here)."""
    return Path(args.out) if getattr(args, "out", None) else Path("results") / scenario.name


class _Progress:
    """Progress on stderr, shown only once a run has taken more than ``after`` [s] of wall time:
    on a terminal a one-line bar redrawn in place (``\\r``); otherwise (a pipe, a log file) one
    plain line each time the simulated time passes another tenth of the stop time, e.g.
    ``  t =   0.812 / 8 s  (10 %,   2.1 s wall)``."""

    def __init__(self, enabled: bool, stream=None, after: float = 2.0, clock=time.perf_counter) -> None:
        self.enabled = bool(enabled)
        self.stream = stream if stream is not None else sys.stderr
        self.tty = common.isatty(self.stream)
        self.after, self.clock = after, clock
        self.w0 = clock()
        self.shown = False
        self.tenths = 0  # the last tenth of the stop time reported off a terminal

    def __call__(self, t: float, stop: float) -> None:
        if not self.enabled:
            return
        elapsed = self.clock() - self.w0
        if elapsed < self.after and not self.shown:
            return
        frac = min(1.0, max(0.0, t / stop if stop else 1.0))
        if self.tty:
            bar = "#" * int(30 * frac)
            self.stream.write(f"\r  [{bar:<30}] t = {t:7.3f} / {stop:g} s  ({elapsed:5.1f} s wall)")
        else:
            tenths = int(10 * frac + 1e-9)
            if tenths <= self.tenths:
                return
            self.tenths = tenths
            self.stream.write(f"  t = {t:7.3f} / {stop:g} s  ({10 * tenths:3d} %, {elapsed:5.1f} s wall)\n")
        self.shown = True
        self.stream.flush()

    def done(self) -> None:
        if self.shown and self.tty:
            self.stream.write("\n")
            self.stream.flush()


def execute(scenario, args: argparse.Namespace, finish: Optional[Callable[[], dict]] = None) -> int:
    """Run a validated scenario and write its outputs; RunError (exit 1) if the run fails or
    the output folder is in use by another run. ``finish()``, if given, is called once the
    stepping has ended (on every path) and returns more entries for metrics.json (the
    --with-server counters)."""
    from ..cosim.results import RunFolder
    from ..cosim.fmi import LogSink

    ex = scenario.experiment
    common.warn_long_run(scenario)  # one line on stderr before a very long run
    out = output_dir(out_dir(args, scenario), "--out")
    level = getattr(args, "log_level", None) or ex.log_level
    quiet = bool(getattr(args, "quiet", False))
    log = LogSink(level=max(LEVELS[level], LEVELS["error"]) if quiet else LEVELS[level])
    renderer = None
    if not getattr(args, "no_plots", False):  # plot workers get matplotlib ready while the run goes on
        from ..analysis.plots import Renderer

        renderer = Renderer.start()  # (forked before the lock is taken: they never hold it)
    try:
        with RunFolder(out) as folder:
            if not quiet and getattr(args, "fmus", None):  # which FMU files run, from --fmus DIR or not
                for c in scenario.components:
                    print(f"ckc-fmu run: {c.name} = {c.model} from {c.fmu}", file=sys.stderr)
            if not quiet:
                print(f"ckc-fmu run: {scenario.name} ({ex.algorithm}, step {ex.step:g} s, {ex.start:g} .. "
                      f"{ex.stop:g} s, {ex.steps} steps) -> {out}")
            live = _live(scenario, args)
            try:
                status = _simulate_and_write(scenario, args, folder, log, _Progress(not quiet), renderer, finish,
                                             watch=live)
            except BaseException as exc:
                _live_end(live, folder.path, exc)
                raise
            _live_end(live, folder.path, None)
            return status
    finally:
        if renderer is not None:
            renderer.close()


def _live(scenario, args: argparse.Namespace):
    """--live: the run's feed and its page's server, started (None without --live)."""
    port = getattr(args, "live", None)
    if port is None:
        return None
    from ..analysis.view import live
    from ..core.errors import InputError

    host = getattr(args, "live_host", None) or "127.0.0.1"
    try:
        feed = live.start(scenario, host, port)
    except InputError as exc:
        raise InputError(f"--live {port} --live-host {host}: {exc}") from None
    print(f"ckc-fmu run: live page at {feed.url}", file=sys.stderr, flush=True)
    if feed.token:
        print("  (bound to a non-loopback address: the URL carries the page's token; whoever has it can stop "
              "the run)", file=sys.stderr, flush=True)
    if not args.no_browser:
        import webbrowser

        try:
            webbrowser.open(feed.url)
        except Exception:
            pass
    return feed


def _live_end(feed, out: Path, exc: Optional[BaseException]) -> None:
    """Tell the live pages how the run ended (the metrics table of a completed run), close the server."""
    if feed is None:
        return
    from ..analysis.view.page import metrics_rows
    from ..cosim.interrupt import message

    rows = None
    try:
        rows = metrics_rows(json.loads((out / "metrics.json").read_text(encoding="utf-8")))
    except (OSError, ValueError):
        pass
    status = "run completed" if exc is None else f"run ended: {message(exc)}"
    feed.finish(status, rows)


def _simulate_and_write(scenario, args: argparse.Namespace, folder, log, progress, renderer, finish,
                        watch=None) -> int:
    """simulate, then the outputs (:func:`_write_outputs`) and the summary (see :func:`execute`).
    SIGINT and SIGTERM are deferred from before the run to the end of the writing: the loop
    stops at its next communication point, the writing finishes, then Interrupted (exit 130)."""
    from ..core.errors import RunFailed
    from ..cosim.interrupt import Interrupted, RunInterrupted, defer_signals, restore_signals
    from ..cosim.master import simulate

    failure = result = None
    caught, deferral = defer_signals()
    try:
        try:
            result = simulate(scenario, log=log, progress=progress, watch=watch)
        except (RunFailed, RunInterrupted) as exc:  # stopped once started: what it recorded
            result, failure = exc.result, exc
        except (RunError, KeyboardInterrupt) as exc:  # stopped before it started: nothing recorded
            failure = exc
        finally:
            progress.done()
        extra = _finish(finish)
        status = _write_outputs(scenario, args, folder, result, failure, extra, renderer, caught)
    finally:
        restore_signals(deferral)
    if caught[0] and failure is None:  # the run completed, the signal came while its outputs were written
        failure = Interrupted(caught[0])
    if isinstance(failure, KeyboardInterrupt):
        from ..cosim.interrupt import Reported

        _kept(failure, result, folder.path)
        raise Reported(str(failure)) from failure
    return status


def _write_outputs(scenario, args, folder, result, failure, extra: dict, renderer, caught) -> int:
    """results.csv, metrics.json (the run's record and, for a completed run, its metrics), the
    plots and, with --animate, the animation: staged, then committed as a whole
    (:class:`~ckc_fmu.cosim.results.RunFolder`). Plots and animation are skipped once a signal
    was caught. Returns 0 for a completed run; RunError for a failed one (after writing)."""
    from ..cosim.interrupt import message

    ex, out = scenario.experiment, folder.path
    info = {"scenario": scenario.name, "file": str(scenario.file) if scenario.file else None,
            "algorithm": ex.algorithm, "start_s": ex.start, "stop_s": ex.stop, "step_s": ex.step,
            "completed": failure is None, **what_ran(scenario)}
    if result is not None:
        digest = folder.write("results.csv", lambda p: _write_results(p, result))
        info.update(steps=result.steps, recorded_rows=int(result.data.shape[0]), results_sha256=digest)
        if result.timing:
            info["timing"] = result.timing
    if failure is not None:
        info["error"] = message(failure)
        info.update(extra)
        folder.write("metrics.json", lambda p: _write_json(p, info))
        folder.commit(stale=_run_outputs())
        if isinstance(failure, KeyboardInterrupt):
            return 130  # (the caller raises the interrupt)
        if result is not None and len(result.data) > 1 and not caught[0]:
            _animation(args, folder)  # a run stopped by the guard shows the arm falling away
        rows = 0 if result is None else result.data.shape[0]
        raise RunError(f"{failure} (wrote {rows} recorded row{'' if rows == 1 else 's'} to "
                       f"{out / 'results.csv'})") from None
    info["wall_time_s"] = result.wall_time
    info["real_time_factor"] = (ex.stop - ex.start) / result.wall_time if result.wall_time > 0 else None
    m = None
    r = scenario.metrics
    if None not in (r.path, r.plant, r.controller):
        from ..analysis.metrics import from_result

        m = from_result(result, scenario)
        info["metrics"] = m.as_dict()
    info.update(extra)
    folder.write("metrics.json", lambda p: _write_json(p, info))
    written = []
    if not getattr(args, "no_plots", False) and not caught[0]:
        from ..analysis.plots import plot_all

        written = folder.write(None, lambda staging: plot_all(result, scenario, staging, m, renderer=renderer))
    folder.commit(stale=_run_outputs())
    if not caught[0]:
        written += _animation(args, folder)
    _summary(ex, result, info, m, out, written, quiet=bool(getattr(args, "quiet", False)))
    return 0


def _write_results(path: Path, result) -> str:
    """results.csv of ``result`` at ``path``; returns its SHA-256 (recorded in metrics.json)."""
    from ..cosim.results import sha256_of, write_csv

    write_csv(path, result.columns, result.data)
    return sha256_of(path)


def _finish(finish: Optional[Callable[[], dict]]) -> dict:
    """``finish()``'s entries for metrics.json; a failure of it is a warning: the outputs are still written."""
    if finish is None:
        return {}
    try:
        return finish()
    except Exception as exc:
        print(f"ckc-fmu run: warning: {exc or type(exc).__name__}", file=sys.stderr, flush=True)
        return {}


def _run_outputs() -> tuple[str, ...]:
    """The names a run writes into its folder (those of an earlier run that a run does not
    write are removed when it commits: a folder never mixes two runs)."""
    from ..analysis.plots import FIGURES

    return ("results.csv", "metrics.json", *FIGURES, "animation.gif")


def _kept(failure: BaseException, result, out: Path) -> None:
    """The line an interrupted run prints before the CLI's "interrupted" (exit 130): what it kept."""
    rows = 0 if result is None else int(result.data.shape[0])
    where = f"{rows} recorded rows" + (f", t = {result.data[0, 0]:g} .. {result.data[-1, 0]:g} s," if rows else "")
    if result is None:
        print(f"ckc-fmu run: {failure}: nothing was recorded", file=sys.stderr, flush=True)
    elif result.completed:  # the signal came while the outputs were written
        print(f"ckc-fmu run: {failure} while writing the outputs: the run had completed; kept all {where} "
              f"in {out / 'results.csv'} and its metrics", file=sys.stderr, flush=True)
    else:
        print(f"ckc-fmu run: {failure}: kept {where} in {out / 'results.csv'} (metrics.json: completed "
              f"false)", file=sys.stderr, flush=True)


def _write_json(path: Path, info: dict) -> None:
    """Strict JSON (a number that is not finite, e.g. the velocity ratio of a run without a
    tracking window, is written as null)."""
    def plain(v):
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [plain(x) for x in v]
        return v

    path.write_text(json.dumps(plain(info), indent=2, allow_nan=False) + "\n")


def _animation(args, folder) -> list[Path]:
    """With --animate: animation.gif of the committed run in ``folder`` (ckc-fmu animate's
    defaults), staged and committed in its turn."""
    if not getattr(args, "animate", False):
        return []
    from ..analysis.animate import animate_run
    from ..export.build.versions import resolve_model

    folder.write("animation.gif", lambda p: animate_run(folder.path, p, resolve_model))
    return [folder.path / name for name in folder.commit(last="animation.gif")]


def _summary(ex, result, info: dict, m, out: Path, written, quiet: bool = False) -> None:
    """The lines printed after a completed run: speed, real-time timing, metrics, files (only
    the files when ``quiet``)."""
    if quiet:
        return _wrote(out, written)
    print(f"  {ex.stop - ex.start:g} s simulated in {result.wall_time:.2f} s wall "
          f"({info['real_time_factor']:.1f}x real time)")
    if result.timing:
        tm = result.timing
        print(f"  real time: {tm['deadline_misses']} deadline misses; step latency p50 "
              f"{tm['step_latency_p50_s'] * 1e6:.0f} us, p99 {tm['step_latency_p99_s'] * 1e6:.0f} us, "
              f"max {tm['step_latency_max_s'] * 1e6:.0f} us")
    if m is not None:
        from ..analysis.metrics import table

        print(table(m))
    _wrote(out, written)


def _wrote(out: Path, written) -> None:
    """The line naming the files a completed run wrote."""
    print(f"  wrote {out / 'results.csv'}, {out / 'metrics.json'}"
          + (", " + ", ".join(p.name for p in written) if written else ""))


def what_ran(scenario) -> dict:
    """metrics.json's record of what ran: ``components`` (instance -> model, FMU path and every
    parameter's value: the scenario's, else the model description's start; written as null
    where it is not a finite number, e.g. NaN for "not set", which JSON cannot spell) and
    ``roles`` (role -> instance or null)."""
    return {"components": {c.name: {"model": c.model, "fmu": str(c.fmu), "parameters": c.parameter_values()}
                           for c in scenario.components},
            "roles": scenario.metrics.by_role()}
