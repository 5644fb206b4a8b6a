"""What the master decides before it instantiates anything, checked as bad input."""
from __future__ import annotations

from typing import Optional

from ...core.bounds import check_memory
from ...core.errors import InputError
from ..scenario import Scenario
from .plan import AlgebraicLoopError, plan_order
from .result import Observer


def check_run(scenario: Scenario) -> None:
    """InputError (exit status 2, naming the file) unless the connections make no algebraic loop
    and the memory the run preallocates fits (:func:`check_allocation`). The commands call it
    after loading."""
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
