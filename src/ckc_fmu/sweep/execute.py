"""Running a sweep on Dask: a LocalCluster of worker processes, or an existing cluster.

The driver validates every run's scenario before anything starts (the sweep file's
values go through the same checks as ``ckc-fmu run --set``), scatters the FMU files to
the workers once, submits one task per run (``worker.run_one``), and appends each row to
the table the moment its run finishes. A failing or diverging run is a row; a worker that
dies has its runs retried by Dask on the others; Ctrl-C cancels what is in flight and
keeps every finished row.

Call order: :func:`prepare` (validation, no Dask) -> :func:`connect` -> :func:`execute`.
"""
from __future__ import annotations

import functools
import hashlib
import logging
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

from ..core.errors import InputError, RunError
from ..cosim import scenario as scen
from . import worker
from .spec import Sweep
from .table import RunTable

#: seconds to wait for a scheduler to answer, and for an existing cluster to have a worker
CONNECT_TIMEOUT = float(os.environ.get("CKC_FMU_DASK_TIMEOUT", "10"))


@dataclass(frozen=True)
class Prepared:
    """The validated scenario of every run still to do, and the FMU files they use
    (digests: instance -> sha256 of its FMU file; files: sha256 -> path)."""

    scenarios: dict[int, scen.Scenario]
    digests: dict[str, str]
    files: dict[str, Path]


def prepare(sweep: Sweep, todo: list[int], resolve_model: scen.ResolveModel) -> Prepared:
    """Build and validate the scenario of every run in ``todo`` (InputError naming the
    sweep file, the run and its values otherwise); model descriptions are read and models
    resolved once."""
    describe = functools.lru_cache(maxsize=None)(scen.describe_fmu)
    resolve = functools.lru_cache(maxsize=None)(resolve_model)
    scenarios = {}
    for run in todo:
        try:
            scenarios[run] = scen.load(sweep.scenario_file, sweep.run_overrides(run), describe=describe,
                                       resolve_model=resolve)
        except InputError as exc:
            values = ", ".join(f"{k}={v!r}" for k, v in sweep.runs[run])
            raise InputError(f"{sweep.file}: run {run} ({values}): {exc}") from None
    base = scenarios[todo[0]] if todo else scen.load(sweep.scenario_file, sweep.overrides, describe=describe,
                                                      resolve_model=resolve)
    files: dict[str, Path] = {}
    digests = {}
    for c in base.components:
        digest = hashlib.sha256(Path(c.fmu).read_bytes()).hexdigest()
        digests[c.name] = digest
        files[digest] = Path(c.fmu)
    return Prepared(scenarios, digests, files)


def connect(scheduler: Optional[str], workers: int):
    """(client, cluster or None): a LocalCluster of ``workers`` single-threaded processes,
    or a client of the cluster at ``scheduler`` (RunError naming the address if it cannot
    be reached within CONNECT_TIMEOUT or has no worker running ckc-fmu)."""
    from distributed import Client, LocalCluster

    if scheduler is None:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.ERROR)
        return Client(cluster), cluster
    if "://" not in scheduler:
        raise InputError(f"--scheduler {scheduler!r}: expected an address like tcp://HOST:PORT")
    try:
        client = Client(scheduler, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError, ValueError) as exc:
        raise RunError(f"cannot reach the Dask scheduler at {scheduler} within {CONNECT_TIMEOUT:g} s: "
                       f"{exc or type(exc).__name__}") from None
    try:
        client.wait_for_workers(1, timeout=CONNECT_TIMEOUT)
        _check_workers(client, scheduler)
    except BaseException:
        client.close()
        raise
    return client, None


def disconnect(client, cluster) -> None:
    """Close the client and a cluster this command started; the heartbeats that the closing
    scheduler cuts off are not errors of the sweep (their log lines are silenced)."""
    for name in ("distributed", "distributed.worker", "distributed.nanny", "distributed.core"):
        logging.getLogger(name).setLevel(logging.CRITICAL)
    client.close()
    if cluster is not None:
        cluster.close()


def _check_workers(client, scheduler: str) -> None:
    from .. import __version__

    try:
        versions = client.run(_worker_version)
    except TimeoutError:
        raise RunError(f"the Dask cluster at {scheduler} has no worker (none joined within "
                       f"{CONNECT_TIMEOUT:g} s)") from None
    bad = {w: v for w, v in versions.items() if v != __version__}
    if bad:
        raise RunError(f"workers of the Dask cluster at {scheduler} do not run ckc-fmu {__version__}: "
                       + ", ".join(f"{w}: {v}" for w, v in bad.items()))


def _worker_version() -> str:
    try:
        from .. import __version__

        return __version__
    except ImportError:  # pragma: no cover - a worker without ckc-fmu cannot even unpickle this
        return "not installed"


def execute(sweep: Sweep, prepared: Prepared, table: RunTable, client, keep_dir: Optional[Path],
            progress: Callable[[RunTable, int], None]) -> None:
    """Submit every prepared run and record the rows as they finish (see module docstring)."""
    from distributed import as_completed

    blobs = client.scatter({d: p.read_bytes() for d, p in prepared.files.items()}, broadcast=True)
    token = hashlib.sha256(f"{sweep.file}{time.time()}{os.getpid()}".encode()).hexdigest()[:8]
    futures = [client.submit(worker.run_one, run, s, blobs, prepared.digests, keep_dir is not None,
                             key=f"ckc-run-{run}-{token}", pure=False)
               for run, s in sorted(prepared.scenarios.items())]
    total = len(futures)
    try:
        for fut in as_completed(futures):
            row, data = _outcome(fut)
            table.append(row)
            if keep_dir is not None and data is not None:
                _keep(keep_dir, row["run"], data)
            progress(table, total)
    except KeyboardInterrupt:
        client.cancel(futures)
        raise


def _outcome(fut) -> tuple[dict, Optional[tuple]]:
    """A task's (row, data); a task that raised (a worker bug, not a run failure) is a failed row."""
    run = int(fut.key.split("-")[2])
    try:
        return fut.result()
    except Exception as exc:
        nan = math.nan
        row = {"run": run, "status": "failed", "error": f"worker error: {type(exc).__name__}: {exc}",
               **{k: nan for k in worker.METRICS}, "steps": 0, "wall_time_s": nan, "worker": ""}
        return row, None


def _keep(keep_dir: Path, run: int, data: tuple) -> None:
    from ..cosim.results import write_csv

    folder = keep_dir / f"{run:05d}"
    folder.mkdir(parents=True, exist_ok=True)
    write_csv(folder / "results.csv", *data)


class Progress:
    """runs done / failed / diverged and an ETA on stderr (nothing when quiet): one line redrawn
    in place on a terminal; otherwise (a pipe, a log) a line per tenth of the runs done."""

    def __init__(self, quiet: bool, already: int, stream=None) -> None:
        self.quiet, self.already = quiet, already
        self.stream = stream if stream is not None else sys.stderr
        try:
            self.tty = bool(self.stream.isatty())
        except (AttributeError, ValueError, OSError):
            self.tty = False
        self.w0 = time.perf_counter()
        self.last = 0.0
        self.tenths = -1  # the last tenth of the runs reported off a terminal

    def __call__(self, table: RunTable, total: int) -> None:
        if self.quiet:
            return
        done = len(table.rows) - self.already
        now = time.perf_counter()
        tenths = 10 * done // total if total else 10
        if (now - self.last < 0.2 and done < total) if self.tty else tenths <= self.tenths:
            return
        self.last, self.tenths = now, tenths
        c = table.counts()
        rate = done / (now - self.w0) if now > self.w0 else 0.0
        eta = (total - done) / rate if rate > 0 else math.inf
        bar = "#" * int(30 * done / total) if total else ""
        left = f", ETA {eta:4.0f} s" if math.isfinite(eta) and done < total else ""
        line = f"  [{bar:<30}] {done}/{total} runs, {c['failed']} failed, {c['diverged']} diverged{left}"
        self.stream.write((f"\r{line}   " + ("\n" if done >= total else "")) if self.tty else f"{line}\n")
        self.stream.flush()
