"""The robot I/O server's handshakes: HELLO, CHALLENGE, CONFIRM (:class:`Handshakes`).

A HELLO gets a CHALLENGE (a fresh random session id and server nonce) and leaves a *pending*
handshake (:class:`Pending`) that holds nothing: not the robot, not the forces. Only the CONFIRM
that answers it (echoing the server nonce; with a key, tagged with the session key that only the
key's holder can derive from both nonces) opens the session, with the sender's address as its
peer; so a recorded HELLO replayed, even to a restarted server, never holds the robot. With a key,
a HELLO nonce seen before is *replayed*. A pending handshake is forgotten after its watchdog time,
and the oldest one first when :data:`PENDING_MAX` are held.

A HELLO that fails authentication, or speaks an older protocol version, gets an answer at most
once per :data:`ANSWER_PERIOD`, so that a wrong key or version is reported, not a time-out.

Which HELLO is refused (busy, unsupported, a bad request) and what opening a session does to the
driver are the server's (:mod:`.server`); this module only keeps the handshakes' state.
"""
from __future__ import annotations

import math
import random
from collections import deque
from dataclasses import dataclass
from typing import Callable, Optional

from . import auth
from . import protocol as P

ANSWER_PERIOD = 0.01        # [s] at most one answer per this time to a HELLO that fails authentication
NONCE_MEMORY = 4096         # HELLO nonces remembered against replays (per process: a restart forgets them)
PENDING_MAX = 32            # pending handshakes kept (the oldest is forgotten first)


@dataclass
class Pending:
    """A handshake between CHALLENGE and CONFIRM: it holds nothing, and is forgotten after ``watchdog`` [s]."""

    id: int
    peer: tuple
    hello: P.Hello
    hello_seq: int
    watchdog: float                     # granted [s]
    server_nonce: bytes
    key: Optional[bytes]                # the session key (None: unauthenticated link)
    challenge: bytes
    created: float                      # server clock [s]


class Handshakes:
    """The pending handshakes of one server, the HELLO nonces it has seen and its answers to failed HELLOs.

    key : the server's pre-shared key (None: unauthenticated links);
    clock : the server's clock [s]; robot_time : the robot's time [s] (the stamp of an answer).
    """

    def __init__(self, key: Optional[bytes], clock: Callable[[], float], robot_time: Callable[[], float]) -> None:
        self.key, self.clock, self.robot_time = key, clock, robot_time
        self.sid_rng = random.Random()
        self._nonces: deque = deque(maxlen=NONCE_MEMORY)
        self._pending: dict[int, Pending] = {}
        self._answer_at = -math.inf

    def get(self, sid: int) -> Optional[Pending]:
        """The pending handshake of session id ``sid`` (None: there is none)."""
        return self._pending.get(sid)

    def retransmitted(self, hello: P.Hello, addr) -> Optional[Pending]:
        """The pending handshake this HELLO from ``addr`` repeats (its CHALLENGE was lost or is late), or None."""
        for p in self._pending.values():
            if p.peer == addr and p.hello.nonce == hello.nonce:
                return p
        return None

    def replayed(self, hello: P.Hello) -> bool:
        """With a key: True if this HELLO's nonce was seen before."""
        return self.key is not None and hello.nonce in self._nonces

    def challenge(self, head: P.Header, hello: P.Hello, addr, watchdog: float, session_id: Optional[int]) -> bytes:
        """Remember a pending handshake for an accepted HELLO (``watchdog`` [s] granted); its CHALLENGE datagram.

        session_id : the current session's id (None: none), never drawn again.
        """
        sid = self.sid_rng.randrange(1, 2 ** 32)
        while sid in self._pending or sid == session_id:
            sid = self.sid_rng.randrange(1, 2 ** 32)
        server_nonce = auth.new_nonce()
        key = None
        if self.key is not None:
            key = auth.session_key(self.key, hello.nonce, server_nonce, sid)
            self._nonces.append(hello.nonce)
        challenge = P.encode_challenge(sid, head.seq, self.robot_time(), hello.nonce, server_nonce, self.key)
        while len(self._pending) >= PENDING_MAX:
            del self._pending[next(iter(self._pending))]
        self._pending[sid] = Pending(sid, addr, hello, head.seq, watchdog, server_nonce, key, challenge, self.clock())
        return challenge

    def confirm(self, p: Pending, data: bytes, addr) -> tuple[str, Optional[P.Header]]:
        """The verdict on a datagram for the pending handshake ``p``, and the header of the CONFIRM that opens it.

        Only its CONFIRM, from its peer, is 'accepted' (with its header; the handshake is then
        forgotten); any other verdict comes with None.
        """
        try:
            head, msg = P.decode(data, p.key)
        except P.AuthError:
            return "unauthenticated", None
        except P.ProtocolError:
            return "malformed", None
        if head.type != P.MsgType.CONFIRM:
            return ("malformed" if head.type not in (P.MsgType.COMMAND, P.MsgType.BYE) else "foreign"), None
        if addr != p.peer or msg.server_nonce != p.server_nonce:
            return "foreign", None              # a blind guess at the handshake (without a key)
        if p.key is not None and head.seq <= p.hello_seq:
            return "replayed", None
        del self._pending[p.id]
        return "accepted", head

    def expire(self, now: float) -> None:
        """Forget the pending handshakes older than their watchdog time at ``now`` [s] (server clock)."""
        for sid in [p.id for p in self._pending.values() if now - p.created > p.watchdog]:
            del self._pending[sid]

    def _answer_allowed(self) -> bool:
        now = self.clock()
        if now < self._answer_at:
            return False
        self._answer_at = now + ANSWER_PERIOD
        return True

    def auth_answer(self, exc: P.AuthError) -> Optional[bytes]:
        """The ERROR ``auth_failed`` for a HELLO that fails authentication (None: one was sent too recently)."""
        if not self._answer_allowed():
            return None
        if self.key is None:
            text = "robot server has no key (started without --key-file): it cannot authenticate this HELLO"
        elif exc.carried == P.AUTH_NONE:
            text = "robot server requires authentication: give the client the server's key (key_file)"
        else:
            text = "HELLO does not authenticate with the robot server's key (the keys differ)"
        return P.encode_error(0, exc.header.seq, self.robot_time(), 0, P.ErrorCode.AUTH_FAILED, text, self.key)

    def version_answer(self, exc: P.VersionError, data: bytes) -> Optional[bytes]:
        """The ERROR ``unsupported`` for a HELLO of an older version, in its own layout (None: no answer)."""
        if exc.header.type != P.MsgType.HELLO or exc.version >= P.VERSION or not self._answer_allowed():
            return None
        # version 2 has this version's header layout: answer in the trailer kind of the HELLO (a
        # version-2 client with a key expects a tag of the key, one without a CRC)
        tagged = exc.version == 2 and len(data) > P.HEADER.size and data[P.HEADER.size - 4] == P.AUTH_HMAC
        return P.encode_legacy_error(exc.header.seq, P.ErrorCode.UNSUPPORTED,
                                     f"robot server speaks protocol version {P.VERSION}, this client version "
                                     f"{exc.version}: use the same ckc-fmu version on both sides",
                                     version=exc.version, key=self.key if tagged else None)
