"""The co-simulation master: fixed communication step, Gauss-Seidel or Jacobi.

The run reads like the FMI 2.0 call sequence (per component):

    instantiate -> setupExperiment -> start values -> enterInitializationMode
    -> exchange connected values (inputs consistent at t0) -> exitInitializationMode
    -> loop { set inputs, get outputs, observe, doStep }  (t_k = t0 + k h, integer k)
    -> terminate -> freeInstance

on every path out (normal end, FMU error, divergence, Ctrl-C or SIGTERM): :func:`simulate` frees
every instance it instantiated in a ``finally``. :class:`_Run` holds one run's state and has
one method per stage: ``initialize`` (up to exitInitializationMode; the first error an FMU
logs ends it), ``loop``, ``finish`` (the Result) and ``shutdown`` (terminate, free).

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
import time
from ctypes import c_double, c_uint
from dataclasses import dataclass, field
from typing import Callable, Optional, Sequence

import numpy as np

from ..core.bounds import check_memory
from ..core.errors import INVALID_PARAMETER, InputError, RunError
from ..core.fmitypes import LEVELS
from ..core.roles import GRIPPER, SETPOINT
from ..core.units import MM
from .interrupt import Interrupted, defer_signals, message, restore_signals
from .scenario import Component, Scenario
from .slave import LogSink, Slave, failed, fmi2Error, fmi2Warning, make_fmu_slaves, status_name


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
        self.rows = np.empty((self.rows_for(steps, self.every), 1 + len(index)))
        self.n = 0

    def observe(self, t: float, values: np.ndarray) -> np.ndarray:
        row = self.rows[self.n]
        row[0] = t
        values.take(self.index, out=row[1:])
        self.n += 1
        return row

    @staticmethod
    def rows_for(steps: int, every: int) -> int:
        """The rows preallocated for ``steps`` communication steps recorded every ``every``-th."""
        return steps // every + 2

    @property
    def data(self) -> np.ndarray:
        return self.rows[: self.n]


# ---------------------------------------------------------------------------------------------
# the schedule

@dataclass
class _Group:
    """One fmi2GetReal / fmi2SetReal call: a slave's call, a vr array, its length, a value buffer
    (for gets, and for sets whose sources are consecutive slots: a view into the value slots;
    for other sets: its own buffer plus the slot indices ``src`` to gather into it)."""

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
    """Value slots and the call groups of one scenario (built once, before anything is instantiated).

    Constructing it decides everything :meth:`build` needs (value slots, connection sources,
    the feedthrough order; AlgebraicLoopError on a loop), so a plan can be built into call lists
    for any algorithm, any number of times, in any order. A :class:`_Group` holds the slave, not its
    bound calls: bind them only once the slave is instantiated (see :meth:`_Run.bind`).
    """

    def __init__(self, scenario: Scenario, slaves: Sequence[Slave]) -> None:
        comps = scenario.components
        self.slaves = {c.name: s for c, s in zip(comps, slaves)}
        self._components = {c.name: c for c in comps}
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
        from early outputs or from components earlier in the list; AlgebraicLoopError otherwise.
        (Part of the constructor: needs ``late`` and ``source``, set before it.)"""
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
        comp_vars = self._components[inst].variables
        first = self.slot[(inst, names[0])]
        n = len(names)
        buf = (c_double * n).from_buffer(self.values, first * 8)
        return _Group(self.slaves[inst], "fmi2GetReal", _vr_array([comp_vars[v].vr for v in names]), n, buf)

    def set_group(self, inst: str, names: Sequence[str]) -> Optional[_Group]:
        names = [v for v in names if (inst, v) in self.source]
        if not names:
            return None
        comp_vars = self._components[inst].variables
        n = len(names)
        vr = _vr_array([comp_vars[v].vr for v in names])
        slots = [self.slot[self.source[(inst, v)]] for v in names]
        if slots == list(range(slots[0], slots[0] + n)):  # the sources' slots in a row: set from them
            return _Group(self.slaves[inst], "fmi2SetReal", vr, n, (c_double * n).from_buffer(self.values, slots[0] * 8))
        buf = (c_double * n)()
        return _Group(self.slaves[inst], "fmi2SetReal", vr, n, buf, np.array(slots, dtype=np.intp),
                      np.frombuffer(buf, dtype=np.float64))

    def build(self, algorithm: str) -> tuple[list[_Group], list[_Group]]:
        """(evaluate, before_step) call lists for the algorithm: ``evaluate`` brings the value slots
        to t_k; ``before_step`` sets the inputs that the evaluation did not set."""
        names = list(self._components)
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


def check_run(scenario: Scenario) -> None:
    """What the master decides before it instantiates anything, checked as bad input (InputError,
    exit status 2, naming the file): the connections make no algebraic loop, and the memory the
    run preallocates fits (:func:`check_allocation`). The commands call it after loading."""
    try:
        plan_order(scenario)
    except AlgebraicLoopError as exc:
        raise InputError(f"{scenario.file or '<scenario>'}: connections: {exc}") from None
    check_allocation(scenario)


def preallocated_bytes(scenario: Scenario, realtime: Optional[bool] = None) -> int:
    """[bytes] a run preallocates: the observer's rows x (1 + recorded columns) x 8, and with
    real-time pacing one latency per step (``realtime`` None: the scenario's setting)."""
    ex = scenario.experiment
    n = Observer.rows_for(ex.steps, ex.output_every) * (1 + len(scenario.record)) * 8
    if ex.realtime if realtime is None else realtime:
        n += (ex.steps + 1) * 8
    return n


def check_allocation(scenario: Scenario, realtime: Optional[bool] = None) -> None:
    """InputError when :func:`preallocated_bytes` exceeds the memory limit (core.bounds.memory_limit)."""
    ex = scenario.experiment
    check_memory(f"{scenario.file or '<scenario>'}: experiment", preallocated_bytes(scenario, realtime),
                 f"recording {Observer.rows_for(ex.steps, ex.output_every):,} rows x {1 + len(scenario.record)} "
                 "columns", "a larger experiment.output_interval, fewer [record] variables or a shorter run")


# ---------------------------------------------------------------------------------------------
# the run

#: real-time pacing: the last part of each wait [s] is spent spinning instead of sleeping
#: (os-level sleeps overshoot by tens of microseconds and the woken process runs cold)
PACING_SPIN = float(os.environ.get("CKC_FMU_PACING_SPIN", "3e-4"))

#: the wall clock [s] and the sleep of the loop and of the pacing (looked up at each run)
_clock = time.perf_counter
_sleep = time.sleep


def simulate(scenario: Scenario, slaves: Optional[Sequence[Slave]] = None, *,
             log: Optional[LogSink] = None, progress: Optional[Callable[[float, float], None]] = None,
             realtime: Optional[bool] = None, watch=None) -> Result:
    """Run a validated scenario; return what was recorded.

    slaves : one :class:`~ckc_fmu.cosim.slave.Slave` per component (default: the scenario's FMUs);
    log : where FMU messages go (default: stderr at the scenario's log level);
    progress : called as progress(t, stop) about ten times per second of wall time;
    realtime : pace the steps to the wall clock (default: the scenario's setting);
    watch : something watching the run (a live page's feed, :mod:`ckc_fmu.analysis.view.live`):
    ``watch.attach(observer)`` before the first step (it reads the recorded rows from its own
    thread), and ``watch.guarding(guard)``, the per-row guard with its own check (its Stop).

    An FMU error, a divergence (guard), Ctrl-C or SIGTERM stops the run; the returned Result (or the
    exception's ``.result``) holds every communication point recorded before it, and every
    instance is terminated (if initialized) and freed.
    """
    ex = scenario.experiment
    run = _Run(scenario, make_fmu_slaves(scenario.components) if slaves is None else slaves,
               LogSink(level=LEVELS[ex.log_level]) if log is None else log)  # nothing instantiated yet
    pacing = Pacing(ex.step, ex.steps) if (ex.realtime if realtime is None else realtime) else None
    if watch is not None:
        run.guard = watch.guarding(run.guard)
        watch.attach(run.observer)
    # Ctrl-C and SIGTERM are deferred to the next communication point (see .interrupt): the
    # handler only sets a flag that the loop checks between FMI calls (it raises Interrupted).
    interrupted, deferral = defer_signals()
    try:
        run.initialize()
        run.loop(pacing, progress, interrupted)
    except BaseException as exc:
        exc.result = run.finish(pacing, exc)  # type: ignore[attr-defined]
        raise
    finally:
        run.shutdown()
        restore_signals(deferral)
    return run.finish(pacing)


class _Run:
    """One run of a scenario: its plan, call lists, observer and guard (made on construction,
    before any FMU is touched; AlgebraicLoopError on a loop), the instances started and
    initialized so far, and the step reached.

    Call order: :meth:`initialize`, then :meth:`loop`, then :meth:`finish`; :meth:`shutdown`
    always, also after a failure of either (it frees what :meth:`initialize` instantiated).
    """

    def __init__(self, scenario: Scenario, slaves: Sequence[Slave], log: LogSink) -> None:
        self.scenario, self.slaves, self.log = scenario, list(slaves), log
        self.plan = _Plan(scenario, self.slaves)
        self.evaluate, self.before = self.plan.build(scenario.experiment.algorithm)
        self.exchange = self.plan.build("gauss-seidel")   # the initialization exchange
        ex = scenario.experiment
        check_allocation(scenario)  # InputError before the observer allocates what cannot fit
        self.observer = Observer([f"{i}.{v}" for i, v in scenario.record],
                                 [self.plan.rec_index(i, v) for i, v in scenario.record],
                                 ex.output_every, ex.steps)
        self.guard = _guard(scenario, self.plan)
        self.started: list[Slave] = []
        self.initialized: list[Slave] = []
        self.k = 0          # the communication point reached: t_k = t0 + k h
        self.wall = 0.0     # [s] of the loop

    def initialize(self) -> None:
        """instantiate -> setupExperiment -> start values -> enterInitializationMode -> exchange
        -> exitInitializationMode -> exchange. The first error an FMU logs ends it (InputError for
        a parameter value it refuses, RunError otherwise): the FMUs after it would only see NaN."""
        ex, log = self.scenario.experiment, self.log
        for comp, s in zip(self.scenario.components, self.slaves):
            s.instantiate(log)
            self.started.append(s)
            s.setup_experiment(ex.start, ex.stop)
            for name, value in comp.parameters:
                info = comp.variables[name]
                s.set_start(info.vr, info.type, value)
        for s in self.slaves:
            s.enter_initialization_mode()
            self.initialized.append(s)
        # exchange connected values so that every input holds its t0 value, then exit
        try:
            _run_groups(*self.exchange, self.plan.np_values, log, ex.start)
            for s in self.slaves:
                s.exit_initialization_mode()
                self._check_initialization()
            # FMUs that compute their outputs only when leaving initialization (pythonfmu-based
            # ones) publish them now: exchange once more, so every input holds its t0 value
            _run_groups(*self.exchange, self.plan.np_values, log, ex.start)
        except RunError:
            # a call that returned fmi2Error: the FMU's logged reason is the report (and a refused
            # parameter value is bad input); without one, the call's own failure
            self._check_initialization()
            raise
        self._check_initialization()

    def _check_initialization(self) -> None:
        if self.log.errors:
            _refuse_parameters(self.scenario, self.log)
            _fail_logged(self.log, 0, "initialization")

    def bind(self) -> tuple[list, list, list]:
        """The loop's calls (evaluate, before_step, doStep) bound to the slaves' hot calls, which
        exist only once the slaves are instantiated (an FmuSlave binds them in instantiate)."""
        ev = [(_call_of(g), g.vr, g.n, g.buf, g.src, g.npbuf, g) for g in self.evaluate]
        bf = [(_call_of(g), g.vr, g.n, g.buf, g.src, g.npbuf, g) for g in self.before]
        return ev, bf, [(s.do_step, s.name) for s in self.slaves]

    def loop(self, pacing: Optional[Pacing], progress: Optional[Callable[[float, float], None]],
             interrupted: list) -> None:
        """loop { get outputs / set inputs at t_k, observe, set the other inputs, doStep t_k -> t_k+1 }
        for k = 0 .. steps (the stop time is observed, not stepped from). Pre-bound calls on the
        plan's ctypes arrays: no allocation and no dictionary walk per step."""
        ex, log = self.scenario.experiment, self.log
        t0, h, n_steps, stop = ex.start, ex.step, ex.steps, ex.stop
        ev, bf, do_steps = self.bind()
        values, guard = self.plan.np_values, self.guard
        observe, every = self.observer.observe, self.observer.every
        take, perf, succeeded = values.take, _clock, fmi2Warning  # a status above fmi2Warning failed
        paced = pacing is not None
        n_errors = log.errors
        w0 = perf()
        if paced:
            wait, record = pacing.start(w0)
        next_report = w0 + 0.1
        k = 0
        try:
            for k in range(n_steps + 1):
                t = t0 + k * h
                if interrupted[0]:
                    raise Interrupted(interrupted[0])
                if paced:
                    ts = wait(k)
                for call, vr, n, buf, src, npbuf, g in ev:    # get outputs / set inputs at t_k
                    if src is not None:
                        take(src, out=npbuf)
                    if call(vr, n, buf) > succeeded:
                        _fail(g, t, log)
                if log.errors != n_errors:  # an FMU logged an error without failing the call
                    _fail_logged(log, n_errors, f"t = {t:.6g} s")
                if k % every == 0 or k == n_steps:
                    row = observe(t, values)
                    if guard is not None:
                        guard(t, row)
                if k == n_steps:
                    break
                for call, vr, n, buf, src, npbuf, g in bf:    # the other inputs
                    if src is not None:
                        take(src, out=npbuf)
                    if call(vr, n, buf) > succeeded:
                        _fail(g, t, log)
                for step, name in do_steps:                   # doStep t_k -> t_k+1
                    status = step(t, h, 1)
                    if status > succeeded:
                        _fail_step(name, status, t, h, log)
                if paced:
                    record(k, ts)
                if progress is not None and k & 63 == 0:
                    now = perf()
                    if now >= next_report:
                        progress(t, stop)
                        next_report = now + 0.1
        finally:
            self.k = k
        self.wall = perf() - w0

    def finish(self, pacing: Optional[Pacing], exc: Optional[BaseException] = None) -> Result:
        """What was recorded up to the point reached; ``exc``: the failure that stopped the run."""
        result = Result(self.observer.columns, self.observer.data, completed=exc is None, steps=self.k,
                        log=self.log.messages)
        if exc is None:
            result.wall_time = self.wall
        else:
            result.error = message(exc)
        if pacing is not None:
            result.timing = pacing.summary(self.k)
        return result

    def shutdown(self) -> None:
        """terminate every initialized instance and free every instantiated one, whatever happens."""
        for s in self.initialized:
            try:
                s.terminate()
            except BaseException as exc:  # keep shutting the others down, but say so
                if not (isinstance(exc, RunError) and self.log.last(s.name, fmi2Error, 1)):
                    _shutdown_warning(self.log, s, "fmi2Terminate", exc)
                # (an instance stopped by an error refuses fmi2Terminate: the FMI error state
                # allows only fmi2Reset / fmi2FreeInstance; its error was reported already)
        for s in self.started:
            try:
                s.free()
            except BaseException as exc:
                _shutdown_warning(self.log, s, "fmi2FreeInstance", exc)


class Pacing:
    """Real-time pacing and its statistics [s]: a step t_k -> t_k+1 (set inputs, get outputs, doStep)
    starts no earlier than wall time w0 + k h and misses its deadline when it ends after
    w0 + (k + 1) h; its latency is the time from its start to the end of its doSteps.

    Call order: :meth:`start` (returns the loop's ``wait`` and ``record``), then for each step
    ``ts = wait(k)`` ... ``record(k, ts)``, then :meth:`summary`.
    """

    def __init__(self, step: float, steps: int) -> None:
        self.h = step
        self.spin = min(PACING_SPIN, 0.5 * step)
        self.latencies = np.empty(steps + 1)
        self.misses = 0
        self.late_by_max = 0.0
        self.w0 = 0.0

    def start(self, w0: float) -> tuple[Callable[[int], float], Callable[[int, float], None]]:
        self.w0 = w0
        return self.wait, self.record

    def wait(self, k: int) -> float:
        """Wait for wall time w0 + k h; return the step's start. Sleep most of the wait, then spin:
        a sleeping process wakes up late and runs cold."""
        target = self.w0 + k * self.h
        now = _clock()
        if now < target - self.spin:
            _sleep(target - self.spin - now)
        while _clock() < target:
            pass
        return _clock()

    def record(self, k: int, ts: float) -> None:
        """The step t_k -> t_k+1, started at ts, is done now: its deadline is w0 + (k + 1) h."""
        te = _clock()
        self.latencies[k] = te - ts
        late = te - (self.w0 + (k + 1) * self.h)
        if late > 0.0:
            self.misses += 1
            if late > self.late_by_max:
                self.late_by_max = late

    def summary(self, steps: int) -> dict:
        """The statistics of the first ``steps`` steps (those that were taken)."""
        lat = self.latencies[:steps]
        return {"realtime": True, "step_s": self.h, "steps": int(lat.size), "deadline_misses": int(self.misses),
                "max_lateness_s": float(self.late_by_max),
                "step_latency_p50_s": float(np.percentile(lat, 50)) if lat.size else 0.0,
                "step_latency_p99_s": float(np.percentile(lat, 99)) if lat.size else 0.0,
                "step_latency_max_s": float(lat.max()) if lat.size else 0.0}


def _run_groups(evaluate: Sequence[_Group], before: Sequence[_Group], values: np.ndarray, log: LogSink,
                t: float) -> None:
    """One pass of get/set calls outside the loop (the initialization exchange)."""
    for g in list(evaluate) + list(before):
        if g.src is not None:
            values.take(g.src, out=g.npbuf)
        if failed(_call_of(g)(g.vr, g.n, g.buf)):
            _fail(g, t, log)


def _call_of(g: _Group):
    """The slave's bound fmi2GetReal or fmi2SetReal of a group (they exist after instantiate)."""
    return g.slave.get_real if g.what == "fmi2GetReal" else g.slave.set_real


def _fail(g: _Group, t: float, log: LogSink):
    errors = log.last(g.slave.name, fmi2Error, 1)
    if errors:  # the FMU said why (e.g. an output it could not compute): its message is the report
        raise RunError(f"{g.slave.name}: FMU error at t = {t:.6g} s: {errors[0]}")
    msgs = log.last(g.slave.name)
    raise RunError(f"{g.slave.name}: {g.what} failed at t = {t:.6g} s"
                   + (f": {' / '.join(msgs)}" if msgs else ""))


def _refuse_parameters(scenario: Scenario, log: LogSink) -> None:
    """An FMU of this project that refused a parameter value at initialization (its message
    starts with INVALID_PARAMETER) is bad input, not a failed run: InputError (exit 2)."""
    for inst, status, _cat, msg in log.messages:
        if status >= fmi2Error and INVALID_PARAMETER in msg:
            text = msg[len(inst) + 2:] if msg.startswith(f"{inst}: ") else msg
            raise InputError(f"{_refused_key(scenario, inst, text)}: {text}")


def _refused_key(scenario: Scenario, inst: str, text: str) -> str:
    """Where the refused value of ``inst`` was given: ``--set inst.p`` when every parameter the
    FMU's message names came from the command line, the file's key when none did, both otherwise."""
    import re

    comp = next((c for c in scenario.components if c.name == inst), None)
    in_file = f"{scenario.file}: components.{inst}.parameters"
    if comp is None or not comp.from_set:
        return in_file
    named = [n for n, _ in comp.parameters if re.search(rf"(?<!\w){re.escape(n)}(?!\w)", text)]
    given = [n for n in named if n in comp.from_set]
    on_line = ", ".join(f"--set {inst}.{n}" for n in (given or sorted(comp.from_set)))
    if named and len(given) == len(named):
        return on_line
    return in_file if named and not given else f"{in_file} or {on_line}"


def _fail_logged(log: LogSink, since: int, when: str):
    errs = [(i, m) for (i, st, _c, m) in log.messages if st >= fmi2Error]
    new = errs[-(log.errors - since):] if log.errors > since else errs[-1:]
    inst, msg = new[0] if new else ("?", "an FMU reported an error")
    raise RunError(f"{inst}: FMU error at {when}: {msg}")


def _fail_step(name: str, status: int, t: float, h: float, log: LogSink):
    msgs = log.last(name)
    raise RunError(f"{name}: fmi2DoStep from t = {t:.6g} s (step {h:g} s) returned {status_name(status)}"
                   + (f": {' / '.join(msgs)}" if msgs else ""))


def _shutdown_warning(log: LogSink, s: Slave, what: str, exc: BaseException) -> None:
    try:
        log(s.name, fmi2Warning, "master", f"{what} failed during shutdown: {exc or type(exc).__name__}")
    except BaseException:
        pass


def _guard(scenario: Scenario, plan: _Plan) -> Optional[Callable[[float, np.ndarray], None]]:
    """A check on every recorded row: non-finite values, and the tracking-error guard if set."""
    limit = scenario.guard.max_tracking_error
    cols = [f"{i}.{v}" for i, v in scenario.record]
    idx = None
    if limit > 0:
        r = scenario.metrics
        want = [(r.plant, v) for v in GRIPPER] + [(r.path, v) for v in SETPOINT]  # x, y, x_d, y_d
        if all(f"{i}.{v}" in cols for i, v in want):
            idx = [1 + cols.index(f"{i}.{v}") for i, v in want]
        else:  # not recorded: read the slots directly
            idx = None
            slots = [plan.slot[w] for w in want]
    isfinite = math.isfinite
    values = plan.np_values
    lim2 = limit * limit

    i0, i1, i2, i3 = idx if idx is not None else (0, 0, 0, 0)

    def check(t: float, row: np.ndarray) -> None:
        # as Python floats: on a row of twenty values, numpy's reduction and scalar indexing
        # cost more than the conversion
        r = row.tolist()
        if not isfinite(sum(r)):  # one sum: a NaN or an infinity anywhere makes it non-finite
            bad = [cols[i - 1] for i in range(1, len(r)) if not isfinite(r[i])]
            if bad:  # (else finite values too large to add up)
                raise DivergenceError(f"diverged at t = {t:.6g} s: non-finite values in {', '.join(bad[:6])}")
        if limit > 0:
            if idx is not None:
                x, y, xd, yd = r[i0], r[i1], r[i2], r[i3]
            else:
                x, y, xd, yd = (float(values[s]) for s in slots)
            e2 = (x - xd) ** 2 + (y - yd) ** 2
            if e2 > lim2:
                raise DivergenceError(
                    f"diverged at t = {t:.6g} s: the gripper is {math.sqrt(e2) / MM:.1f} mm from the "
                    f"set-point, beyond guard.max_tracking_error_mm = {limit / MM:g} mm "
                    f"(gripper at x = {x:.4f} m, y = {y:.4f} m)")

    return check
