"""Robot I/O wire protocol, version 1: binary datagrams over UDP (stdlib ``struct`` only).

Every datagram is ``header + payload + crc``, all fields in network byte order:

==========  =======  ===============================================================
field       format   meaning
==========  =======  ===============================================================
magic       4s       ``b"CKCR"``
version     B        :data:`VERSION` (1)
type        B        message type (:class:`MsgType`)
flags       H        status flags from the server (:class:`Flag`); 0 from the client
session     I        session id given by the server in WELCOME (0 in HELLO)
seq         I        client: its request sequence number; server: the seq it answers
stamp       d        sender's clock [s] (client: monotonic clock; server: robot time)
payload     ...      per type, fixed size (below)
crc         I        CRC-32 (zlib) of everything before it
==========  =======  ===============================================================

Payloads (sizes are fixed; a datagram of the wrong size for its type is malformed):

* HELLO (client -> server): ``mode B, options B, pad 2x, step d [s], watchdog d [s]``.
  mode: :data:`LOCKSTEP` or :data:`REALTIME`; options bit 0: reset the emulated robot
  to its initial state (a hardware driver ignores it); watchdog 0 = the server's default.
* WELCOME (server -> client): ``mode B, lockstep_ok B, pad 2x, sample_rate d [Hz],
  watchdog d [s], max_step d [s], robot 10d, backend 24s, sample`` where robot is
  (d, m1, m, lm, g, home_l1, home_l2, l_min, l_max, min_depth) in SI units and sample is
  the initial :data:`SAMPLE_FIELDS` block.
* COMMAND (client -> server): ``k Q, h d [s], F1 d [N], F2 d [N]``: the forces to hold
  for communication step k (k = 0, 1, ...) of size h. A command is idempotent by k.
* SAMPLE (server -> client): ``k Q``, the sample block ``t d [s], l1 d, l2 d [m],
  l1_dot d, l2_dot d [m/s], x d, y d [m]``, the applied forces ``F1 d, F2 d [N]`` and
  the counters ``malformed I, foreign I, stale I, duplicate I, injected_drops I,
  watchdog_trips I``.
* ERROR (server -> client): ``code H, length H, text`` (UTF-8, at most 400 bytes).
* BYE (client -> server, and the server's acknowledgement): no payload.

The functions here never raise anything but :class:`ProtocolError` on bad input.
"""
from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass
from typing import Optional, Union

MAGIC = b"CKCR"
VERSION = 1

LOCKSTEP = 0
REALTIME = 1
MODES = {"lockstep": LOCKSTEP, "realtime": REALTIME}
MODE_NAMES = {v: k for k, v in MODES.items()}

OPT_RESET = 1

MAX_DATAGRAM = 1024
MAX_TEXT = 400


class MsgType:
    HELLO = 1
    WELCOME = 2
    COMMAND = 3
    SAMPLE = 4
    ERROR = 5
    BYE = 6


class Flag:
    """Status flags in the header of server datagrams (bit mask)."""

    WATCHDOG = 1      #: the watchdog has tripped in this session: forces are held at zero
    FAULT = 2         #: the backend reported a fault; the session accepts no more commands
    REALTIME = 4      #: the session runs in real-time mode
    DUPLICATE = 8     #: this reply answers a repeated command (lock-step: cached result)


class ErrorCode:
    BAD_REQUEST = 1   #: a well-formed request that makes no sense (step gap, h <= 0, ...)
    BUSY = 2          #: another peer holds the session
    FAULT = 3         #: backend fault (configuration left the model, end stop, driver error)
    UNSUPPORTED = 4   #: the backend does not offer the requested timing mode
    SHUTDOWN = 5      #: the server is shutting down
    WATCHDOG = 6      #: (reserved) watchdog trip reported as an error


ERROR_NAMES = {v: k.lower() for k, v in vars(ErrorCode).items() if not k.startswith("_")}

HEADER = struct.Struct("!4sBBHIId")
CRC = struct.Struct("!I")
ROBOT_FIELDS = ("d", "m1", "m", "lm", "g", "home_l1", "home_l2", "l_min", "l_max", "min_depth")
SAMPLE_FIELDS = ("t", "l1", "l2", "l1_dot", "l2_dot", "x", "y")
COUNTER_FIELDS = ("malformed", "foreign", "stale", "duplicate", "injected_drops", "watchdog_trips")

_HELLO = struct.Struct("!BB2xdd")
_WELCOME = struct.Struct("!BB2xddd10d24s7d")
_COMMAND = struct.Struct("!Qddd")
_SAMPLE = struct.Struct("!Q7d2d6I")
_ERROR = struct.Struct("!HH")

_PAYLOAD_SIZE = {
    MsgType.HELLO: _HELLO.size,
    MsgType.WELCOME: _WELCOME.size,
    MsgType.COMMAND: _COMMAND.size,
    MsgType.SAMPLE: _SAMPLE.size,
    MsgType.BYE: 0,
}


class ProtocolError(ValueError):
    """A datagram that is not a valid version-1 message (the reason is the message)."""


@dataclass(frozen=True)
class Header:
    type: int
    flags: int
    session: int
    seq: int
    stamp: float


@dataclass(frozen=True)
class Hello:
    mode: int
    reset: bool
    step: float
    watchdog: float


@dataclass(frozen=True)
class Welcome:
    mode: int
    lockstep_ok: bool
    sample_rate: float
    watchdog: float
    max_step: float
    robot: tuple            # ROBOT_FIELDS, SI
    backend: str
    sample: tuple           # SAMPLE_FIELDS


@dataclass(frozen=True)
class Command:
    k: int
    h: float
    f1: float
    f2: float


@dataclass(frozen=True)
class Sample:
    k: int
    t: float
    l1: float
    l2: float
    l1_dot: float
    l2_dot: float
    x: float
    y: float
    f1: float
    f2: float
    counters: tuple         # COUNTER_FIELDS

    def counter(self, name: str) -> int:
        return self.counters[COUNTER_FIELDS.index(name)]


@dataclass(frozen=True)
class Error:
    code: int
    text: str


@dataclass(frozen=True)
class Bye:
    pass


Payload = Union[Hello, Welcome, Command, Sample, Error, Bye]


# --------------------------------------------------------------------------------------------
# encoding

def _frame(mtype: int, flags: int, session: int, seq: int, stamp: float, body: bytes) -> bytes:
    head = HEADER.pack(MAGIC, VERSION, mtype, flags & 0xFFFF, session & 0xFFFFFFFF, seq & 0xFFFFFFFF,
                       float(stamp))
    data = head + body
    return data + CRC.pack(zlib.crc32(data) & 0xFFFFFFFF)


def encode_hello(seq: int, stamp: float, mode: int, step: float, watchdog: float = 0.0,
                 reset: bool = True) -> bytes:
    return _frame(MsgType.HELLO, 0, 0, seq, stamp,
                  _HELLO.pack(mode, OPT_RESET if reset else 0, float(step), float(watchdog)))


def encode_welcome(session: int, seq: int, stamp: float, flags: int, w: Welcome) -> bytes:
    backend = w.backend.encode("utf-8")[:24]
    return _frame(MsgType.WELCOME, flags, session, seq, stamp,
                  _WELCOME.pack(w.mode, 1 if w.lockstep_ok else 0, w.sample_rate, w.watchdog, w.max_step,
                                *w.robot, backend, *w.sample))


def encode_command(session: int, seq: int, stamp: float, k: int, h: float, f1: float, f2: float) -> bytes:
    return _frame(MsgType.COMMAND, 0, session, seq, stamp, _COMMAND.pack(k, h, f1, f2))


def encode_sample(session: int, seq: int, stamp: float, flags: int, s: Sample) -> bytes:
    return _frame(MsgType.SAMPLE, flags, session, seq, stamp,
                  _SAMPLE.pack(s.k, s.t, s.l1, s.l2, s.l1_dot, s.l2_dot, s.x, s.y, s.f1, s.f2,
                               *(min(int(c), 0xFFFFFFFF) for c in s.counters)))


def encode_error(session: int, seq: int, stamp: float, flags: int, code: int, text: str) -> bytes:
    raw = text.encode("utf-8")[:MAX_TEXT]
    return _frame(MsgType.ERROR, flags, session, seq, stamp, _ERROR.pack(code, len(raw)) + raw)


def encode_bye(session: int, seq: int, stamp: float, flags: int = 0) -> bytes:
    return _frame(MsgType.BYE, flags, session, seq, stamp, b"")


# --------------------------------------------------------------------------------------------
# decoding

def decode(data: bytes) -> tuple[Header, Payload]:
    """Parse one datagram; :class:`ProtocolError` naming the defect otherwise."""
    n = len(data)
    if n < HEADER.size + CRC.size:
        raise ProtocolError(f"datagram of {n} bytes is shorter than header + crc ({HEADER.size + CRC.size})")
    if n > MAX_DATAGRAM:
        raise ProtocolError(f"datagram of {n} bytes exceeds {MAX_DATAGRAM}")
    magic, version, mtype, flags, session, seq, stamp = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise ProtocolError(f"bad magic {magic!r} (expected {MAGIC!r})")
    if version != VERSION:
        raise ProtocolError(f"protocol version {version} not supported (this side speaks {VERSION})")
    (crc,) = CRC.unpack_from(data, n - CRC.size)
    if zlib.crc32(data[:-CRC.size]) & 0xFFFFFFFF != crc:
        raise ProtocolError("crc mismatch")
    body = data[HEADER.size:n - CRC.size]
    head = Header(mtype, flags, session, seq, stamp)
    if mtype == MsgType.ERROR:
        if len(body) < _ERROR.size:
            raise ProtocolError("ERROR datagram without code")
        code, length = _ERROR.unpack_from(body)
        if len(body) != _ERROR.size + length:
            raise ProtocolError("ERROR datagram text length mismatch")
        return head, Error(code, body[_ERROR.size:].decode("utf-8", "replace"))
    size = _PAYLOAD_SIZE.get(mtype)
    if size is None:
        raise ProtocolError(f"unknown message type {mtype}")
    if len(body) != size:
        raise ProtocolError(f"message type {mtype} needs a {size}-byte payload, got {len(body)}")
    if mtype == MsgType.COMMAND:
        return head, Command(*_COMMAND.unpack(body))
    if mtype == MsgType.SAMPLE:
        v = _SAMPLE.unpack(body)
        return head, Sample(v[0], *v[1:10], tuple(v[10:]))
    if mtype == MsgType.HELLO:
        mode, opts, step, watchdog = _HELLO.unpack(body)
        if mode not in MODE_NAMES:
            raise ProtocolError(f"HELLO with unknown timing mode {mode}")
        return head, Hello(mode, bool(opts & OPT_RESET), step, watchdog)
    if mtype == MsgType.WELCOME:
        v = _WELCOME.unpack(body)
        return head, Welcome(v[0], bool(v[1]), v[2], v[3], v[4], tuple(v[5:15]),
                             v[15].rstrip(b"\0").decode("utf-8", "replace"), tuple(v[16:23]))
    return head, Bye()


def describe_flags(flags: int) -> str:
    names = [n.lower() for n, b in (("WATCHDOG", Flag.WATCHDOG), ("FAULT", Flag.FAULT),
                                    ("REALTIME", Flag.REALTIME), ("DUPLICATE", Flag.DUPLICATE)) if flags & b]
    return "|".join(names) or "none"


def mode_code(name: Optional[str]) -> int:
    """Timing mode code of ``'lockstep'`` / ``'realtime'``; ProtocolError otherwise."""
    key = (name or "").strip().lower().replace("-", "").replace("_", "")
    if key not in MODES:
        raise ProtocolError(f"timing mode {name!r} is not one of {', '.join(MODES)}")
    return MODES[key]
