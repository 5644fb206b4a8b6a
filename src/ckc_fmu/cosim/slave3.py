"""FMI 3.0 co-simulation FMU instances for the master, on fmpy's ``fmpy.fmi3.FMU3Slave``.

:class:`Fmu3Slave` has the :class:`~ckc_fmu.cosim.slave.Slave` interface of the FMI 2 slaves,
so the master steps FMI 2 and FMI 3 components side by side: ``get_real`` / ``set_real`` /
``do_step`` are bound once to the raw ``fmi3GetFloat64`` / ``fmi3SetFloat64`` / ``fmi3DoStep``
and the instance (the element counts equal the reference counts: scalars only), and return
the fmi3Status as an int, whose values 0..4 (OK, Warning, Discard, Error, Fatal) are the
fmi2Status ones. The differences the master does not see:

* FMI 3 has no SetupExperiment: the start and stop times go to ``fmi3EnterInitializationMode``;
* the log callback is not variadic and carries no instance name: each instance gets its own
  callback, routed to the same :class:`~ckc_fmu.cosim.slave.LogSink` as the FMI 2 messages;
* ``fmi3DoStep``'s event, termination and early-return flags are ignored (the FMUs the master
  runs are instantiated without event mode and without early return).
"""
from __future__ import annotations

from ctypes import byref, c_bool, c_char_p, c_double, c_int32, c_int64, c_uint
from pathlib import Path

from ..core.errors import RunError
from .slave import FmuSlave, LogSink, _ROUTES, _route, fmi2OK

#: FMI 3 variable type -> (setter function, ctypes element type) for start values
_SETTERS = {"Float64": ("fmi3SetFloat64", c_double), "Int32": ("fmi3SetInt32", c_int32),
            "Int64": ("fmi3SetInt64", c_int64), "Enumeration": ("fmi3SetInt64", c_int64),
            "Boolean": ("fmi3SetBoolean", c_bool)}


class Fmu3Slave(FmuSlave):
    """An FMI 3.0 co-simulation FMU instance through fmpy; the FMI 2.0 slave's construction,
    extraction (the shared cache, :mod:`.fmucache`), checked calls and ``free``
    (fmi3FreeInstance) are reused."""

    FREE = "fmi3FreeInstance"
    _times: tuple = (0.0, None)
    _types: dict = {}

    def instantiate(self, log: LogSink) -> None:
        from fmpy import read_model_description
        from fmpy.fmi3 import FMU3Slave

        folder, _ = self._extract()   # the cached extraction (or a private one), as for FMI 2.0
        md = read_model_description(str(Path(folder) / "modelDescription.xml"), validate=False)
        if md.coSimulation is None:
            raise RunError(f"{self.name}: {self.fmu} does not support FMI 3.0 co-simulation")
        self._types = {int(v.valueReference): v.type for v in md.modelVariables}
        name = self.name
        _ROUTES[name] = log
        encoded = name.encode("utf-8")
        try:
            self._refuse_truncated(folder)
            self._fmu = FMU3Slave(guid=md.guid, unzipDirectory=folder,
                                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        except Exception as exc:  # noqa: BLE001 - fmpy raises a bare Exception for a missing or bad binary
            raise self._load_failed(exc, folder) from None
        try:
            self._fmu.instantiate(loggingOn=True, logMessage=lambda env, status, category, message:
                                  _route(env, encoded, status, category, message))
        except Exception as exc:
            msgs = log.last(name, fmi2OK)
            raise RunError(f"{name}: fmi3InstantiateCoSimulation failed ({exc})"
                           + (f": {' / '.join(msgs)}" if msgs else ""))
        self._instantiated = True
        self._bind()

    def _bind(self) -> None:
        f, c = self._fmu._functions, self._fmu.component
        raw_get, raw_set, raw_step = f["fmi3GetFloat64"], f["fmi3SetFloat64"], f["fmi3DoStep"]
        flags, last = (c_bool(), c_bool(), c_bool()), c_double()
        event, stop, early = (byref(b) for b in flags)
        at = byref(last)
        # bound once: the loop calls these with ctypes arrays and gets the fmi3Status as an int
        self.get_real = lambda vr, n, out: raw_get(c, vr, n, out, n)
        self.set_real = lambda vr, n, val: raw_set(c, vr, n, val, n)
        self.do_step = lambda t, h, flag: raw_step(c, t, h, flag, event, stop, early, at)
        self._raw = f

    def setup_experiment(self, start: float, stop: float) -> None:
        self._times = (float(start), stop)  # FMI 3: passed to fmi3EnterInitializationMode

    def set_start(self, vr: int, type_: str, value) -> None:
        vra = (c_uint * 1)(vr)
        kind = self._types.get(vr, "")
        if kind == "String":
            self._call("fmi3SetString", vra, 1, (c_char_p * 1)(str(value).encode("utf-8")), 1)
        elif kind in _SETTERS:
            fname, ctype = _SETTERS[kind]
            self._call(fname, vra, 1, (ctype * 1)(value), 1)
        else:
            raise RunError(f"{self.name}: cannot set a {kind or type_} variable")

    def enter_initialization_mode(self) -> None:
        start, stop = self._times
        self._call("fmi3EnterInitializationMode", False, 0.0, start, stop is not None,
                   0.0 if stop is None else float(stop))

    def exit_initialization_mode(self) -> None:
        self._call("fmi3ExitInitializationMode")

    def reset(self, log: LogSink) -> None:
        """fmi3Reset: back to the state right after instantiation; messages go to ``log`` from now on."""
        _ROUTES[self.name] = log
        self._call("fmi3Reset")

    def terminate(self) -> None:
        self._call("fmi3Terminate")
