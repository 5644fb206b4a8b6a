"""The co-simulation master: fixed communication step, Gauss-Seidel or Jacobi.

The run reads like the FMI 2.0 call sequence (per component):

    instantiate -> setupExperiment -> start values -> enterInitializationMode
    -> exchange connected values (inputs consistent at t0) -> exitInitializationMode
    -> loop { set inputs, get outputs, observe, doStep }  (t_k = t0 + k h, integer k)
    -> terminate -> freeInstance

on every path out (normal end, FMU error, divergence, Ctrl-C): :func:`simulate` frees
every instance it instantiated in a ``finally``.

Algorithms (built once into a schedule of pre-bound calls on ctypes arrays; the loop does
no allocation and no dictionary walks):

* **Gauss-Seidel**: at each communication point t_k the outputs that depend on no input
  (the plant's, the path's: valid after the previous doStep) are read first; then the
  direct-feedthrough components (the controller), in the order of the connection graph,
  get their inputs of time t_k and are read, so their outputs see same-instant inputs:
  zero added delay. Then every remaining input is set and every component steps
  t_k -> t_{k+1}. A cycle of direct-feedthrough dependencies is an algebraic loop, which
  the master reports instead of running.
* **Jacobi**: at t_k every output is read (a feedthrough output with the inputs set at
  t_{k-1}), then every input is set from those values and all components step: one
  communication step of delay on each feedthrough path.

Every value the master moves lives in one flat array (one slot per output, plus one per
recorded unconnected input); fmi2GetReal writes into it in place.
"""
from __future__ import annotations

import math
import os
import signal
import threading
import time
from ctypes import c_double, c_uint
from dataclasses import dataclass, field
from typing import Callable, Optional, Sequence

import numpy as np

from ..core.errors import InputError, RunError
from .scenario import Component, Scenario
from .slave import LEVELS, LogSink, Slave, make_fmu_slaves, status_name
from ..core.units import MM


class AlgebraicLoopError(RunError):
    """Direct-feedthrough outputs that depend on each other through connections."""


class DivergenceError(RunError):
    """The run left its guard (tracking error) or produced non-finite values."""


# ---------------------------------------------------------------------------------------------
# results

@dataclass
class Result:
    """What a run recorded.

    columns : ('time', 'inst.var', ...); data : (rows, columns) ndarray, SI units;
    completed : the run reached the stop time; error : message of the failure (or None);
    steps : communication steps taken; wall_time : [s] of the stepping loop;
    timing : realtime statistics (None unless paced); log : FMU messages (instance, status, category, text).
    """

    columns: tuple[str, ...]
    data: np.ndarray
    completed: bool
    error: Optional[str] = None
    steps: int = 0
    wall_time: float = 0.0
    timing: Optional[dict] = None
    log: list = field(default_factory=list)

    def column(self, name: str) -> np.ndarray:
        return self.data[:, self.columns.index(name)]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.column(name)

    @property
    def time(self) -> np.ndarray:
        return self.data[:, 0]


class Observer:
    """Records the value slots ``index`` at every ``every``-th communication point into a
    preallocated (rows, 1 + len(index)) array (no per-step allocation)."""

    def __init__(self, columns: Sequence[str], index: Sequence[int], every: int, steps: int) -> None:
        self.columns = ("time",) + tuple(columns)
        self.index = np.asarray(index, dtype=np.intp)
        self.every = int(every)
        self.rows = np.empty((steps // self.every + 2, 1 + len(index)))
        self.n = 0

    def observe(self, t: float, values: np.ndarray) -> np.ndarray:
        row = self.rows[self.n]
        row[0] = t
        np.take(values, self.index, out=row[1:])
        self.n += 1
        return row

    @property
    def data(self) -> np.ndarray:
        return self.rows[: self.n]


# ---------------------------------------------------------------------------------------------
# the schedule

@dataclass
class _Group:
    """One fmi2GetReal / fmi2SetReal call: a slave's call, a vr array, its length, a value buffer
    (for gets: a view into the value slots; for sets: its own buffer plus the slot indices to gather)."""

    slave: Slave
    what: str
    vr: object
    n: int
    buf: object
    src: Optional[np.ndarray] = None
    npbuf: Optional[np.ndarray] = None


def _vr_array(vrs: Sequence[int]):
    return (c_uint * len(vrs))(*vrs)


class _Plan:
    """Value slots and the call groups of one scenario and algorithm (built once)."""

    def __init__(self, scenario: Scenario, slaves: Sequence[Slave]) -> None:
        comps = scenario.components
        self.slaves = {c.name: s for c, s in zip(comps, slaves)}
        self.slot: dict[tuple[str, str], int] = {}
        # outputs: per component, "early" (depend on no input) then "late" (feedthrough)
        self.early: dict[str, list[str]] = {}
        self.late: dict[str, list[str]] = {}
        for c in comps:
            outs = [v for v in c.outputs if v.type == "Real"]
            self.early[c.name] = [v.name for v in outs if v.depends == ()]
            self.late[c.name] = [v.name for v in outs if v.depends != ()]
            for vname in self.early[c.name] + self.late[c.name]:
                self.slot[(c.name, vname)] = len(self.slot)
        self.source = {conn.target: conn.source for conn in scenario.connections}
        # recorded unconnected inputs get a slot holding their (constant) value
        self.constants: list[tuple[int, float]] = []
        for inst, var in scenario.record:
            c = scenario.component(inst)
            info = c.variables[var]
            if info.causality == "input" and (inst, var) not in self.source and (inst, var) not in self.slot:
                self.slot[(inst, var)] = len(self.slot)
                self.constants.append((self.slot[(inst, var)], float(c.parameter(var, 0.0))))
        self.values = (c_double * max(1, len(self.slot)))()
        self.np_values = np.frombuffer(self.values, dtype=np.float64)
        for i, v in self.constants:
            self.values[i] = v
        self.order = self._feedthrough_order(comps)

    def rec_index(self, inst: str, var: str) -> int:
        if (inst, var) in self.source:
            return self.slot[self.source[(inst, var)]]
        return self.slot[(inst, var)]

    def _feedthrough_order(self, comps: Sequence[Component]) -> list[str]:
        """Components with feedthrough outputs, ordered so each one's feedthrough inputs come
        from early outputs or from components earlier in the list; AlgebraicLoopError otherwise."""
        ft = [c for c in comps if self.late[c.name]]
        ft_inputs = {c.name: self.ft_inputs(c) for c in ft}
        deps: dict[str, set[str]] = {}
        for c in ft:
            deps[c.name] = set()
            for inp in ft_inputs[c.name]:
                src = self.source.get((c.name, inp))
                if src and src[1] in self.late.get(src[0], ()):
                    deps[c.name].add(src[0])
        order: list[str] = []
        pending = dict(deps)
        while pending:
            ready = [n for n, d in pending.items() if d <= set(order)]
            if not ready:
                loop = " -> ".join(sorted(pending))
                pairs = [f"{c}.{i} <- {self.source[(c, i)][0]}.{self.source[(c, i)][1]}"
                         for c in sorted(pending) for i in ft_inputs[c]
                         if (c, i) in self.source and self.source[(c, i)][0] in pending]
                raise AlgebraicLoopError(
                    f"algebraic loop: the direct-feedthrough outputs of {loop} depend on each other "
                    f"through {', '.join(pairs)}; break it with a component whose outputs do not depend "
                    "on its inputs at the same instant")
            for n in ready:
                order.append(n)
                del pending[n]
        return order

    def ft_inputs(self, c: Component) -> list[str]:
        """Inputs some feedthrough output of c depends on (None dependencies: every input)."""
        names: list[str] = []
        inputs = [v.name for v in c.inputs if v.type == "Real"]
        for o in self.late[c.name]:
            dep = c.variables[o].depends
            for i in (inputs if dep is None else dep):
                if i not in names:
                    names.append(i)
        return names

    def get_group(self, inst: str, names: Sequence[str]) -> Optional[_Group]:
        if not names:
            return None
        comp_vars = self._comp(inst).variables
        first = self.slot[(inst, names[0])]
        n = len(names)
        buf = (c_double * n).from_buffer(self.values, first * 8)
        return _Group(self.slaves[inst], "fmi2GetReal", _vr_array([comp_vars[v].vr for v in names]), n, buf)

    def set_group(self, inst: str, names: Sequence[str]) -> Optional[_Group]:
        names = [v for v in names if (inst, v) in self.source]
        if not names:
            return None
        comp_vars = self._comp(inst).variables
        n = len(names)
        buf = (c_double * n)()
        src = np.array([self.slot[self.source[(inst, v)]] for v in names], dtype=np.intp)
        return _Group(self.slaves[inst], "fmi2SetReal", _vr_array([comp_vars[v].vr for v in names]), n, buf,
                      src, np.frombuffer(buf, dtype=np.float64))

    def _comp(self, inst: str) -> Component:
        return self._components[inst]

    def build(self, scenario: Scenario, algorithm: str) -> tuple[list[_Group], list[_Group]]:
        """(evaluate, before_step) call lists for the algorithm: ``evaluate`` brings the value slots
        to t_k; ``before_step`` sets the inputs that the evaluation did not set."""
        self._components = {c.name: c for c in scenario.components}
        names = [c.name for c in scenario.components]
        evaluate: list[_Group] = []
        before: list[_Group] = []
        if algorithm == "gauss-seidel":
            evaluate += [g for n in names if (g := self.get_group(n, self.early[n]))]
            ft_set: dict[str, list[str]] = {}
            for n in self.order:
                ins = self.ft_inputs(self._components[n])
                ft_set[n] = ins
                if g := self.set_group(n, ins):
                    evaluate.append(g)
                if g := self.get_group(n, self.late[n]):
                    evaluate.append(g)
            for n in names:
                rest = [v.name for v in self._components[n].inputs if v.name not in ft_set.get(n, ())]
                if g := self.set_group(n, rest):
                    before.append(g)
        elif algorithm == "jacobi":
            for n in names:
                if g := self.get_group(n, self.early[n]):
                    evaluate.append(g)
                if g := self.get_group(n, self.late[n]):
                    evaluate.append(g)
            for n in names:
                if g := self.set_group(n, [v.name for v in self._components[n].inputs]):
                    before.append(g)
        else:
            raise RunError(f"unknown algorithm {algorithm!r}")
        return evaluate, before


def plan_order(scenario: Scenario) -> list[str]:
    """The Gauss-Seidel order of the direct-feedthrough components (AlgebraicLoopError on a loop)."""
    return _Plan(scenario, [None] * len(scenario.components)).order  # type: ignore[list-item]


# ---------------------------------------------------------------------------------------------
# the run

#: real-time pacing: the last part of each wait [s] is spent spinning instead of sleeping
#: (os-level sleeps overshoot by tens of microseconds and the woken process runs cold)
PACING_SPIN = float(os.environ.get("CKC_FMU_PACING_SPIN", "3e-4"))


@dataclass
class Pacing:
    """Real-time pacing statistics [s]: a step t_k -> t_k+1 (set inputs, get outputs, doStep) starts
    no earlier than wall time w0 + k h and misses its deadline when it ends after w0 + (k + 1) h;
    latency is the time from its start to the end of its doSteps."""

    latencies: np.ndarray
    misses: int = 0
    late_by_max: float = 0.0

    def summary(self, step: float) -> dict:
        lat = self.latencies
        return {"realtime": True, "step_s": step, "steps": int(lat.size), "deadline_misses": int(self.misses),
                "max_lateness_s": float(self.late_by_max),
                "step_latency_p50_s": float(np.percentile(lat, 50)) if lat.size else 0.0,
                "step_latency_p99_s": float(np.percentile(lat, 99)) if lat.size else 0.0,
                "step_latency_max_s": float(lat.max()) if lat.size else 0.0}


def simulate(scenario: Scenario, slaves: Optional[Sequence[Slave]] = None, *,
             log: Optional[LogSink] = None, progress: Optional[Callable[[float, float], None]] = None,
             realtime: Optional[bool] = None) -> Result:
    """Run a validated scenario; return what was recorded.

    slaves : one :class:`~ckc_fmu.cosim.slave.Slave` per component (default: the scenario's FMUs);
    log : where FMU messages go (default: stderr at the scenario's log level);
    progress : called as progress(t, stop) about ten times per second of wall time;
    realtime : pace the steps to the wall clock (default: the scenario's setting).

    An FMU error, a divergence (guard) or Ctrl-C stops the run; the returned Result (or the
    exception's ``.result``) holds every communication point recorded before it, and every
    instance is terminated (if initialized) and freed.
    """
    ex = scenario.experiment
    if slaves is None:
        slaves = make_fmu_slaves(scenario.components)
    if log is None:
        log = LogSink(level=LEVELS[ex.log_level])
    pace = ex.realtime if realtime is None else realtime
    plan = _Plan(scenario, slaves)           # may raise AlgebraicLoopError: nothing instantiated yet
    evaluate, before = plan.build(scenario, ex.algorithm)
    observer = Observer([f"{i}.{v}" for i, v in scenario.record],
                        [plan.rec_index(i, v) for i, v in scenario.record], ex.output_every, ex.steps)
    guard = _guard(scenario, plan)
    started: list[Slave] = []
    initialized: list[Slave] = []
    result = Result(observer.columns, observer.data, False, log=log.messages)
    t0, h, n_steps = ex.start, ex.step, ex.steps
    k = 0
    wall = 0.0
    pacing = None
    # Ctrl-C is deferred to the next communication point: a KeyboardInterrupt raised inside an
    # FMU's Python code would turn into an FMI fatal error of that FMU and could crash its
    # shutdown, so the handler only sets a flag that the loop checks between FMI calls.
    interrupted = [False]
    previous_handler = _defer_sigint(interrupted)
    try:
        # instantiate -> setupExperiment -> start values -> enterInitializationMode
        for comp, s in zip(scenario.components, slaves):
            s.instantiate(log)
            started.append(s)
            s.setup_experiment(t0, ex.stop)
            for name, value in comp.parameters:
                info = comp.variables[name]
                s.set_start(info.vr, info.type, value)
        for s in slaves:
            s.enter_initialization_mode()
            initialized.append(s)
        # exchange connected values so that every input holds its t0 value, then exit
        exchange = plan.build(scenario, "gauss-seidel")
        _run_groups(*exchange, plan.np_values, log, t0)
        for s in slaves:
            s.exit_initialization_mode()
        # FMUs that compute their outputs only when leaving initialization (pythonfmu-based
        # ones) publish them now: exchange once more, so every input holds its t0 value
        _run_groups(*exchange, plan.np_values, log, t0)
        if log.errors:
            _refuse_parameters(scenario, log)
            _fail_logged(log, 0, "initialization")
        # the loop (evaluate, before: built above, before anything was instantiated)
        every = observer.every
        values = plan.np_values
        do_steps = [(s.do_step, s.name) for s in slaves]
        ev = [(g.slave.get_real if g.src is None else g.slave.set_real, g.vr, g.n, g.buf, g.src, g.npbuf, g)
              for g in evaluate]
        bf = [(g.slave.set_real, g.vr, g.n, g.buf, g.src, g.npbuf, g) for g in before]
        take = np.take
        if pace:
            pacing = Pacing(np.empty(n_steps + 1))
            spin = min(PACING_SPIN, 0.5 * h)
        perf = time.perf_counter
        n_errors = log.errors
        w0 = perf()
        next_report = w0 + 0.1
        for k in range(n_steps + 1):
            t = t0 + k * h
            if interrupted[0]:
                raise KeyboardInterrupt
            if pace:
                target = w0 + k * h
                now = perf()
                if now < target - spin:  # sleep most of the wait, then spin: a sleeping process
                    time.sleep(target - spin - now)  # wakes up late and runs cold
                while perf() < target:
                    pass
                ts = perf()
            # set inputs / get outputs at t_k
            for call, vr, n, buf, src, npbuf, g in ev:
                if src is not None:
                    take(values, src, out=npbuf)
                if call(vr, n, buf) > 1:
                    _fail(g, t, log)
            if log.errors != n_errors:  # an FMU logged an error without failing the call
                _fail_logged(log, n_errors, f"t = {t:.6g} s")
            if k % every == 0 or k == n_steps:
                row = observer.observe(t, values)
                if guard is not None:
                    guard(t, row)
            if k == n_steps:
                break
            for call, vr, n, buf, src, npbuf, g in bf:
                take(values, src, out=npbuf)
                if call(vr, n, buf) > 1:
                    _fail(g, t, log)
            for step, name in do_steps:
                status = step(t, h, 1)
                if status > 1:
                    _fail_step(name, status, t, h, log)
            if pace:  # deadline: the step t_k -> t_k+1 must be done by wall time w0 + (k + 1) h
                te = perf()
                pacing.latencies[k] = te - ts
                late = te - (w0 + (k + 1) * h)
                if late > 0.0:
                    pacing.misses += 1
                    if late > pacing.late_by_max:
                        pacing.late_by_max = late
            if progress is not None and k & 63 == 0:
                now = perf()
                if now >= next_report:
                    progress(t, ex.stop)
                    next_report = now + 0.1
        wall = perf() - w0
        result.completed = True
    except BaseException as exc:
        result.error = str(exc) if not isinstance(exc, KeyboardInterrupt) else "interrupted (Ctrl-C)"
        result.data = observer.data
        result.steps = k
        if pacing is not None:
            pacing.latencies = pacing.latencies[:k]
            result.timing = pacing.summary(h)
        exc.result = result  # type: ignore[attr-defined]
        raise
    finally:
        _shutdown(started, initialized, log)
        _restore_sigint(previous_handler)
    result.data = observer.data
    result.steps = n_steps
    result.wall_time = wall
    if pacing is not None:
        pacing.latencies = pacing.latencies[:n_steps]
        result.timing = pacing.summary(h)
    return result


def _defer_sigint(flag: list) -> object:
    """Route SIGINT to ``flag[0] = True`` while the run lasts (main thread only); returns the old handler."""
    if threading.current_thread() is not threading.main_thread():
        return None

    def handler(signum, frame):
        flag[0] = True

    return signal.signal(signal.SIGINT, handler)


def _restore_sigint(previous: object) -> None:
    if previous is not None:
        signal.signal(signal.SIGINT, previous)


def _run_groups(evaluate: Sequence[_Group], before: Sequence[_Group], values: np.ndarray, log: LogSink,
                t: float) -> None:
    """One pass of get/set calls outside the loop (the initialization exchange)."""
    for g in list(evaluate) + list(before):
        if g.src is not None:
            np.take(values, g.src, out=g.npbuf)
            status = g.slave.set_real(g.vr, g.n, g.buf)
        else:
            status = g.slave.get_real(g.vr, g.n, g.buf)
        if status > 1:
            _fail(g, t, log)


def _fail(g: _Group, t: float, log: LogSink):
    msgs = log.last(g.slave.name)
    raise RunError(f"{g.slave.name}: {g.what} failed at t = {t:.6g} s"
                   + (f": {' / '.join(msgs)}" if msgs else ""))


def _refuse_parameters(scenario: Scenario, log: LogSink) -> None:
    """An FMU of this project that refused a parameter value at initialization (its message
    starts with "invalid parameter:") is bad input, not a failed run: InputError (exit 2)."""
    for inst, status, _cat, msg in log.messages:
        if status >= 3 and "invalid parameter:" in msg:
            text = msg[len(inst) + 2:] if msg.startswith(f"{inst}: ") else msg
            raise InputError(f"{scenario.file}: components.{inst}.parameters: {text}")


def _fail_logged(log: LogSink, since: int, when: str):
    errs = [(i, m) for (i, st, _c, m) in log.messages if st >= 3]
    new = errs[-(log.errors - since):] if log.errors > since else errs[-1:]
    inst, msg = new[0] if new else ("?", "an FMU reported an error")
    raise RunError(f"{inst}: FMU error at {when}: {msg}")


def _fail_step(name: str, status: int, t: float, h: float, log: LogSink):
    msgs = log.last(name)
    raise RunError(f"{name}: fmi2DoStep from t = {t:.6g} s (step {h:g} s) returned {status_name(status)}"
                   + (f": {' / '.join(msgs)}" if msgs else ""))


def _shutdown(started: Sequence[Slave], initialized: Sequence[Slave], log: LogSink) -> None:
    """terminate every initialized instance and free every instantiated one, whatever happens."""
    for s in initialized:
        try:
            s.terminate()
        except BaseException as exc:  # keep shutting the others down, but say so
            _shutdown_warning(log, s, "fmi2Terminate", exc)
    for s in started:
        try:
            s.free()
        except BaseException as exc:
            _shutdown_warning(log, s, "fmi2FreeInstance", exc)


def _shutdown_warning(log: LogSink, s: Slave, what: str, exc: BaseException) -> None:
    try:
        log(s.name, 1, "master", f"{what} failed during shutdown: {exc or type(exc).__name__}")
    except BaseException:
        pass


def _guard(scenario: Scenario, plan: _Plan) -> Optional[Callable[[float, np.ndarray], None]]:
    """A check on every recorded row: non-finite values, and the tracking-error guard if set."""
    limit = scenario.guard.max_tracking_error
    cols = observer_cols = [f"{i}.{v}" for i, v in scenario.record]
    idx = None
    if limit > 0:
        r = scenario.metrics
        want = [(r.plant, "x"), (r.plant, "y"), (r.path, "x_d"), (r.path, "y_d")]
        if all(f"{i}.{v}" in cols for i, v in want):
            idx = [1 + cols.index(f"{i}.{v}") for i, v in want]
        else:  # not recorded: read the slots directly
            idx = None
            slots = [plan.slot[w] for w in want]
    isfinite = math.isfinite
    values = plan.np_values
    lim2 = limit * limit

    def check(t: float, row: np.ndarray) -> None:
        if not isfinite(row.sum()):  # one reduction: a NaN or an infinity anywhere makes the sum non-finite
            bad = [observer_cols[i - 1] for i in range(1, row.size) if not isfinite(row[i])]
            raise DivergenceError(f"diverged at t = {t:.6g} s: non-finite values in {', '.join(bad[:6])}")
        if limit > 0:
            if idx is not None:
                x, y, xd, yd = row[idx[0]], row[idx[1]], row[idx[2]], row[idx[3]]
            else:
                x, y, xd, yd = (values[s] for s in slots)
            e2 = (x - xd) ** 2 + (y - yd) ** 2
            if e2 > lim2:
                raise DivergenceError(
                    f"diverged at t = {t:.6g} s: the gripper is {math.sqrt(e2) / MM:.1f} mm from the "
                    f"set-point, beyond guard.max_tracking_error_mm = {limit / MM:g} mm "
                    f"(gripper at x = {x:.4f} m, y = {y:.4f} m)")

    return check
