"""The robot I/O server's settings (:class:`ServerConfig`), checked when they are made.

:func:`is_loopback` is the check behind the rule that a server without a key binds loopback
addresses only (anyone who reaches the port could command forces).
"""
from __future__ import annotations

import ipaddress
import math
import socket
from dataclasses import dataclass, field
from typing import Optional

from . import auth
from . import protocol as P
from .envelope import Envelope


@dataclass(frozen=True)
class ServerConfig:
    """What a :class:`~.server.RobotServer` is told; checked when it is made (ValueError naming the value).

    host, port : bind address (port 0 = an ephemeral port; see :attr:`.server.RobotServer.address`);
    without a ``key`` only a loopback host is accepted;
    watchdog : the watchdog cap [s]: a HELLO may ask for a shorter time, never a longer one;
    modes : timing modes offered (``'lockstep'``, ``'realtime'``);
    drop_rate : fault injection, probability [0, 1) of dropping each received and each sent
    datagram (seeded by ``seed``);
    poll : longest wait of the loop while a real-time session runs [s] (the emulator also
    catches up with the clock on every read and write, so this only bounds how much physics
    one catch-up computes);
    key : the pre-shared key (bytes, at least :data:`~.auth.MIN_KEY`) or None; never shown by ``repr``;
    envelope : the safety :class:`~ckc_fmu.hardware.envelope.Envelope` (None: no limits);
    refusal_period : [s] at most one log line per refusing reason and source address in this time.
    """

    host: str = "127.0.0.1"
    port: int = 0
    watchdog: float = 1.0
    modes: tuple[str, ...] = ("lockstep", "realtime")
    drop_rate: float = 0.0
    seed: int = 0
    poll: float = 5e-3
    key: Optional[bytes] = field(default=None, repr=False)
    envelope: Optional[Envelope] = None
    refusal_period: float = 10.0

    def __post_init__(self) -> None:
        if not (isinstance(self.port, int) and 0 <= self.port < 65536):
            raise ValueError(f"port must be an integer in 0..65535, got {self.port!r}")
        for name in ("watchdog", "poll", "refusal_period"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v > 0.0 and math.isfinite(v)):
                raise ValueError(f"{name} must be a positive time in s, got {v!r}")
        if not (0.0 <= self.drop_rate < 1.0):
            raise ValueError(f"drop rate must be in [0, 1), got {self.drop_rate!r}")
        if not self.modes:
            raise ValueError("modes: offer at least one timing mode ('lockstep', 'realtime')")
        for m in self.modes:
            P.mode_code(m)                      # ProtocolError (a ValueError) naming the mode
        if self.key is not None and not (isinstance(self.key, bytes) and len(self.key) >= auth.MIN_KEY):
            raise ValueError(f"key must be bytes of at least {auth.MIN_KEY}, got "
                             f"{type(self.key).__name__} of {len(self.key) if isinstance(self.key, bytes) else '?'}")
        if self.key is None and not is_loopback(self.host):
            raise ValueError(f"--host {self.host}: without a key (--key-file) the robot server binds only loopback "
                             f"addresses, since anyone who reaches the port could command forces")


def is_loopback(host: str) -> bool:
    """True if ``host`` names (or resolves to) a loopback address."""
    try:
        return ipaddress.ip_address(socket.gethostbyname(host)).is_loopback
    except (OSError, ValueError):
        return False
