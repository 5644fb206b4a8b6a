"""A client's open session with the robot I/O server (:class:`Session`): its peer, timing mode,
step, watchdog, link key and latched states (watchdog trip, fault, safety stop, closed)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

from . import protocol as P


@dataclass
class Session:
    """An open session (a CONFIRM answered with a WELCOME); ``live`` until closed, tripped, faulted or stopped."""

    id: int
    peer: tuple
    mode: int
    step: float
    watchdog: float
    hello_seq: int
    hello_stamp: float
    nonce: bytes = b""
    key: Optional[bytes] = None         # the session key (None: unauthenticated link)
    server_nonce: bytes = b""
    last_seq: int = 0                   # the latest accepted client seq (authenticated links)
    welcome: bytes = b""
    last_k: int = -1
    last_sample: Optional[P.Sample] = None
    last_heard: float = math.nan        # server clock of the latest accepted datagram of the session [s]
    started: bool = False
    tripped: bool = False               # the watchdog tripped (before the first command: the session expired)
    fault: str = ""
    stop: Optional[tuple] = None        # the latched safety stop (code, axis, value, limit)
    closed: bool = False

    @property
    def live(self) -> bool:
        return not (self.closed or self.tripped or self.fault or self.stop)

    @property
    def flags(self) -> int:
        f = P.Flag.REALTIME if self.mode == P.REALTIME else 0
        if self.tripped:
            f |= P.Flag.WATCHDOG
        if self.fault:
            f |= P.Flag.FAULT
        if self.stop:
            f |= P.Flag.STOPPED
        return f
