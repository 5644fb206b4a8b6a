"""A running master's rows for live pages (``ckc-fmu run --live``), and the pages' Stop.

Two processes, so that watching costs the master (and a real-time loop's deadlines) as
little as possible:

* in the run's process, :class:`LiveRun`: at most :data:`RATE` times a second the master's
  per-row guard copies the rows recorded since the last batch from the observer's
  preallocated array (``rows``, ``n``), thinned (the newest always kept, every last row at
  the end), and writes them as raw float64 bytes to a pipe in one non-blocking write: a few
  microseconds in the master's own thread (no second thread contending for the GIL with a
  real-time loop), a clock read per recorded row otherwise;
* in a page-server process (spawned before the run starts, niced), :class:`PageFeed`: turns
  each batch into page series (:func:`.page.series`), encodes it once, queues it for every
  page watching (a slow or closed page is dropped, never waited for) and serves the pages
  (:mod:`.server`).

Stop: a page's POST /stop reaches the run's process over a second pipe; :meth:`LiveRun.guarding`
wraps the master's divergence guard (called once per recorded row) and raises
:class:`StoppedFromView` (a RunError, as a divergence is) at the next recorded row, so the run
ends the way the guard ends it: the master stops stepping, terminates every FMU (a
HardwarePlant writes zero forces), keeps every recorded row, exit 1.
"""
from __future__ import annotations

import json
import math
import multiprocessing
import os
import queue
import select
import struct
import threading
import time
from typing import Callable, Optional

import numpy as np

from ...core.errors import InputError, RunError
from . import page

#: batches pushed per second of wall time (the page redraws at this rate)
RATE = 25.0
#: rows at most in one batch (thinned evenly, the newest always kept): 500 rows a second
#: drawn, whatever the step, so that a long run's page stays light
MAX_BATCH = 20
#: batches a page may fall behind before it is dropped
BACKLOG = 250
#: [s] at most this long at the end for the pages to receive the last rows and the end
LINGER = 3.0
#: [s] at most this long for the page server to start
START_TIMEOUT = 60.0


class StoppedFromView(RunError):
    """A live page's Stop: the run ended like a divergence, its rows kept."""


# ---------------------------------------------------------------------------------------------
# the run's side

class LiveRun:
    """The live pages of one run, from the run's process (see the module docstring).

    Made by :func:`start` before the run; the master calls :meth:`guarding` and :meth:`attach`
    (``simulate(..., watch=live)``); :meth:`finish` after the run. ``url`` and ``token`` are
    the page server's.

    Everything happens in the master's own thread, in the per-row guard: no second thread
    contends for the GIL with a real-time loop. At most :data:`RATE` times a second the guard
    writes the rows recorded since the last batch, thinned, to the pipe in one non-blocking
    write of at most PIPE_BUF bytes (atomic: whole or not at all); when the page server is
    behind and the pipe full, the batch waits for the next time, never the master."""

    def __init__(self, proc, rows_out, control_in, url: str, token: Optional[str], width: int) -> None:
        self.proc, self.rows_out, self.control_in = proc, rows_out, control_in
        self.url, self.token = url, token
        self.fd = rows_out.fileno()
        os.set_blocking(self.fd, False)
        #: rows per batch: as many as fit in one atomic pipe write, at most MAX_BATCH
        self.batch_rows = max(1, min(MAX_BATCH, (select.PIPE_BUF - _HEAD.size) // (8 * width)))
        self.observer = None
        self.sent = 0
        self.stop_reason: Optional[str] = None
        self.next_send = 0.0

    def guarding(self, guard: Optional[Callable]) -> Callable:
        """The master's per-row guard, with the pages' batch (at most RATE times a second)
        and their Stop."""
        period, clock = 1.0 / RATE, time.perf_counter

        def check(t: float, row) -> None:
            now = clock()
            if now >= self.next_send:
                self.next_send = now + period
                self._push_new()
                self._read_control()
            if self.stop_reason is not None:
                raise StoppedFromView(f"{self.stop_reason} at t = {t:.6g} s")
            if guard is not None:
                guard(t, row)
        return check

    def attach(self, observer) -> None:
        """Feed the pages from ``observer`` (the master's, with ``rows`` and ``n``)."""
        self.observer = observer

    def finish(self, status: str, metrics: Optional[list] = None) -> None:
        """The run is over: the rows not yet sent (the last one included), then the end; waits
        (at most :data:`LINGER` s) for the pages to have it, then stops the page server."""
        try:
            os.set_blocking(self.fd, True)
            while self._push_new():
                pass
            end = json.dumps({"done": True, "status": status, "metrics": metrics}, allow_nan=False).encode()
            os.write(self.fd, _HEAD.pack(b"E", len(end)) + end)
        except (OSError, ValueError):  # the page server is gone: nothing to tell
            pass
        self.proc.join(LINGER + 2.0)
        if self.proc.is_alive():
            self.proc.terminate()
            self.proc.join(2.0)
        self.rows_out.close()
        self.control_in.close()

    def _read_control(self) -> None:
        try:
            while self.control_in.poll():
                msg = self.control_in.recv()
                if msg[0] == "stop" and self.stop_reason is None:
                    self.stop_reason = msg[1]
        except (OSError, EOFError):  # the page server died: the run goes on unwatched
            pass

    def _push_new(self) -> bool:
        """Write the rows since the last batch (thinned; the newest kept); whether rows are left."""
        obs = self.observer
        if obs is None:
            return False
        n = obs.n
        if n <= self.sent:
            return False
        stride = max(1, math.ceil((n - self.sent) / self.batch_rows))
        idx = np.arange(self.sent, n, stride)
        if idx[-1] != n - 1:
            idx = np.append(idx, n - 1)
        payload = obs.rows[idx].tobytes()
        try:
            os.write(self.fd, _HEAD.pack(b"R", len(payload)) + payload)
        except BlockingIOError:  # the page server is behind: these rows go with the next batch
            return False
        except OSError:  # the page server is gone
            self.observer = None
            return False
        self.sent = n
        return False


#: a frame on the rows pipe: kind (b"R" rows as float64, b"E" the end as JSON), payload length
_HEAD = struct.Struct("<cI")


def start(scenario, host: str, port: int) -> LiveRun:
    """Spawn the page server of a validated scenario about to run (its robot and path drawn
    with its own parameters, as ``view`` draws the finished run); InputError if it cannot
    serve (the port in use, an address not of this machine)."""
    static, columns, roles, robot, trajectory = _page_of(scenario)
    ctx = multiprocessing.get_context("spawn")
    rows_in, rows_out = ctx.Pipe(duplex=False)
    control_in, control_out = ctx.Pipe(duplex=False)
    ready_in, ready_out = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_serve, name="ckc-fmu live page",
                       args=(rows_in, control_out, ready_out, static, columns, roles, robot, trajectory, host, port),
                       daemon=True)
    proc.start()
    rows_in.close()
    control_out.close()
    ready_out.close()
    if not ready_in.poll(START_TIMEOUT):
        proc.terminate()
        raise RunError(f"the live page server did not start within {START_TIMEOUT:g} s")
    try:
        said = ready_in.recv()
    except EOFError:
        said = ("error", "the live page server ended before it started")
    ready_in.close()
    if said[0] != "ready":
        proc.join(5.0)
        raise InputError(said[1])
    return LiveRun(proc, rows_out, control_in, said[1], said[2], len(columns))


def _page_of(scenario):
    """(static page data, columns, roles, robot, trajectory) of a scenario about to run."""
    from pathlib import Path

    from ...core.roles import ROLES
    from ..rundir import robot_and_path

    columns = ("time",) + tuple(f"{i}.{v}" for i, v in scenario.record)
    components = {c.name: {"model": c.model, "parameters": c.parameter_values()} for c in scenario.components}
    roles = {r: getattr(scenario.metrics, r) for r in ROLES}
    robot, trajectory = robot_and_path(Path(scenario.file or scenario.name), components, roles)
    ex = scenario.experiment
    static = {"title": f"{scenario.name} (live: {ex.start:g} .. {ex.stop:g} s"
                       f"{', real time' if ex.realtime else ''})",
              "live": True, "source": str(scenario.file or scenario.name), "metrics": [], "window": None,
              "columns": list(columns[1:]), "values": [[] for _ in columns[1:]],
              "rows": page.series(columns, np.empty((0, len(columns))), roles, robot, trajectory)}
    static.update(page.static_part(robot, trajectory, roles))
    return static, columns, roles, robot, trajectory


# ---------------------------------------------------------------------------------------------
# the page server's side

def _serve(rows_in, control_out, ready_out, static, columns, roles, robot, trajectory, host, port) -> None:
    """The page-server process: serve the pages, feed them every batch, until the run's end."""
    from .server import PageServer

    try:
        os.nice(5)  # the run's process wins the CPU over its pages
    except OSError:
        pass
    feed = PageFeed(columns, roles, robot, trajectory, static, control_out)
    try:
        server = PageServer({"/": feed.html}, host=host, port=port, feed=feed).start()
    except InputError as exc:
        ready_out.send(("error", str(exc)))
        return
    feed.html()  # made before the run starts stepping
    ready_out.send(("ready", server.url, server.token))
    ready_out.close()
    width = len(columns)
    try:
        for kind, payload in _frames(rows_in.fileno()):
            if kind == b"R":
                feed.batch(np.frombuffer(payload, dtype=np.float64).reshape(-1, width))
            else:
                feed.end(json.loads(payload))
                break
        else:  # the run's process is gone
            feed.end({"done": True, "status": "the run's process ended"})
    finally:
        server.close()


def _frames(fd: int):
    """The frames written to the rows pipe, in order, until it closes."""
    buf = b""
    while True:
        while len(buf) >= _HEAD.size:
            kind, size = _HEAD.unpack_from(buf)
            if len(buf) < _HEAD.size + size:
                break
            yield kind, buf[_HEAD.size:_HEAD.size + size]
            buf = buf[_HEAD.size + size:]
        try:
            data = os.read(fd, 1 << 16)
        except OSError:
            return
        if not data:
            return
        buf += data


class PageFeed:
    """Rows of one run for its live pages, in the page-server process (see the module docstring)."""

    def __init__(self, columns, roles, robot, trajectory, static: dict, control_out) -> None:
        from ..metrics import extended

        self.columns, self.roles, self.robot, self.trajectory = tuple(columns), roles, robot, trajectory
        self.curve = extended(trajectory)   # made once: each batch measures its deviation to it
        self.static, self.control_out = static, control_out
        self.ended = False
        self._subs: list[queue.Queue] = []
        self._history: list[dict] = []  # every batch so far: a page opened late starts from them
        self._lock = threading.Lock()
        self._html: Optional[str] = None

    def html(self) -> str:
        """The live page (it starts empty and asks for the rows so far on its event stream)."""
        if self._html is None:
            self._html = page.html(self.static)
        return self._html

    def subscribe(self) -> queue.Queue:
        """A new page's queue of encoded messages (bytes; None at the end), starting with every row so far."""
        q: queue.Queue = queue.Queue(maxsize=BACKLOG + 1)
        with self._lock:
            if self._history:
                q.put(_encode(_merged(self._history)))
            if self.ended:
                q.put(None)
            else:
                self._subs.append(q)
        return q

    def unsubscribe(self, q: queue.Queue) -> None:
        with self._lock:
            if q in self._subs:
                self._subs.remove(q)

    def stop(self, reason: str) -> str:
        """A page's Stop, passed to the run's process: the run stops at its next recorded row."""
        if self.ended:
            return "the run had already ended"
        try:
            self.control_out.send(("stop", reason))
        except OSError:
            return "the run's process is gone"
        return "stopping: the run ends at its next recorded row, every row is kept"

    def batch(self, rows: np.ndarray) -> None:
        msg = {"rows": page.series(self.columns, rows, self.roles, self.robot, self.trajectory, self.curve),
               "values": [page.json_floats(rows[:, k]) for k in range(1, rows.shape[1])],
               "status": f"running: t = {rows[-1, 0]:.3f} s"}
        self._broadcast(msg)

    def end(self, msg: dict) -> None:
        self._broadcast(msg)
        with self._lock:
            self.ended = True
            for q in self._subs:
                try:
                    q.put_nowait(None)
                except queue.Full:
                    pass
        # the pages' writers unsubscribe once they have sent the end (a page that stopped
        # reading is given up after a moment: the run's outputs are written already)
        deadline = time.monotonic() + LINGER
        while time.monotonic() < deadline:
            with self._lock:
                if not self._subs:
                    break
            time.sleep(0.02)

    def _broadcast(self, msg: dict) -> None:
        data = _encode(msg)  # once for every page
        with self._lock:
            if "rows" in msg:
                self._history.append(msg)
            for q in list(self._subs):
                try:
                    q.put_nowait(data)
                except queue.Full:  # a page that stopped reading: dropped, never waited for
                    self._subs.remove(q)


def _encode(msg: dict) -> bytes:
    return json.dumps(msg, separators=(",", ":"), allow_nan=False).encode()


def _merged(batches: list[dict]) -> dict:
    """One message holding every batch so far (for a page that opens during the run)."""
    rows: dict = {}
    values: list = []
    for b in batches:
        for k, v in b["rows"].items():
            rows.setdefault(k, []).extend(v)
        for k, v in enumerate(b["values"]):
            if k == len(values):
                values.append([])
            values[k].extend(v)
    return {"rows": rows, "values": values, "status": batches[-1]["status"]}
