"""FMI 2.0 glue of the ckc-fmu adapters: a pythonfmu slave driven by an interface table.

This file is not imported from the source tree. The build (``ckc_fmu.export.build.v2``) copies it
into each FMU's vendored core package (``ckc_core_<hash>/fmu_glue.py``) next to the core
modules and the version-neutral half of the glue (``fmu_table.py``, :class:`TableLogic`:
variables from the table, errors, state), which it imports relatively; the FMU scripts
import it as ``fmu_glue`` and the build rewrites that import to the vendored package.

FMI 2.0 specifics: pythonfmu 0.7.0 maps a refused step to fmi2Discard, has no way to return
fmi2Error and returns fmi2OK from a failed ``fmi2ExitInitializationMode``. The FMU's binary,
ckc-fmu's native shim, returns the truth instead: fmi2Error from the call in which the
instance stopped with an error and from every later call the FMI 2.0 "error" state does
not allow (it reads the status cell :class:`TableLogic` keeps; see docs/fmus.md). An FMU
left as pythonfmu built it (no C compiler at build time) keeps pythonfmu's statuses.
pythonfmu forwards log messages only when the instance was created with loggingOn = true
(fmpy: ``instantiate(loggingOn=True)`` / ``simulate_fmu(debug_logging=True)``).
"""
from __future__ import annotations

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

from .core.fmitypes import TABLE_TYPES
from .fmu_table import TableLogic

_KIND = dict(zip(TABLE_TYPES, (Real, Integer, Boolean, String)))  # pythonfmu names them as the table does


class TableSlave(TableLogic, Fmi2Slave):
    """Base class of the adapters (see :class:`TableLogic` for the hooks they implement)."""

    FMI = "fmi2"
    STATUS_OK, STATUS_WARNING, STATUS_ERROR = Fmi2Status.ok, Fmi2Status.warning, Fmi2Status.error

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._init_table()

    def _declare(self, v, getter, setter):
        return _KIND[v.type](v.name, causality=getattr(Fmi2Causality, v.causality),
                             variability=getattr(Fmi2Variability, v.variability),
                             description=v.description, getter=getter, setter=setter)

    @staticmethod
    def _is_real(var):
        return isinstance(var, Real)

    def get_real(self, vrs):
        """fmi2GetReal through the fast path (:meth:`TableLogic._get_reals`)."""
        return self._get_reals(vrs, super().get_real)

    def set_real(self, vrs, values):
        """fmi2SetReal through the fast path."""
        self._set_reals(vrs, values, super().set_real)

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.start_time = float(start_time)
        self.time = float(start_time)

    def do_step(self, current_time, step_size):
        return self._advance(current_time, step_size)
