"""One run of a scenario, stage by stage in the FMI call sequence (see :mod:`ckc_fmu.cosim.master`)."""
from __future__ import annotations

import signal
from typing import Callable, Optional, Sequence

import numpy as np

from ...core.errors import RunError, RunFailed
from ...core.fmitypes import LEVELS
from ..fmi import LogSink, Slave, make_slaves
from ..fmi.log import ERROR, WARNING, failed
from ..interrupt import Interrupted, RunInterrupted, defer_signals, message, restore_signals
from ..scenario import Scenario
from . import pacing as _pacing
from .checks import check_allocation
from .failures import fail_call, fail_logged, fail_step, refuse_parameters, shutdown_warning
from .guard import guard
from .pacing import Pacing
from .plan import Group, Plan
from .result import Observer, Result


def simulate(scenario: Scenario, slaves: Optional[Sequence[Slave]] = None, *,
             log: Optional[LogSink] = None, progress: Optional[Callable[[float, float], None]] = None,
             realtime: Optional[bool] = None, watch=None) -> Result:
    """Run a validated scenario; return what was recorded.

    slaves : one :class:`~ckc_fmu.cosim.fmi.Slave` per component (default: the scenario's FMUs);
    log : where FMU messages go (default: stderr at the scenario's log level);
    progress : called as progress(t, stop) about ten times per second of wall time;
    realtime : pace the steps to the wall clock (default: the scenario's setting);
    watch : something watching the run (a live page's feed, :mod:`ckc_fmu.analysis.view.live`):
    ``watch.guarding(guard)`` is the per-row guard with its own check (its Stop) and
    ``watch.attach(observer)`` is called before the first step (it reads the recorded rows
    from its own thread; the loop does nothing for it).

    An FMU error or a divergence (guard) stops the run with :class:`~ckc_fmu.core.errors.RunFailed`,
    Ctrl-C or SIGTERM with :class:`~ckc_fmu.cosim.interrupt.RunInterrupted`: their ``result`` holds
    every communication point recorded before it, and every instance is terminated (if
    initialized) and freed. Bad input found before or during initialization (a loop, a refused
    parameter value) is an InputError, an AlgebraicLoopError before anything is instantiated.
    """
    ex = scenario.experiment
    run = _Run(scenario, make_slaves(scenario.components) if slaves is None else slaves,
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
    except RunError as exc:
        raise RunFailed(exc, run.finish(pacing, exc)) from exc
    except KeyboardInterrupt as exc:  # a bare one (Python's own SIGINT) is a Ctrl-C
        signum = exc.signum if isinstance(exc, Interrupted) else signal.SIGINT
        raise RunInterrupted(signum, run.finish(pacing, exc)) from exc
    finally:
        run.shutdown()
        restore_signals(deferral)
    return run.finish(pacing)


class _Run:
    """One run of a scenario: its plan, observer and guard (made on construction, before any
    FMU is touched; AlgebraicLoopError on a loop), the call lists (built once the instances
    exist), the instances started and initialized so far, and the step reached.

    Call order: :meth:`initialize`, then :meth:`loop`, then :meth:`finish`; :meth:`shutdown`
    always, also after a failure of either (it frees what :meth:`initialize` instantiated).
    """

    def __init__(self, scenario: Scenario, slaves: Sequence[Slave], log: LogSink) -> None:
        self.scenario, self.slaves, self.log = scenario, list(slaves), log
        self.plan = Plan(scenario)
        ex = scenario.experiment
        self.build_calls = self.plan.builder(ex.algorithm)
        self.build_exchange = self.plan.builder("gauss-seidel")   # the initialization exchange
        check_allocation(scenario)  # InputError before the observer allocates what cannot fit
        self.observer = Observer([f"{i}.{v}" for i, v in scenario.record],
                                 [self.plan.rec_index(i, v) for i, v in scenario.record],
                                 ex.output_every, ex.steps)
        self.guard = guard(scenario, self.plan)
        self.evaluate: list[Group] = []
        self.before: list[Group] = []
        self.exchange: tuple[list[Group], list[Group]] = ([], [])
        self.started: list[Slave] = []
        self.initialized: list[Slave] = []
        self.k = 0          # the communication point reached: t_k = t0 + k h
        self.wall = 0.0     # [s] of the loop

    def initialize(self) -> None:
        """instantiate -> setupExperiment -> start values -> (the call lists, bound to the hot calls
        that exist now) -> enterInitializationMode -> exchange -> exitInitializationMode -> exchange.
        The first error an FMU logs ends it (InputError for a parameter value it refuses, RunError
        otherwise): the FMUs after it would only see NaN."""
        ex, log = self.scenario.experiment, self.log
        for comp, s in zip(self.scenario.components, self.slaves):
            s.instantiate(log)
            self.started.append(s)
            s.setup_experiment(ex.start, ex.stop)
            for name, value in comp.parameters:
                info = comp.variables[name]
                s.set_start(info.vr, info.type, value)
        by_name = {c.name: s for c, s in zip(self.scenario.components, self.slaves)}
        self.evaluate, self.before = self.build_calls(by_name)
        self.exchange = self.build_exchange(by_name)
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
            # a call that returned Error: the FMU's logged reason is the report (and a refused
            # parameter value is bad input); without one, the call's own failure
            self._check_initialization()
            raise
        self._check_initialization()

    def _check_initialization(self) -> None:
        if self.log.errors:
            refuse_parameters(self.scenario, self.log)
            fail_logged(self.log, 0, "initialization")

    def loop(self, pacing: Optional[Pacing], progress: Optional[Callable[[float, float], None]],
             interrupted: list) -> None:
        """loop { get outputs / set inputs at t_k, observe, set the other inputs, doStep t_k -> t_k+1 }
        for k = 0 .. steps (the stop time is observed, not stepped from). Pre-bound calls on the
        plan's ctypes arrays: no allocation and no dictionary walk per step."""
        ex, log = self.scenario.experiment, self.log
        t0, h, n_steps, stop = ex.start, ex.step, ex.steps, ex.stop
        ev = [g.entry() for g in self.evaluate]
        bf = [g.entry() for g in self.before]
        do_steps = [(s.do_step, s) for s in self.slaves]
        values, guard = self.plan.np_values, self.guard
        observe, every = self.observer.observe, self.observer.every
        take, perf, succeeded = values.take, _pacing.clock, WARNING  # a status above Warning failed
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
                        fail_call(g, t, log)
                if log.errors != n_errors:  # an FMU logged an error without failing the call
                    fail_logged(log, n_errors, f"t = {t:.6g} s")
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
                        fail_call(g, t, log)
                for step, s in do_steps:                      # doStep t_k -> t_k+1
                    status = step(t, h, 1)
                    if status > succeeded:
                        fail_step(s, status, t, h, log)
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
                if not (isinstance(exc, RunError) and self.log.last(s.name, ERROR, 1)):
                    shutdown_warning(self.log, s, s.calls.terminate, exc)
                # (an instance stopped by an error refuses to terminate: the FMI error state
                # allows only reset / free; its error was reported already)
        for s in self.started:
            try:
                s.free()
            except BaseException as exc:
                shutdown_warning(self.log, s, s.calls.free, exc)


def _run_groups(evaluate: Sequence[Group], before: Sequence[Group], values: np.ndarray, log: LogSink,
                t: float) -> None:
    """One pass of get/set calls outside the loop (the initialization exchange)."""
    for g in list(evaluate) + list(before):
        if g.src is not None:
            values.take(g.src, out=g.npbuf)
        if failed(g.call(g.vr, g.n, g.buf)):
            fail_call(g, t, log)
