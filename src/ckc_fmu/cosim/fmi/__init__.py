"""The FMU instances the master steps, one runtime module per FMI version behind one protocol.

* :mod:`.log`   status values, :class:`LogSink` and the routing of every FMU's log messages
* :mod:`.base`  what the versions share: extraction through the cache, the truncated-library
  check, checked calls, reset, terminate, free
* :mod:`.v2`    FMI 2.0 on ``fmpy.fmi2.FMU2Slave``;  :mod:`.v3`  FMI 3.0 on ``fmpy.fmi3.FMU3Slave``

:func:`make_slave` picks the runtime of a scenario component by the FMI version its model
description read recorded (``Component.fmi_version``), through :data:`RUNTIMES`: adding FMI
version N is one module ``vN.py`` and one entry there.
"""
from __future__ import annotations

from typing import Any, Callable, Protocol, Sequence

from ...core.errors import InputError
from .base import CallNames
from .log import LogSink
from .v2 import Fmu2Slave
from .v3 import Fmu3Slave

__all__ = ["RUNTIMES", "CallNames", "LogSink", "Slave", "make_slave", "make_slaves"]


class Slave(Protocol):
    """One component instance as the master drives it, in version-neutral verbs.

    Call order: ``instantiate`` -> ``setup_experiment`` (the start and stop times) ->
    ``set_start`` ... -> ``enter_initialization_mode`` -> (``get_real`` / ``set_real``) ->
    ``exit_initialization_mode`` -> {``set_real``, ``get_real``, ``do_step``} ... ->
    ``terminate`` -> ``free``; or, for another run on the same instance, ``reset`` in place of
    ``free`` + ``instantiate`` (then ``setup_experiment`` ... again). ``free`` is safe after a
    failure at any stage and idempotent.

    The hot calls are bound once to the raw C functions and the instance handle, so that the
    loop makes no attribute look-ups, builds no arrays and gets the status (0..4: OK, Warning,
    Discard, Error, Fatal) back as an int:

    * ``get_real(vr_array, n, value_array) -> status``  (fmi2GetReal / fmi3GetFloat64)
    * ``set_real(vr_array, n, value_array) -> status``  (fmi2SetReal / fmi3SetFloat64)
    * ``do_step(t, h, no_set_prior) -> status``          (fmi2DoStep / fmi3DoStep)

    They may exist only once ``instantiate`` has returned: take them from the instance after
    it, never before. ``calls`` names the C functions behind the verbs (for error messages).
    FMU log messages go to the :class:`LogSink` given to ``instantiate`` / ``reset``.
    """

    name: str
    calls: CallNames
    get_real: Callable[[Any, int, Any], int]
    set_real: Callable[[Any, int, Any], int]
    do_step: Callable[[float, float, int], int]

    def instantiate(self, log: LogSink) -> None: ...
    def setup_experiment(self, start: float, stop: float) -> None: ...
    def set_start(self, vr: int, type_: str, value) -> None: ...
    def enter_initialization_mode(self) -> None: ...
    def exit_initialization_mode(self) -> None: ...
    def reset(self, log: LogSink) -> None: ...
    def terminate(self) -> None: ...
    def free(self) -> None: ...


#: the runtime of each FMI major version (the model description's fmiVersion before its ".")
RUNTIMES: dict[str, type] = {"2": Fmu2Slave, "3": Fmu3Slave}


def make_slave(component, *, private_extraction: bool = False) -> Slave:
    """The slave (not yet instantiated) of a scenario component, by its ``fmi_version``;
    ``private_extraction``: unzip into its own folder instead of the shared cache.
    InputError naming the component and the version when no runtime runs it."""
    runtime = RUNTIMES.get(component.fmi_version.split(".")[0])
    if runtime is None:
        raise InputError(f"{component.name} ({component.fmu}): FMI version {component.fmi_version} is not "
                         f"supported; expected one of {', '.join(f'{v}.0' for v in RUNTIMES)}")
    return runtime(component.name, component.fmu, component.guid, private_extraction=private_extraction)


def make_slaves(components: Sequence) -> list[Slave]:
    """One slave per scenario component (see :func:`make_slave`)."""
    return [make_slave(c) for c in components]
