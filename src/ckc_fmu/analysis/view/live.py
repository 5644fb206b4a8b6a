"""A running master's rows for live pages (``ckc-fmu run --live``), and the pages' Stop.

The master records into its observer's preallocated array (``rows``, ``n``); this feed reads
that array from its own thread at :data:`RATE` batches per second, so the master does no
work for the pages: no copy, no call per step. Each batch is the rows recorded since the
last one, thinned to at most :data:`MAX_BATCH` rows (always keeping the newest, and at the
end every last row), turned into page series (:func:`.page.series`) once and queued for
every page watching (a slow or closed page never holds the run back: its queue is dropped).

Stop: :meth:`LiveFeed.guarding` wraps the master's divergence guard (called once per
recorded row); after a page asked to stop, it raises :class:`StoppedFromView` (a RunError,
as a divergence is), so the run ends the way the guard ends it: the master stops stepping,
terminates every FMU (a HardwarePlant writes zero forces), keeps every recorded row, exit 1.
"""
from __future__ import annotations

import json
import math
import queue
import threading
import time
from typing import Callable, Optional

import numpy as np

from ...core.errors import RunError
from . import page

#: batches pushed per second of wall time (the page redraws at this rate)
RATE = 25.0
#: rows at most in one batch (thinned evenly, the newest always kept)
MAX_BATCH = 60
#: batches a page may fall behind before it is dropped
BACKLOG = 250
#: [s] at most this long at the end for the pages to receive the last rows and the end
LINGER = 3.0


class StoppedFromView(RunError):
    """A live page's Stop: the run ended like a divergence, its rows kept."""


class LiveFeed:
    """Rows of one run for its live pages. ``static``: the page data that does not change
    (see :func:`.page.static_part` and :func:`live_page`); ``columns``, ``roles``, ``robot``,
    ``trajectory``: as for :func:`.page.series`."""

    def __init__(self, columns, roles, robot, trajectory, static: dict) -> None:
        # (made by :func:`feed_for` from a scenario)
        self.columns, self.roles, self.robot, self.trajectory = tuple(columns), roles, robot, trajectory
        from ..metrics import extended

        self.curve = extended(trajectory)   # made once: each batch measures its deviation to it
        self.static = static
        self.observer = None
        self.sent = 0                 # rows of the observer already pushed
        self.stop_reason: Optional[str] = None
        self.stopped_at: Optional[float] = None
        self._subs: list[queue.Queue] = []
        self._history: list[dict] = []  # every batch so far: a page opened late starts from them
        self._lock = threading.Lock()
        self._done = threading.Event()
        self._thread: Optional[threading.Thread] = None
        self.batches = 0
        self._html: Optional[str] = None

    # -- the master's side -----------------------------------------------------------------
    def attach(self, observer) -> None:
        """Start feeding from ``observer`` (the master's, with ``rows`` and ``n``)."""
        self.observer = observer
        self._thread = threading.Thread(target=self._pump, name="ckc-live", daemon=True)
        self._thread.start()

    def guarding(self, guard: Optional[Callable]) -> Callable:
        """The master's per-row guard, with the pages' Stop checked first."""
        def check(t: float, row) -> None:
            if self.stop_reason is not None:
                self.stopped_at = t
                raise StoppedFromView(f"{self.stop_reason} at t = {t:.6g} s")
            if guard is not None:
                guard(t, row)
        return check

    def finish(self, status: str, metrics: Optional[list] = None) -> None:
        """The run is over: push the rows not yet sent (the last one included), then the end."""
        self._done.set()
        if self._thread is not None:
            self._thread.join()
        self._push_new()
        self._broadcast({"done": True, "status": status, "metrics": metrics})
        with self._lock:
            for q in self._subs:
                try:
                    q.put_nowait(None)
                except queue.Full:
                    pass
        # the pages' writers unsubscribe once they have sent the end (a dead page: given up at once
        # by its writer; a slow one: given up after a moment, the run's outputs are already written)
        deadline = time.monotonic() + LINGER
        while time.monotonic() < deadline:
            with self._lock:
                if not self._subs:
                    break
            time.sleep(0.02)

    # -- the pages' side -------------------------------------------------------------------
    def html(self) -> str:
        """The live page (it starts empty and asks for the rows so far on its event stream);
        made once, before the run starts, so that serving it costs the running master nothing."""
        if self._html is None:
            self._html = page.html(self.static)
        return self._html

    def subscribe(self) -> queue.Queue:
        """A new page's queue of encoded messages (bytes; None at the end), starting with every row so far."""
        q: queue.Queue = queue.Queue(maxsize=BACKLOG + 1)
        with self._lock:
            if self._history:
                q.put(_encode(_merged(self._history)))
            self._subs.append(q)
        return q

    def unsubscribe(self, q: queue.Queue) -> None:
        with self._lock:
            if q in self._subs:
                self._subs.remove(q)

    def stop(self, reason: str) -> str:
        """A page's Stop: the run stops at its next recorded row (said back to the page)."""
        if self._done.is_set():
            return "the run had already ended"
        if self.stop_reason is None:
            self.stop_reason = reason
        return "stopping: the run ends at its next recorded row, every row is kept"

    # -- the feed --------------------------------------------------------------------------
    def _pump(self) -> None:
        period = 1.0 / RATE
        while not self._done.wait(period):
            self._push_new()

    def _push_new(self) -> None:
        obs = self.observer
        if obs is None:
            return
        n = obs.n
        if n <= self.sent:
            return
        stride = max(1, math.ceil((n - self.sent) / MAX_BATCH))
        idx = np.arange(self.sent, n, stride)
        if idx[-1] != n - 1:
            idx = np.append(idx, n - 1)
        rows = obs.rows[idx]   # a copy: the master goes on writing its array
        self.sent = n
        msg = {"rows": page.series(self.columns, rows, self.roles, self.robot, self.trajectory, self.curve),
               "values": [page._list(rows[:, k]) for k in range(1, rows.shape[1])],
               "status": f"running: t = {rows[-1, 0]:.3f} s"}
        self.batches += 1
        self._broadcast(msg)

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


def feed_for(scenario) -> LiveFeed:
    """The feed of a validated scenario about to run: its recorded columns, its roles, and the
    robot and path drawn with its own parameters (as ``view`` draws the finished run)."""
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
    return LiveFeed(columns, roles, robot, trajectory, static)
