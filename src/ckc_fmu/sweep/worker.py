"""What a Dask worker runs: one co-simulation of a sweep, on FMU instances kept between runs.

Each worker process keeps, per (instance name, FMU content hash), one instantiated FMU
(:class:`PooledSlave`, around the slave of the component's FMI version). A run after the
first resets it (fmi2Reset, fmi3Reset) instead of unloading, re-extracting and
re-instantiating: FMI defines the state after a reset as the state after instantiation
(pythonfmu and pythonfmu3 create a fresh Python slave object), so a run does not depend on
what the worker ran before. An instance whose run failed is freed and instantiated afresh
next time (a failed FMU may not accept a reset).

The FMU files reach the worker as bytes (scattered once by the driver, so a remote cluster
needs ckc-fmu installed but not the driver's files); each process writes them once into its
own temporary folder, and every instance extracts into its own folder: no extraction folder
is shared between processes.
"""
from __future__ import annotations

import atexit
import os
import shutil
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Optional

from ..analysis.metrics import from_result
from ..core.errors import CkcError, InputError, RunError, RunFailed
from ..cosim.fmi import CallNames, LogSink, Slave, make_slave
from ..cosim.master import DivergenceError, simulate
from ..cosim.scenario import Scenario

#: the metrics of metrics.json a sweep row carries (circle fits and notes stay in the per-run file)
METRICS = ("max_path_deviation_mm", "rms_path_deviation_mm", "max_tracking_error_mm", "velocity_ratio",
           "peak_F1_N", "peak_F2_N")
STATUSES = ("ok", "diverged", "failed")

_POOL: dict[tuple[str, str], "PooledSlave"] = {}
_FILES: dict[str, Path] = {}
_DIR: Optional[Path] = None


class PooledSlave:
    """A :class:`~ckc_fmu.cosim.fmi.Slave` that outlives a run, around any slave: ``free()`` keeps
    it, the next ``instantiate()`` resets it (the slave's ``reset``) and routes its log to the
    new run's sink; :meth:`close` frees it. Every other verb is the slave's own."""

    def __init__(self, slave: Slave) -> None:
        self.slave = slave
        self.runs = 0
        self._live = False  # instantiated and not freed

    @property
    def name(self) -> str:
        return self.slave.name

    @property
    def calls(self) -> CallNames:
        return self.slave.calls

    # the hot calls: the slave's own, bound by its instantiate (taken once a run, not per step)
    @property
    def get_real(self):
        return self.slave.get_real

    @property
    def set_real(self):
        return self.slave.set_real

    @property
    def do_step(self):
        return self.slave.do_step

    def instantiate(self, log: LogSink) -> None:
        if self._live:
            self.slave.reset(log)
        else:
            self.slave.instantiate(log)
            self._live = True
        self.runs += 1

    def setup_experiment(self, start: float, stop: float) -> None:
        self.slave.setup_experiment(start, stop)

    def set_start(self, vr: int, type_: str, value) -> None:
        self.slave.set_start(vr, type_, value)

    def enter_initialization_mode(self) -> None:
        self.slave.enter_initialization_mode()

    def exit_initialization_mode(self) -> None:
        self.slave.exit_initialization_mode()

    def reset(self, log: LogSink) -> None:
        self.slave.reset(log)

    def terminate(self) -> None:
        self.slave.terminate()

    def free(self) -> None:  # kept for the next run of this worker
        pass

    def close(self) -> None:
        self._live = False
        self.slave.free()


def _local_fmu(digest: str, blob: bytes) -> Path:
    """This process's copy of an FMU, written once per content hash."""
    global _DIR
    if digest not in _FILES:
        if _DIR is None:
            _DIR = Path(tempfile.mkdtemp(prefix=f"ckc-fmu-sweep-{os.getpid()}-"))
            atexit.unregister(shutdown)  # (once, also when a shutdown emptied the folder before)
            atexit.register(shutdown)
        path = _DIR / f"{digest[:16]}.fmu"
        path.write_bytes(blob)
        _FILES[digest] = path
    return _FILES[digest]


def localize(scenario: Scenario, blobs: dict[str, bytes], digests: dict[str, str]) -> Scenario:
    """The scenario with each component's FMU replaced by this process's copy
    (``digests``: instance name -> content hash; ``blobs``: content hash -> bytes)."""
    comps = tuple(replace(c, fmu=_local_fmu(digests[c.name], blobs[digests[c.name]])) for c in scenario.components)
    return replace(scenario, components=comps)


def slaves_for(scenario: Scenario, digests: dict[str, str]) -> list[PooledSlave]:
    """The pooled instance of every component (created on first use)."""
    out = []
    for c in scenario.components:
        key = (c.name, digests[c.name])
        if key not in _POOL:
            # each worker process extracts its own copy, never shared
            _POOL[key] = PooledSlave(make_slave(c, private_extraction=True))
        out.append(_POOL[key])
    return out


def discard(slaves) -> None:
    """Free instances whose run failed; the next run instantiates them afresh."""
    for s in slaves:
        try:
            s.close()
        finally:
            for k, v in list(_POOL.items()):
                if v is s:
                    del _POOL[k]


def shutdown() -> None:
    """Free every pooled instance and remove this process's FMU copies (a later run writes
    them again, into a new folder)."""
    global _DIR
    discard(list(_POOL.values()))
    _FILES.clear()
    if _DIR is not None:
        shutil.rmtree(_DIR, ignore_errors=True)
        _DIR = None


def worker_name() -> str:
    try:
        from distributed import get_worker

        w = get_worker()
        return str(w.name if w.name is not None else w.address)
    except (ImportError, ValueError):
        return f"pid {os.getpid()}"


def run_one(run: int, scenario: Scenario, blobs: dict[str, bytes], digests: dict[str, str],
            keep: bool) -> tuple[dict, Optional[tuple]]:
    """One run of a sweep: (row, (columns, data) if keep else None). Never raises for a
    failing or diverging run: the row's status says what happened."""
    scenario = localize(scenario, blobs, digests)
    slaves = slaves_for(scenario, digests)
    log = LogSink(level=99)  # keep the FMU messages, print none
    w0 = time.perf_counter()
    status, error, result = "ok", "", None
    try:
        result = simulate(scenario, slaves, log=log, realtime=False)
    except RunFailed as exc:
        result, error = exc.result, str(exc)
        if isinstance(exc.cause, DivergenceError):
            status = "diverged"
        else:
            status = "failed"
            discard(slaves)
    except (RunError, InputError) as exc:  # refused before it started or at initialization: nothing recorded
        status, error = "failed", str(exc)
        discard(slaves)
    row = {"run": run, "status": status, "error": error}
    row.update(_metrics(result, scenario, status))
    row.update(steps=0 if result is None else int(result.steps), wall_time_s=time.perf_counter() - w0,
               worker=worker_name())
    data = (result.columns, result.data) if keep and result is not None else None
    return row, data


def _metrics(result, scenario: Scenario, status: str) -> dict:
    nan = float("nan")
    out = {k: nan for k in METRICS}
    r = scenario.metrics
    if result is None or status != "ok" or None in (r.path, r.controller, r.plant):
        return out  # the report's metrics are those of a completed run
    try:
        m = from_result(result, scenario).as_dict()
    except CkcError:  # e.g. a run that ends before its tracking window opens
        return out
    out.update({k: float(m[k]) for k in METRICS})
    return out
