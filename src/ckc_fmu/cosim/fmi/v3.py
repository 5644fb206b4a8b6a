"""FMI 3.0 co-simulation slaves, on fmpy's ``fmpy.fmi3.FMU3Slave``.

The hot calls wrap the raw ``fmi3GetFloat64`` / ``fmi3SetFloat64`` / ``fmi3DoStep`` over the
instance handle (the element counts equal the reference counts: scalars only) and return the
fmi3Status as an int, whose values 0..4 are the fmi2Status ones. What the master does not see:

* FMI 3 has no SetupExperiment: the start and stop times go to ``fmi3EnterInitializationMode``;
* start values are set by each variable's FMI 3.0 type (Int32 and Int64 are both the tables'
  Integer), read from the extraction's model description;
* the log callback is not variadic and carries no instance name: each instance gets its own
  callback, routed to the same :class:`~ckc_fmu.cosim.fmi.log.LogSink` as the FMI 2 messages;
* ``fmi3DoStep``'s event, termination and early-return flags are ignored (the FMUs the master
  runs are instantiated without event mode and without early return).
"""
from __future__ import annotations

import ctypes
from ctypes import byref, c_bool, c_double
from pathlib import Path

from ...core.errors import RunError
from ...core.fmitypes import SETTERS
from .base import CallNames, FmuInstance
from .log import ROUTES, LogSink, route

#: FMI 3.0 variable type -> (setter, ctypes element type) of a start value
_SETTERS = {kind: (fname, getattr(ctypes, ctype)) for kind, (fname, ctype) in SETTERS["3"].items()}


class Fmu3Slave(FmuInstance):
    """An FMI 3.0 co-simulation FMU instance (the :class:`~ckc_fmu.cosim.fmi.Slave` verbs)."""

    calls = CallNames(instantiate="fmi3InstantiateCoSimulation", get_real="fmi3GetFloat64",
                      set_real="fmi3SetFloat64", do_step="fmi3DoStep",
                      exit_initialization_mode="fmi3ExitInitializationMode", reset="fmi3Reset",
                      terminate="fmi3Terminate", free="fmi3FreeInstance")

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._times: tuple = (0.0, None)
        self._types: dict = {}

    def instantiate(self, log: LogSink) -> None:
        from fmpy import read_model_description
        from fmpy.fmi3 import FMU3Slave

        folder, _ = self._extract()
        md = read_model_description(str(Path(folder) / "modelDescription.xml"), validate=False)
        if md.coSimulation is None:
            raise RunError(f"{self.name}: {self.fmu} does not support FMI 3.0 co-simulation")
        self._types = {int(v.valueReference): v.type for v in md.modelVariables}
        name = self.name
        ROUTES[name] = log
        encoded = name.encode("utf-8")
        self._load(folder, lambda: FMU3Slave(guid=md.guid, unzipDirectory=folder,
                                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name))
        self._instantiated_by(lambda: self._fmu.instantiate(
            loggingOn=True, logMessage=lambda env, status, category, message:
            route(env, encoded, status, category, message)), log)
        f, c = self._raw, self._fmu.component
        raw_get, raw_set, raw_step = f["fmi3GetFloat64"], f["fmi3SetFloat64"], f["fmi3DoStep"]
        flags, last = (c_bool(), c_bool(), c_bool()), c_double()
        event, stop, early = (byref(b) for b in flags)
        at = byref(last)
        self._flags = (flags, last)  # kept alive with the instance
        # bound once: the loop calls these with ctypes arrays and gets the fmi3Status as an int
        self.get_real = lambda vr, n, out: raw_get(c, vr, n, out, n)
        self.set_real = lambda vr, n, val: raw_set(c, vr, n, val, n)
        self.do_step = lambda t, h, flag: raw_step(c, t, h, flag, event, stop, early, at)

    def setup_experiment(self, start: float, stop: float) -> None:
        self._times = (float(start), stop)  # FMI 3: passed to fmi3EnterInitializationMode

    def set_start(self, vr: int, type_: str, value) -> None:
        self._set_value(_SETTERS, self._types.get(vr) or type_, vr, value, 1)

    def enter_initialization_mode(self) -> None:
        start, stop = self._times
        self._call("fmi3EnterInitializationMode", False, 0.0, start, stop is not None,
                   0.0 if stop is None else float(stop))
