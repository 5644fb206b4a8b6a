"""The interface a data-acquisition driver implements to back the robot I/O server.

A lab plugs its real I/O in by subclassing :class:`RobotDriver` and passing an instance to
:class:`~ckc_fmu.hardware.server.RobotServer` (or ``ckc-fmu robot-server --backend
module:Class``). The server owns the network, the session, the watchdog and the timing
mode; the driver only touches the hardware. The calls, in the order the server makes them:

``open()``
    acquire the I/O (open the DAQ board, enable the amplifiers with zero command).
``reset() -> bool``
    bring the robot to its initial state if the backend can (an emulator can; a real
    robot cannot and returns False: the robot is where it is).
``begin(realtime)``
    a session starts in real-time (True) or lock-step (False) mode (after ``reset`` and a
    zero-force ``write``); a no-op unless the backend keeps a clock of its own.
``time() -> float [s]``
    the robot clock, monotonic; the time stamp of :meth:`read`'s samples.
``read() -> Reading``
    the latest measurement: link lengths l1, l2 [m] (the LVDTs) and their rates [m/s]
    (measured, or differentiated by the driver), with the time it was taken.
``write(f1, f2)``
    command the actuator forces [N] (converted to amplifier commands by the driver).
    The forces are held until the next call.
``step(h)``  (simulated backends only, ``lockstep = True``)
    advance the physics by exactly h [s] under the held forces (lock-step mode).
``poll()``
    called at least every few milliseconds while a session runs: housekeeping (a real-time
    emulator advances its physics to the wall clock here).
``close()``
    zero the forces and release the I/O; called on every path out of the server.

Any exception raised by a driver call is a *fault*: the server sets the forces to zero,
answers with an ERROR datagram and accepts no further commands in that session. Raise
:class:`DriverFault` for the faults you detect yourself (end stop, amplifier fault, sensor
out of range): its text is meant for the peer and travels as it is in the ERROR (so write a
sentence an operator understands, with the values). Any other exception is a defect of the
driver: the peer is told only its type ("internal error of backend ..."), the server's log
gets the traceback.

Attributes the server sends in the handshake: ``name`` (str), ``params`` (a
:class:`~ckc_fmu.core.params.RobotParams`: the robot's constants), ``sample_rate`` [Hz] (the
data-acquisition rate), ``max_step`` [s] (the physics sub-step of a simulator, 0 for
hardware) and ``lockstep`` (bool). The server also reports ``lag`` [s] in its counters: the
physics a simulated backend gave up because the CPU could not keep up (0 for hardware).
"""
from __future__ import annotations

from dataclasses import dataclass

from ..core.params import REPORT, RobotParams


class DriverFault(RuntimeError):
    """A fault the backend reports (end stop, model left its domain, I/O error).

    Its text is meant for the peer: the server sends it as it is in the ERROR ``fault``."""


@dataclass(frozen=True)
class Reading:
    """One measurement: t [s] (robot clock), l1, l2 [m], l1_dot, l2_dot [m/s]."""

    t: float
    l1: float
    l2: float
    l1_dot: float
    l2_dot: float


class RobotDriver:
    """Base class of the server's backends (see the module docstring for the contract)."""

    name: str = "driver"
    params: RobotParams = REPORT
    sample_rate: float = 0.0
    max_step: float = 0.0
    lockstep: bool = False
    lag: float = 0.0

    def open(self) -> None:
        """Acquire the I/O; forces start at zero."""

    def close(self) -> None:
        """Zero the forces and release the I/O."""

    def reset(self) -> bool:
        """Return the robot to its initial state if possible; False if the backend cannot."""
        return False

    def begin(self, realtime: bool) -> None:
        """A session starts, in real-time (True) or lock-step mode; nothing to do by default."""

    def time(self) -> float:
        """Robot clock [s]."""
        raise NotImplementedError

    def read(self) -> Reading:
        """The latest measurement."""
        raise NotImplementedError

    def write(self, f1: float, f2: float) -> None:
        """Command the actuator forces f1, f2 [N], held until the next call."""
        raise NotImplementedError

    def step(self, h: float) -> None:
        """Lock-step only: advance the physics by h [s] under the held forces."""
        raise DriverFault(f"backend {self.name!r} cannot run in lock-step (it is real hardware)")

    def poll(self) -> None:
        """Housekeeping while a session runs (called every few ms)."""
