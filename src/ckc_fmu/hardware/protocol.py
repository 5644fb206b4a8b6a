"""Robot I/O wire protocol, version 3: binary datagrams over UDP (stdlib ``struct``, ``hmac``).

Every datagram is ``header + payload + trailer``, all fields in network byte order:

==========  =======  ===============================================================
field       format   meaning
==========  =======  ===============================================================
magic       4s       ``b"CKCR"``
version     B        :data:`VERSION` (3)
type        B        message type (:class:`MsgType`)
flags       H        status flags from the server (:class:`Flag`); 0 from the client
session     I        session id given by the server in CHALLENGE (0 in HELLO)
seq         I        client: its request sequence number; server: the seq it answers
stamp       d        sender's clock [s] (client: monotonic clock; server: robot time)
auth        B 3x     trailer kind: :data:`AUTH_NONE` (CRC-32) or :data:`AUTH_HMAC` (tag)
payload     ...      per type, fixed size (below)
trailer     I | 16s  CRC-32 (zlib) of everything before it, or its HMAC-SHA256 tag
                     truncated to 16 bytes (:mod:`.auth`: which key signs what)
==========  =======  ===============================================================

Payloads (sizes are fixed; a datagram of the wrong size for its type is malformed):

* HELLO (client -> server): ``mode B, options B, pad 2x, step d [s], watchdog d [s],
  nonce 16s``. mode: :data:`LOCKSTEP` or :data:`REALTIME`; options bit 0: reset the
  emulated robot to its initial state (a hardware driver ignores it); watchdog 0 = the
  server's default (the server grants at most its own cap); nonce: fresh random bytes of
  this connection.
* CHALLENGE (server -> client, answers a HELLO): ``client_nonce 16s, server_nonce 16s``: the
  HELLO's nonce echoed and a fresh one of the server's. The session id is in the header.
* CONFIRM (client -> server, answers a CHALLENGE): ``server_nonce 16s`` echoed; with a key it
  is tagged with the session key, proving that the client holds the key and saw this very
  challenge. Only a CONFIRM makes the handshake a session that holds the robot.
* WELCOME (server -> client, answers a CONFIRM) (server -> client): ``mode B, lockstep_ok B, pad 2x, sample_rate d [Hz],
  watchdog d [s], max_step d [s], robot 10d, backend 24s, sample 7d, envelope 4d,
  client_nonce 16s, server_nonce 16s`` where robot is (d, m1, m, lm, g, home_l1, home_l2,
  l_min, l_max, min_depth) in SI units, watchdog the time granted (min(asked, cap)), sample
  the initial :data:`SAMPLE_FIELDS` block and envelope the server's safety envelope
  :data:`ENVELOPE_FIELDS` (inf: no limit).
* COMMAND (client -> server): ``k Q, h d [s], F1 d [N], F2 d [N]``: the forces to hold
  for communication step k (k = 0, 1, ...) of size h. A command is idempotent by k.
* SAMPLE (server -> client): ``k Q``, the sample block ``t d [s], l1 d, l2 d [m],
  l1_dot d, l2_dot d [m/s], x d, y d [m]``, the applied forces ``F1 d, F2 d [N]``, the
  counters :data:`COUNTER_FIELDS` (8 I) and the latched safety stop ``code H, axis H,
  value d, limit d`` (code 0: none; :class:`Stop`).
* ERROR (server -> client): ``code H, length H, text`` (UTF-8, at most 400 bytes).
* BYE (client -> server, and the server's acknowledgement): no payload.

The functions here never raise anything but :class:`ProtocolError` on bad input.
"""
from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass
from typing import Optional, Union

from . import auth

MAGIC = b"CKCR"
VERSION = 3
DEFAULT_WATCHDOG = 1.0      #: [s] the server's default watchdog time, which is also its cap

LOCKSTEP = 0
REALTIME = 1
MODES = {"lockstep": LOCKSTEP, "realtime": REALTIME}
MODE_NAMES = {v: k for k, v in MODES.items()}

OPT_RESET = 1

AUTH_NONE = 0     #: trailer: CRC-32 (no key on either side)
AUTH_HMAC = 1     #: trailer: truncated HMAC-SHA256 tag (pre-shared key)
AUTH_NAMES = {AUTH_NONE: "unauthenticated (CRC-32)", AUTH_HMAC: "authenticated (HMAC-SHA256)"}

MAX_DATAGRAM = 1024
MAX_TEXT = 400


class MsgType:
    HELLO = 1
    WELCOME = 2
    COMMAND = 3
    SAMPLE = 4
    ERROR = 5
    BYE = 6
    CHALLENGE = 7
    CONFIRM = 8


class Flag:
    """Status flags in the header of server datagrams (bit mask)."""

    WATCHDOG = 1      #: the watchdog has tripped in this session: forces are held at zero
    FAULT = 2         #: the backend reported a fault; the session accepts no more commands
    REALTIME = 4      #: the session runs in real-time mode
    DUPLICATE = 8     #: this reply answers a repeated command (lock-step: cached result)
    STOPPED = 16      #: the safety envelope latched a stop: forces are held at zero (cause in the SAMPLE)
    SATURATED = 32    #: the commanded forces of this step exceeded the force limit and were saturated


class ErrorCode:
    BAD_REQUEST = 1   #: a well-formed request that makes no sense (step gap, h <= 0, ...)
    BUSY = 2          #: another peer holds the session
    FAULT = 3         #: backend fault (configuration left the model, end stop, driver error)
    UNSUPPORTED = 4   #: the backend does not offer the requested timing mode (or protocol version)
    SHUTDOWN = 5      #: the server is shutting down
    WATCHDOG = 6      #: (reserved) watchdog trip reported as an error
    AUTH_FAILED = 7   #: a HELLO that does not authenticate with this server's key (or lack of one)


class Stop:
    """Cause of a latched safety stop (SAMPLE ``stop code``)."""

    NONE = 0
    STROKE = 1        #: a measured length left the soft stroke limits
    SPEED = 2         #: a measured length rate exceeded the speed limit


STOP_NAMES = {Stop.STROKE: "stroke limit", Stop.SPEED: "speed limit"}
ERROR_NAMES = {v: k.lower() for k, v in vars(ErrorCode).items() if not k.startswith("_")}

HEADER = struct.Struct("!4sBBHIIdB3x")
_HEADER_V1 = struct.Struct("!4sBBHIId")         # the common prefix, and version 1's whole header
CRC = struct.Struct("!I")
TRAILER_SIZE = {AUTH_NONE: CRC.size, AUTH_HMAC: auth.TAG_SIZE}
ROBOT_FIELDS = ("d", "m1", "m", "lm", "g", "home_l1", "home_l2", "l_min", "l_max", "min_depth")
SAMPLE_FIELDS = ("t", "l1", "l2", "l1_dot", "l2_dot", "x", "y")
ENVELOPE_FIELDS = ("max_force", "stroke_min", "stroke_max", "max_speed")
NO_ENVELOPE = (math.inf, -math.inf, math.inf, math.inf)
NO_STOP = (Stop.NONE, 0, 0.0, 0.0)
COUNTER_FIELDS = ("malformed", "foreign", "stale", "duplicate", "injected_drops", "watchdog_trips",
                  "unauthenticated", "replayed")

_HELLO = struct.Struct("!BB2xdd16s")
_WELCOME = struct.Struct("!BB2xddd10d24s7d4d16s16s")
_COMMAND = struct.Struct("!Qddd")
_SAMPLE = struct.Struct("!Q7d2d8IHHdd")
_ERROR = struct.Struct("!HH")
_CHALLENGE = struct.Struct("!16s16s")
_CONFIRM = struct.Struct("!16s")

_PAYLOAD_SIZE = {
    MsgType.HELLO: _HELLO.size,
    MsgType.WELCOME: _WELCOME.size,
    MsgType.COMMAND: _COMMAND.size,
    MsgType.SAMPLE: _SAMPLE.size,
    MsgType.BYE: 0,
    MsgType.CHALLENGE: _CHALLENGE.size,
    MsgType.CONFIRM: _CONFIRM.size,
}
_ZERO_NONCE = bytes(auth.NONCE_SIZE)


class ProtocolError(ValueError):
    """A datagram that is not a valid version-3 message (the reason is the message)."""

    def __init__(self, message: str, header: Optional["Header"] = None) -> None:
        super().__init__(message)
        self.header = header        # the parsed header when the defect is past it, else None


class AuthError(ProtocolError):
    """A well-formed datagram whose trailer does not authenticate it with this side's key.

    ``carried``: the datagram's trailer kind (:data:`AUTH_NONE` / :data:`AUTH_HMAC`)."""

    def __init__(self, message: str, header: "Header", carried: int) -> None:
        super().__init__(message, header)
        self.carried = carried


class VersionError(ProtocolError):
    """A datagram of another protocol version (``version``; header: its version-1-layout prefix)."""

    def __init__(self, message: str, header: "Header", version: int) -> None:
        super().__init__(message, header)
        self.version = version


@dataclass(frozen=True)
class Header:
    type: int
    flags: int
    session: int
    seq: int
    stamp: float
    auth: int = AUTH_NONE


@dataclass(frozen=True)
class Hello:
    mode: int
    reset: bool
    step: float
    watchdog: float
    nonce: bytes = _ZERO_NONCE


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
    envelope: tuple = NO_ENVELOPE       # ENVELOPE_FIELDS, SI
    client_nonce: bytes = _ZERO_NONCE   # the HELLO's nonce, echoed
    server_nonce: bytes = _ZERO_NONCE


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
    stop: tuple = NO_STOP   # (Stop code, axis 1|2, value, limit crossed) [m or m/s]

    def counter(self, name: str) -> int:
        return self.counters[COUNTER_FIELDS.index(name)]


@dataclass(frozen=True)
class Error:
    code: int
    text: str


@dataclass(frozen=True)
class Bye:
    pass


@dataclass(frozen=True)
class Challenge:
    client_nonce: bytes     # the HELLO's nonce, echoed
    server_nonce: bytes     # fresh random bytes of the server


@dataclass(frozen=True)
class Confirm:
    server_nonce: bytes     # the CHALLENGE's server nonce, echoed


Payload = Union[Hello, Welcome, Command, Sample, Error, Bye, Challenge, Confirm]


# --------------------------------------------------------------------------------------------
# encoding

def _frame(mtype: int, flags: int, session: int, seq: int, stamp: float, body: bytes,
           key: Optional[bytes] = None, version: int = VERSION) -> bytes:
    kind = AUTH_NONE if key is None else AUTH_HMAC
    head = HEADER.pack(MAGIC, version, mtype, flags & 0xFFFF, session & 0xFFFFFFFF, seq & 0xFFFFFFFF,
                       float(stamp), kind)
    data = head + body
    if key is None:
        return data + CRC.pack(zlib.crc32(data) & 0xFFFFFFFF)
    return data + auth.tag(key, data)


def encode_hello(seq: int, stamp: float, mode: int, step: float, watchdog: float = 0.0,
                 reset: bool = True, nonce: bytes = _ZERO_NONCE, key: Optional[bytes] = None) -> bytes:
    return _frame(MsgType.HELLO, 0, 0, seq, stamp,
                  _HELLO.pack(mode, OPT_RESET if reset else 0, float(step), float(watchdog), nonce), key)


def encode_welcome(session: int, seq: int, stamp: float, flags: int, w: Welcome,
                   key: Optional[bytes] = None) -> bytes:
    backend = w.backend.encode("utf-8")[:24]
    return _frame(MsgType.WELCOME, flags, session, seq, stamp,
                  _WELCOME.pack(w.mode, 1 if w.lockstep_ok else 0, w.sample_rate, w.watchdog, w.max_step,
                                *w.robot, backend, *w.sample, *w.envelope, w.client_nonce, w.server_nonce), key)


def encode_command(session: int, seq: int, stamp: float, k: int, h: float, f1: float, f2: float,
                   key: Optional[bytes] = None) -> bytes:
    return _frame(MsgType.COMMAND, 0, session, seq, stamp, _COMMAND.pack(k, h, f1, f2), key)


def encode_sample(session: int, seq: int, stamp: float, flags: int, s: Sample, key: Optional[bytes] = None) -> bytes:
    return _frame(MsgType.SAMPLE, flags, session, seq, stamp,
                  _SAMPLE.pack(s.k, s.t, s.l1, s.l2, s.l1_dot, s.l2_dot, s.x, s.y, s.f1, s.f2,
                               *(min(int(c), 0xFFFFFFFF) for c in s.counters), *s.stop), key)


def encode_error(session: int, seq: int, stamp: float, flags: int, code: int, text: str,
                 key: Optional[bytes] = None) -> bytes:
    raw = text.encode("utf-8")[:MAX_TEXT]
    return _frame(MsgType.ERROR, flags, session, seq, stamp, _ERROR.pack(code, len(raw)) + raw, key)


def encode_bye(session: int, seq: int, stamp: float, flags: int = 0, key: Optional[bytes] = None) -> bytes:
    return _frame(MsgType.BYE, flags, session, seq, stamp, b"", key)


def encode_challenge(session: int, seq: int, stamp: float, client_nonce: bytes, server_nonce: bytes,
                     key: Optional[bytes] = None) -> bytes:
    return _frame(MsgType.CHALLENGE, 0, session, seq, stamp, _CHALLENGE.pack(client_nonce, server_nonce), key)


def encode_confirm(session: int, seq: int, stamp: float, server_nonce: bytes, key: Optional[bytes] = None) -> bytes:
    return _frame(MsgType.CONFIRM, 0, session, seq, stamp, _CONFIRM.pack(server_nonce), key)


def encode_legacy_error(seq: int, code: int, text: str, version: int = 1, key: Optional[bytes] = None) -> bytes:
    """An ERROR in an older version's layout, which a client of that version decodes.

    Version 1: header without the auth byte, CRC-32. Version 2: this version's header layout
    with version byte 2, tagged with ``key`` (a version-2 client with a key expects a tag)."""
    raw = text.encode("utf-8")[:MAX_TEXT]
    if version == 2:
        return _frame(MsgType.ERROR, 0, 0, seq, 0.0, _ERROR.pack(code, len(raw)) + raw, key, version=2)
    data = _HEADER_V1.pack(MAGIC, 1, MsgType.ERROR, 0, 0, seq & 0xFFFFFFFF, 0.0) + _ERROR.pack(code, len(raw)) + raw
    return data + CRC.pack(zlib.crc32(data) & 0xFFFFFFFF)


# --------------------------------------------------------------------------------------------
# decoding

def peek(data: bytes) -> Header:
    """The header of a datagram, checked for size, magic, version and trailer kind only."""
    n = len(data)
    if n > MAX_DATAGRAM:
        raise ProtocolError(f"datagram of {n} bytes exceeds {MAX_DATAGRAM}")
    if n < _HEADER_V1.size:
        raise ProtocolError(f"datagram of {n} bytes is shorter than a header ({HEADER.size})")
    magic, version, mtype, flags, session, seq, stamp = _HEADER_V1.unpack_from(data)
    if magic != MAGIC:
        raise ProtocolError(f"bad magic {magic!r} (expected {MAGIC!r})")
    if version != VERSION:
        raise VersionError(f"protocol version {version} not supported (this side speaks {VERSION})",
                           Header(mtype, flags, session, seq, stamp), version)
    if n < HEADER.size + CRC.size:
        raise ProtocolError(f"datagram of {n} bytes is shorter than header + crc ({HEADER.size + CRC.size})")
    kind = HEADER.unpack_from(data)[7]
    if kind not in TRAILER_SIZE:
        raise ProtocolError(f"unknown authentication kind {kind}")
    if n < HEADER.size + TRAILER_SIZE[kind]:
        raise ProtocolError(f"datagram of {n} bytes is shorter than header + trailer")
    return Header(mtype, flags, session, seq, stamp, kind)


def _check_trailer(data: bytes, head: Header, key: Optional[bytes]) -> bytes:
    """The body between header and trailer, once the trailer checks out under ``key``."""
    if head.auth == AUTH_HMAC:
        if key is None:
            raise AuthError("datagram is authenticated (HMAC) but this side has no key", head, AUTH_HMAC)
        if not auth.verify(key, data[:-auth.TAG_SIZE], data[-auth.TAG_SIZE:]):
            raise AuthError("authentication tag mismatch (another key, or altered)", head, AUTH_HMAC)
        return data[HEADER.size:-auth.TAG_SIZE]
    (crc,) = CRC.unpack_from(data, len(data) - CRC.size)
    if zlib.crc32(data[:-CRC.size]) & 0xFFFFFFFF != crc:
        raise ProtocolError("crc mismatch", head)
    if key is not None:
        raise AuthError("datagram is not authenticated but this side requires a key", head, AUTH_NONE)
    return data[HEADER.size:-CRC.size]


def decode(data: bytes, key: Optional[bytes] = None) -> tuple[Header, Payload]:
    """Parse one datagram, checking its trailer with ``key`` (None: CRC-32 only).

    :class:`ProtocolError` naming the defect otherwise (:class:`AuthError` for an
    authentication failure, :class:`VersionError` for another protocol version)."""
    head = peek(data)
    body = _check_trailer(data, head, key)
    return head, _payload(head, body)


def _payload(head: Header, body: bytes) -> Payload:
    mtype = head.type
    if mtype == MsgType.ERROR:
        if len(body) < _ERROR.size:
            raise ProtocolError("ERROR datagram without code", head)
        code, length = _ERROR.unpack_from(body)
        if len(body) != _ERROR.size + length:
            raise ProtocolError("ERROR datagram text length mismatch", head)
        return Error(code, body[_ERROR.size:].decode("utf-8", "replace"))
    size = _PAYLOAD_SIZE.get(mtype)
    if size is None:
        raise ProtocolError(f"unknown message type {mtype}", head)
    if len(body) != size:
        raise ProtocolError(f"message type {mtype} needs a {size}-byte payload, got {len(body)}", head)
    if mtype == MsgType.COMMAND:
        return Command(*_COMMAND.unpack(body))
    if mtype == MsgType.SAMPLE:
        v = _SAMPLE.unpack(body)
        return Sample(v[0], *v[1:10], tuple(v[10:18]), tuple(v[18:22]))
    if mtype == MsgType.HELLO:
        mode, opts, step, watchdog, nonce = _HELLO.unpack(body)
        if mode not in MODE_NAMES:
            raise ProtocolError(f"HELLO with unknown timing mode {mode}", head)
        return Hello(mode, bool(opts & OPT_RESET), step, watchdog, nonce)
    if mtype == MsgType.CHALLENGE:
        return Challenge(*_CHALLENGE.unpack(body))
    if mtype == MsgType.CONFIRM:
        return Confirm(*_CONFIRM.unpack(body))
    if mtype == MsgType.WELCOME:
        v = _WELCOME.unpack(body)
        return Welcome(v[0], bool(v[1]), v[2], v[3], v[4], tuple(v[5:15]),
                       v[15].rstrip(b"\0").decode("utf-8", "replace"), tuple(v[16:23]), tuple(v[23:27]),
                       v[27], v[28])
    return Bye()


def describe_stop(stop: tuple) -> str:
    """A sentence naming a latched stop's limit, e.g. 'stroke limit: l1 = 1.0912 m crossed 1.09 m'."""
    code, axis, value, limit = stop
    if code == Stop.STROKE:
        return f"stroke limit: l{axis} = {value:.6g} m crossed the soft stroke limit {limit:g} m"
    if code == Stop.SPEED:
        return f"speed limit: |l{axis}_dot| = {abs(value):.6g} m/s exceeded {limit:g} m/s"
    return f"stop code {code}"


def step_notes(mode: int, step: float, sample_rate: float, watchdog: float) -> list[str]:
    """Why a communication step ``step`` [s] suits a session badly (empty: it suits it).

    In real time the robot runs on the wall clock, so a step shorter than the data-acquisition
    period ``1 / sample_rate`` [s] gets the same sample in several replies, and a paced master
    whose step is not shorter than half the ``watchdog`` [s] (the client's retry budget) trips
    the watchdog with one lost datagram. Lock-step commands come as fast as the master
    computes, so no step is too long or too short there."""
    if mode != REALTIME:
        return []
    notes = []
    if sample_rate > 0.0 and step < 1.0 / sample_rate * (1.0 - 1e-9):
        notes.append(f"communication step {step:g} s is shorter than the backend's data-acquisition period "
                     f"{1.0 / sample_rate:g} s: several replies carry the same sample")
    if step >= 0.5 * watchdog:
        notes.append(f"communication step {step:g} s is not shorter than half the watchdog time {watchdog:g} s: "
                     f"a paced run trips the watchdog as soon as one datagram is lost")
    return notes


def mode_code(name: Optional[str]) -> int:
    """Timing mode code of ``'lockstep'`` / ``'realtime'``; ProtocolError otherwise."""
    key = (name or "").strip().lower().replace("-", "").replace("_", "")
    if key not in MODES:
        raise ProtocolError(f"timing mode {name!r} is not one of {', '.join(MODES)}")
    return MODES[key]
