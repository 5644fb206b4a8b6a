"""A minimal fmpy driver for the FMU tests: one FMU instance, variables by name, log messages.

pythonfmu forwards the FMU's log messages only with loggingOn = true; the driver turns it
on and collects every message, and re-raises fmpy's FMICallException as :class:`FmuFailure`
carrying the messages logged with status >= error.
"""
from __future__ import annotations

import ctypes
import shutil
import tempfile
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException, calloc, free
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.logging import addLoggerProxy

STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]


class FmuFailure(Exception):
    """An FMI call failed; ``status`` (fmpy's), ``function`` and the error ``messages`` logged."""

    def __init__(self, exc: FMICallException, messages: list[str]):
        super().__init__(f"{exc}: {' | '.join(messages)}")
        self.status = exc.status
        self.function = exc.function
        self.messages = messages


class Instance:
    def __init__(self, fmu: Path, name: str = "inst", start_time: float = 0.0, initialize: bool = True,
                 **params):
        self.md = read_model_description(str(fmu))
        self.dir = extract(str(fmu), tempfile.mkdtemp(prefix="ckc_fmu_test_"))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.log: list[tuple[str, str]] = []
        self._cb = fmi2CallbackFunctions()
        self._cb.logger = fmi2CallbackLoggerTYPE(self._on_log)
        self._cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(ctypes.byref(self._cb))
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(callbacks=self._cb, loggingOn=True)
        self.t = start_time
        self.call("setupExperiment", startTime=start_time)
        self.call("enterInitializationMode")
        self.set(**params)
        if initialize:
            self.call("exitInitializationMode")

    def _on_log(self, component, instance, status, category, message):
        self.log.append((STATUS[status], message.decode("utf-8", "replace")))

    def errors(self) -> list[str]:
        return [m for s, m in self.log if s in ("error", "fatal")]

    def warnings(self) -> list[str]:
        return [m for s, m in self.log if s == "warning"]

    def call(self, function: str, *args, **kwargs):
        n = len(self.log)
        try:
            return getattr(self.fmu, function)(*args, **kwargs)
        except FMICallException as exc:
            raise FmuFailure(exc, [m for s, m in self.log[n:] if s in ("error", "fatal")]) from None

    def set(self, **values):
        for name, value in values.items():
            v = self.vars[name]
            vr = [v.valueReference]
            if v.type == "Real":
                self.call("setReal", vr, [float(value)])
            elif v.type == "Integer":
                self.call("setInteger", vr, [int(value)])
            elif v.type == "Boolean":
                self.call("setBoolean", vr, [bool(value)])
            else:
                self.call("setString", vr, [str(value)])

    def get(self, *names: str) -> list[float]:
        return self.call("getReal", [self.vars[n].valueReference for n in names])

    def step(self, h: float, t: float | None = None):
        t = self.t if t is None else t
        self.call("doStep", currentCommunicationPoint=t, communicationStepSize=h)
        self.t = t + h

    def close(self):
        try:
            self.fmu.terminate()
        except FMICallException:
            pass
        self.fmu.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
