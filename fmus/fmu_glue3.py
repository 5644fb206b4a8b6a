"""FMI 3.0 glue of the ckc-fmu adapters: a pythonfmu3 instance driven by an interface table.

The FMI 3 counterpart of ``fmu_glue.py``. The FMI 3 build (``ckc_fmu.export.build.v3``)
vendors this file as the package's ``fmu_glue.py``, so the adapters' ``from fmu_glue import
TableSlave`` picks it up unchanged; the version-neutral logic is ``fmu_table.TableLogic``.

FMI 3.0 specifics:

* Real table rows become ``Float64``, Integer rows ``Int32``;
* a refused step returns fmi3Error (pythonfmu3 passes the status of an ``Fmi3StepResult``
  through; pythonfmu 0.7.0 for FMI 2 could only discard); a failed initialization and every
  later call state Terminated does not allow return fmi3Error through the native shim, which
  reads the status cell :class:`TableLogic` keeps (pythonfmu3 alone returns fmi3OK there);
* pythonfmu3 0.3.4 does not forward ``fmi3EnterInitializationMode``'s start time to Python:
  the instance takes it from the first ``fmi3DoStep`` when that is not at 0 (see
  :meth:`TableSlave.do_step`); the outputs read before that step are those of t = 0;
* model exchange (``derivatives``): an adapter that also mixes in pythonfmu3's
  ``ModelExchange`` names its continuous states and their derivatives in the class attribute
  ``derivatives`` (derivative variable -> state variable) and implements the
  ``get_continuous_states`` family itself.
"""
from __future__ import annotations

from types import SimpleNamespace

from pythonfmu3 import Boolean, Float64, Fmi3Causality, Fmi3Status, Fmi3StepResult, Fmi3Variability, Int32, \
    String
from pythonfmu3.fmi3slave import Fmi3SlaveBase

from .core.fmitypes import TABLE_TYPES, fmi3_element
from .fmu_table import TableLogic

_KIND = {t: {"Float64": Float64, "Int32": Int32, "Boolean": Boolean, "String": String}[fmi3_element(t)]
         for t in TABLE_TYPES}


class TableSlave(TableLogic, Fmi3SlaveBase):
    """Base class of the adapters (see :class:`TableLogic` for the hooks they implement)."""

    FMI = "fmi3"
    STATUS_OK, STATUS_WARNING, STATUS_ERROR = Fmi3Status.ok, Fmi3Status.warning, Fmi3Status.error

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._steps = 0
        self._init_table()
        # FMI 3.0 wants the independent variable declared; it follows the table's variables
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous,
                                       description="simulation time [s]", getter=lambda: self.time),
                               nested=False)

    def _declare(self, v, getter, setter):
        return _KIND[v.type](v.name, causality=getattr(Fmi3Causality, v.causality),
                             variability=getattr(Fmi3Variability, v.variability),
                             description=v.description, getter=getter, setter=setter)

    @staticmethod
    def _is_real(var):
        return isinstance(var, Float64)

    def get_float64(self, vrs):
        """fmi3GetFloat64 through the fast path (:meth:`TableLogic._get_reals`)."""
        return self._get_reals(vrs, super().get_float64)

    def set_float64(self, vrs, values):
        """fmi3SetFloat64 through the fast path."""
        self._set_reals(vrs, values, super().set_float64)

    def do_step(self, current_time, step_size):
        if self._steps == 0 and current_time != self.start_time and self.initialized and self._pure:
            self._restart_at(float(current_time))
        self._steps += 1
        ok = self._advance(current_time, step_size)
        return Fmi3StepResult(status=Fmi3Status.ok if ok else Fmi3Status.error)

    def update_discrete_states(self):
        """fmi3UpdateDiscreteStates (model exchange): nothing discrete to update. pythonfmu3
        0.3.4's C++ side reads the attributes ``discreteStatesNeedUpdate`` and
        ``nominalContinuousStatesChanged``, which its own result class spells
        ``discreteStateNeedUpdate`` / ``nominalsOfContinuousStatesChanged``: with that class the
        flags are never written and a host that starts them at true (fmusim) loops forever.
        This result carries the names the C++ side reads."""
        return SimpleNamespace(discreteStatesNeedUpdate=False, terminateSimulation=False,
                               nominalContinuousStatesChanged=False, valuesOfContinuousStatesChanged=False,
                               nextEventTimeDefined=False, nextEventTime=0.0)

    @property
    def _pure(self):
        """initialize() may run again (no session to a server): the adapters that save and
        restore their state."""
        return type(self).interface.can_get_and_set_state

    def _restart_at(self, start_time):
        """The start time learnt at the first step: initialize again from it (the state is
        still the initial one: no step has been taken)."""
        self.start_time = self.time = start_time
        self.exit_initialization_mode()
