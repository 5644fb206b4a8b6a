"""The FMI-version-neutral half of the adapters' glue: an FMU instance driven by an interface table.

Copied by the build (``ckc_fmu.export.build``) into each FMU's vendored core package next
to the version's glue, which imports it relatively: ``fmu_glue.py`` (FMI 2.0, pythonfmu) and
``fmu_glue3.py`` (FMI 3.0, pythonfmu3) each mix :class:`TableLogic` into their library's
slave class and add only what differs between the versions (variable classes, status
values, the names of the get/set and step calls). The adapters under ``fmus/`` subclass the
glue's ``TableSlave`` and so run unchanged in both versions.

What it does for every adapter:

* declares one FMI variable per row of the adapter's interface table (values live in
  ``self.values``; outputs are read from ``self.out`` after the adapter's ``refresh``);
* turns every error of the core into an FMI error, never a Python exception escaping to
  the library's C wrapper (which would report a fatal error and destroy the instance): the
  message is logged through the FMI logger with status error, outputs read as NaN, and
  this and every later step is refused;
* saves and restores the complete state (variable values, the adapter's core state, the
  time and the error flag) for get/set FMU state, JSON-serialisable;
* keeps the instance's status where the FMU's binary reads it: the library cannot return
  fmi2Error from a step nor any error from ExitInitializationMode, so ckc-fmu's native shim
  (``ckc_fmu/export/native/python_shim_loader.h``), which every host calls, offers each
  instance a status cell (a ``bytearray(1)``) while the library constructs it, and returns
  fmi2Error / fmi3Error from the call in which the cell changed to an error and, in the error
  state, from the calls the standard does not allow. :attr:`TableLogic.error` writes it: 0
  while the instance has no error (also after a restored FMU state from before one), and a
  new value 1..255 for each error that stops it.
  Without the shim (an FMU left as the library built it) there is no cell and nothing changes.
"""
from __future__ import annotations

import math
import sys
import threading

from .core.errors import INVALID_PARAMETER, CkcError


class TableLogic:
    """Mixin of the version glues' ``TableSlave``. Subclasses (the adapters) set ``interface`` and
    implement ``initialize()`` (build the core objects from ``self.values``; raise on bad
    parameters), ``step(t, h)`` (advance from t to t + h [s]), optionally ``refresh()`` (update
    ``self.out`` before outputs are read) and ``core_state()`` / ``set_core_state(s)``.

    A version glue provides ``FMI`` (the function prefix for messages, "fmi2" / "fmi3"),
    ``STATUS_OK`` / ``STATUS_WARNING`` / ``STATUS_ERROR`` (its library's log statuses),
    ``_declare(v, getter, setter)`` (the library's variable object of table row v) and
    ``_is_real(var)`` (whether a declared variable is a Real / Float64).
    """

    interface = None  # the ckc_fmu.core.interfaces.Interface of the FMU
    #: answer output reads in Initialization Mode by a trial initialize() (see _preview);
    #: only for adapters whose initialize() has no side effects
    preview_outputs = False

    def _init_table(self):
        """The part of ``__init__`` after the library's: declare the table's variables."""
        table = type(self).interface
        self.description = table.description
        self.version = table.version
        self.values = {}
        self.out = {}
        self.time = 0.0
        self.start_time = 0.0
        self.initialized = False
        self._status_cell = _offered_status_cell()
        self._errors = 0           # errors that stopped the instance (the cell's generation)
        self.error = None          # message of the error that stopped the instance
        self._warned = set()
        # outputs that depend on no input are computable from the parameters alone: such an
        # adapter (plant, path) answers output reads in Initialization Mode too (see _preview)
        # (opt-in: initialize() must then be free of side effects, unlike a network session)
        self._outputs_from_parameters = type(self).preview_outputs and all(
            v.depends == () for v in table.variables if v.causality == "output")
        self._preview_of = None
        self._stale = True         # inputs, time or state changed since the last refresh()
        for v in table.variables:
            var = self._declare(v, self._getter(v), self._setter(v))
            if v.causality == "output":
                self.out[v.name] = 0.0
            else:
                self.values[v.name] = v.start
            self.register_variable(var, nested=False)
        # value reference -> getter / setter of the Real variables, for the fast paths
        self._real_get = {vr: var.getter for vr, var in self.vars.items() if self._is_real(var)}
        self._real_set = {vr: var.setter for vr, var in self.vars.items()
                          if self._is_real(var) and var.setter is not None}
        outputs = {v.name for v in table.variables if v.causality == "output"}
        self._real_out = {vr: var.name for vr, var in self.vars.items() if self._is_real(var) and var.name in outputs}

    @property
    def error(self):
        """The message of the error that stopped the instance, or None. Setting it also sets
        the status the FMU's binary returns (the shim's status cell: 0 none, else the error's
        generation 1..255)."""
        return self._error

    @error.setter
    def error(self, message):
        self._error = message
        if message is not None:
            self._errors += 1
        cell = self._status_cell
        if cell is not None:
            cell[0] = 0 if message is None else self._errors % 255 + 1

    # ------------------------------------------------------------------ variable access
    def _getter(self, v):
        name = v.name
        if v.causality != "output":
            return lambda: self.values[name]

        def get():
            self._bring_outputs_up_to_date(name)
            return self.out[name]
        return get

    def _bring_outputs_up_to_date(self, name):
        """Before output ``name`` (and the others of the same call) is read: refresh() once per
        change of inputs, time or state (a failure becomes the FMU's error, outputs NaN); in
        Initialization Mode the preview (see :meth:`_preview`)."""
        if self.initialized:
            if self._stale and self.error is None:
                self._stale = False
                try:
                    self.refresh()
                except Exception as exc:  # noqa: BLE001 - every failure becomes an FMI error
                    self.fail(f"{self.instance_name}: cannot compute output {name} at t={self.time:.9g} s: "
                              f"{_describe(exc)}")
        elif self._outputs_from_parameters and self.error is None:
            self._preview()

    def _setter(self, v):
        name, conv, causality = v.name, _CONVERT[v.type], v.causality

        def set_(value):
            if causality == "parameter" and self.initialized:
                self.warn(f"parameter {name} is fixed: the change to {value!r} after initialization is ignored")
                return
            self.values[name] = conv(value)
            self._stale = True
        return set_

    def _get_reals(self, vrs, generic):
        """Get Reals: the library's generic version type-checks every reference on every call;
        the master calls this thousands of times a second, so look the values up directly (a
        call of outputs only, the master's, brings them up to date once and reads them)."""
        names = self._real_out
        try:
            keys = [names[vr] for vr in vrs]
        except KeyError:
            get = self._real_get
            try:
                return [get[vr]() for vr in vrs]
            except KeyError:
                return generic(vrs)  # raises the library's own error for a non-Real reference
        if keys:
            self._bring_outputs_up_to_date(keys[0])
        out = self.out
        return [out[k] for k in keys]

    def _set_reals(self, vrs, values, generic):
        """Set Reals, the fast path of :meth:`_get_reals`' kind."""
        put = self._real_set
        try:
            for vr, value in zip(vrs, values):
                put[vr](value)
        except KeyError:
            generic(vrs, values)

    # ------------------------------------------------------------------ FMI life cycle
    def exit_initialization_mode(self):
        try:
            self.initialize()
        except ValueError as exc:  # ParameterError, ConfigurationError, RobotParams' checks
            self.fail(f"{self.instance_name}: {INVALID_PARAMETER} {_describe(exc)}")
            return
        except Exception as exc:  # noqa: BLE001 - e.g. a hardware link that cannot be opened
            self.fail(f"{self.instance_name}: initialization failed: {_describe(exc)}")
            return
        self.initialized = True
        self._stale = True

    def _advance(self, current_time, step_size):
        """One communication step; True when it succeeded (False: refused, the error logged)."""
        fmi = self.FMI
        if self.error is None and not self.initialized:
            self.fail(f"{self.instance_name}: {fmi}DoStep before {fmi}ExitInitializationMode")
        if self.error is not None:
            self.log(self.error, self.STATUS_ERROR)
            return False
        self.time = t = float(current_time)
        h = float(step_size)
        try:
            self.step(t, h)
        except Exception as exc:  # noqa: BLE001
            self.fail(f"{self.instance_name}: step from t={current_time:.9g} s by {step_size:.6g} s "
                      f"failed: {_describe(exc)}")
            return False
        self.time = t + h
        self._stale = True
        return True

    def _preview(self):
        """Outputs read in Initialization Mode (outputs with initial="calculated" may be read
        after EnterInitializationMode; hosts such as libcosim propagate them to the connected
        inputs before ExitInitializationMode). For an adapter whose outputs depend on no input,
        a trial initialize() from the current parameter values computes them (again only when
        a value changed). A failure leaves the outputs as they are: it is reported by
        ExitInitializationMode."""
        key = repr(sorted(self.values.items()))
        if key == self._preview_of:
            return
        self._preview_of = key
        try:
            self.initialize()
        except Exception:  # noqa: BLE001 - reported at ExitInitializationMode
            pass

    # ------------------------------------------------------------------ adapter hooks
    def initialize(self):
        raise NotImplementedError

    def step(self, t, h):
        raise NotImplementedError

    def refresh(self):
        pass

    def core_state(self):
        return None

    def set_core_state(self, state):
        pass

    # ------------------------------------------------------------------ errors and warnings
    def fail(self, message):
        """Stop the instance with an FMI error: log it, outputs NaN, later steps refused."""
        if self.error is None:
            self.error = message
            for name in self.out:
                self.out[name] = math.nan
        self.log(message, self.STATUS_ERROR)

    def warn(self, message, once_key=None):
        key = once_key or message
        if key not in self._warned:
            self._warned.add(key)
            self.log(f"{self.instance_name}: {message}", self.STATUS_WARNING)

    # ------------------------------------------------------------------ FMU state
    def _get_fmu_state(self):
        return {"values": dict(self.values), "out": dict(self.out), "time": self.time,
                "start_time": self.start_time, "initialized": self.initialized, "error": self.error,
                "warned": sorted(self._warned), "core": self.core_state() if self.initialized else None}

    def _set_fmu_state(self, state):
        self.values = dict(state["values"])
        self.out = dict(state["out"])
        self.time = state["time"]
        self.start_time = state["start_time"]
        self.error = state["error"]
        self._warned = set(state["warned"])
        self._stale = True
        was = state["initialized"]
        if was and not self.initialized:
            try:
                self.initialize()
            except Exception as exc:  # noqa: BLE001
                self.fail(f"{self.instance_name}: cannot restore the FMU state: {_describe(exc)}")
                return
        self.initialized = was
        if was and state["core"] is not None:
            self.set_core_state(state["core"])


_CONVERT = {"Real": float, "Integer": int, "Boolean": bool, "String": str}

#: the dictionary in ``sys`` through which the native shim offers an instance its status cell,
#: under the identifier of the thread that constructs the instance (python_shim_loader.h)
STATUS_CELLS = "_ckc_fmu_status_cells"


def _offered_status_cell():
    """The status cell the native shim offers the instance being constructed on this thread
    (a bytearray of one byte), or None when the FMU runs without the shim."""
    cells = getattr(sys, STATUS_CELLS, None)
    cell = cells.get(threading.get_ident()) if isinstance(cells, dict) else None
    return cell if isinstance(cell, bytearray) and len(cell) == 1 else None


def _describe(exc):
    """One-line description of an exception: the core's typed errors by their message."""
    if isinstance(exc, CkcError):
        return f"{exc} ({type(exc).__name__})"
    return f"{type(exc).__name__}: {exc}"
