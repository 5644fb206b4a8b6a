"""The co-simulation master: fixed communication step, Gauss-Seidel or Jacobi.

The run reads like the FMI call sequence (per component):

    instantiate -> setupExperiment -> start values -> enterInitializationMode
    -> exchange connected values (inputs consistent at t0) -> exitInitializationMode
    -> loop { set inputs, get outputs, observe, doStep }  (t_k = t0 + k h, integer k)
    -> terminate -> freeInstance

on every path out (normal end, FMU error, divergence, Ctrl-C or SIGTERM): :func:`simulate`
frees every instance it instantiated. One concept a module:

* :mod:`.plan`      value slots, the feedthrough order (AlgebraicLoopError) and each
  algorithm's call groups, bound to the slaves' hot calls when built (:mod:`.plan` explains
  Gauss-Seidel and Jacobi)
* :mod:`.loop`      :func:`simulate` and one run's stages (initialize, loop, finish, shutdown)
* :mod:`.pacing`    real-time pacing to the wall clock and its statistics
* :mod:`.guard`     the check of every recorded row (DivergenceError)
* :mod:`.result`    the Observer and the Result
* :mod:`.checks`    what is checked as bad input before anything is instantiated
* :mod:`.failures`  the messages of a failed call, step or initialization
"""
from .checks import check_allocation, check_run, preallocated_bytes
from .guard import DivergenceError
from .loop import simulate
from .plan import AlgebraicLoopError, plan_order
from .result import Observer, Result

__all__ = ["AlgebraicLoopError", "DivergenceError", "Observer", "Result", "check_allocation", "check_run",
           "plan_order", "preallocated_bytes", "simulate"]
