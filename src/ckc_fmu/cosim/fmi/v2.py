"""FMI 2.0 co-simulation slaves, on fmpy's ``fmpy.fmi2.FMU2Slave``.

The hot calls are ``partial``\\ s of the raw ``fmi2GetReal`` / ``fmi2SetReal`` / ``fmi2DoStep``
over the instance handle (no Python frame per call). fmpy's native logger proxy (it formats
the variadic message) keeps ONE Python logger for the whole process: every instance gets the
same callback, which routes each message by the instance name the FMU passes with it.
"""
from __future__ import annotations

import ctypes
from ctypes import byref
from functools import partial

from ...core.fmitypes import SETTERS
from .base import CallNames, FmuInstance
from .log import ROUTES, LogSink, route

#: table type -> (setter, ctypes element type) of a start value
_SETTERS = {kind: (fname, getattr(ctypes, ctype)) for kind, (fname, ctype) in SETTERS["2"].items()}

_LOGGER = None


def _logger():
    """The process-wide fmi2CallbackLogger (created once, kept alive)."""
    global _LOGGER
    if _LOGGER is None:
        from fmpy.fmi2 import fmi2CallbackLoggerTYPE

        _LOGGER = fmi2CallbackLoggerTYPE(route)
    return _LOGGER


class Fmu2Slave(FmuInstance):
    """An FMI 2.0 co-simulation FMU instance (the :class:`~ckc_fmu.cosim.fmi.Slave` verbs)."""

    calls = CallNames(instantiate="fmi2Instantiate", get_real="fmi2GetReal", set_real="fmi2SetReal",
                      do_step="fmi2DoStep", exit_initialization_mode="fmi2ExitInitializationMode",
                      reset="fmi2Reset", terminate="fmi2Terminate", free="fmi2FreeInstance")

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._callbacks = None

    def instantiate(self, log: LogSink) -> None:
        from fmpy.fmi1 import calloc, free
        from fmpy.fmi2 import FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, \
            fmi2CallbackFunctions
        from fmpy.logging import addLoggerProxy

        folder, model_identifier = self._extract()
        name = self.name
        ROUTES[name] = log
        cb = fmi2CallbackFunctions()
        cb.logger = _logger()
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(cb))
        self._callbacks = cb  # keep the C structure alive as long as the instance
        self._load(folder, lambda: FMU2Slave(guid=self.guid, unzipDirectory=folder,
                                             modelIdentifier=model_identifier, instanceName=name))
        self._instantiated_by(lambda: self._fmu.instantiate(callbacks=cb, loggingOn=True), log)
        f, c = self._raw, self._fmu.component
        # bound once (partial: no Python frame per call): the loop calls these with ctypes arrays
        # and gets the fmi2Status as an int
        self.get_real = partial(f["fmi2GetReal"], c)
        self.set_real = partial(f["fmi2SetReal"], c)
        self.do_step = partial(f["fmi2DoStep"], c)

    def setup_experiment(self, start: float, stop: float) -> None:
        self._call("fmi2SetupExperiment", 0, 0.0, start, 1, stop)

    def set_start(self, vr: int, type_: str, value) -> None:
        self._set_value(_SETTERS, type_, vr, value)

    def enter_initialization_mode(self) -> None:
        self._call("fmi2EnterInitializationMode")
