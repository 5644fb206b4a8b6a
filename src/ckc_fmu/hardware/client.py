"""The FMU side of the robot link: handshake, request/response by sequence number, retries.

Retry policy (documented in ``docs/protocol.md``; the FMU's ``timeout`` and ``retries``
parameters set it):

* every request (HELLO, CONFIRM, COMMAND) is sent with a fresh sequence number and waits up
  to ``timeout`` seconds (default :data:`DEFAULT_TIMEOUT`) for the reply that echoes it;
* the **rule**: a request's attempts fit in half the watchdog time, ``(retries + 1) *
  timeout <= watchdog / 2``, so that a lost datagram is retransmitted, and a dead link
  reported as "no reply", well before the server's watchdog trips. ``retries = -1`` (the
  default) derives the count from it (:func:`auto_retries`): for the handshake from the
  watchdog asked (the protocol default 1 s if none, at most that), for COMMANDs from the
  watchdog the WELCOME grants. Explicit settings that break the rule are kept and noted
  (:attr:`RobotClient.notes`), and so is a granted watchdog shorter than the one asked;
* if none comes, the *same* request is sent again (new seq, same content) up to
  ``retries`` more times. COMMANDs are idempotent by step index k: the server answers a
  repeat of the last step from its cache (lock-step) and never advances twice;
* replies that answer an older seq (late duplicates), that come from another session or
  that fail to decode are dropped and counted here; the wait goes on;
* after ``retries + 1`` unanswered attempts the client raises :class:`LinkTimeout`
  naming the address, the request and the total time waited (bounded by
  ``(retries + 1) * timeout``). A refused datagram (ICMP port unreachable: nothing listens)
  raises :class:`LinkRefused` at once. An ERROR reply, or a SAMPLE flagged WATCHDOG, FAULT or
  STOPPED, raises :class:`ServerFault`. Nothing is ever made up: every value returned came
  from the server in a reply to this very request.
* with a ``key``, every datagram is tagged (:mod:`.auth`) and replies that do not verify
  are dropped and counted (``unauthenticated_replies``), except during the handshake: a
  reply to the HELLO that does not authenticate (another key, or a server without one, or a
  client without a key against a keyed server) raises :class:`AuthenticationFailed` at once,
  and a reply of another protocol version raises :class:`LinkError` naming both versions.
* ``spin`` [s] > 0: before each blocking wait the reply is polled for, busily, up to that
  long (a bounded spin budget that saves a scheduler wake-up per round trip).

Imports only the standard library, :mod:`.protocol` and :mod:`.auth` (vendored into the FMU).
"""
from __future__ import annotations

import math
import socket
import time
from typing import Callable, Optional

from . import auth
from . import protocol as P


DEFAULT_TIMEOUT = 0.02     #: [s] per attempt: 20 periods at 1 kHz, ~100 loopback round trips, 1/50 of the watchdog


def auto_retries(watchdog: float, timeout: float) -> int:
    """The largest retry count whose attempts fit in half the watchdog: (retries + 1) * timeout <= watchdog / 2.

    watchdog, timeout [s]; 0 if even one attempt does not fit (then the rule cannot hold)."""
    return max(0, int(math.floor(watchdog / (2.0 * timeout) + 1e-9)) - 1)


class LinkError(RuntimeError):
    """The robot link failed; the message names the server address."""


class LinkTimeout(LinkError):
    """No valid reply within the retry policy."""


class LinkRefused(LinkError):
    """Nothing listens at the server address (ICMP port unreachable)."""


class AuthenticationFailed(LinkError):
    """The handshake failed authentication (the message says which side lacks or differs in the key)."""


class ServerFault(LinkError):
    """The server answered with an error, a fault, or a watchdog trip."""

    def __init__(self, message: str, code: int = 0) -> None:
        super().__init__(message)
        self.code = code


class RobotClient:
    """A client of one robot I/O server session.

    host : str; port : int; timeout : float [s] per attempt; retries : int (extra attempts; -1:
    derived from the watchdog, :func:`auto_retries`);
    mode : 'lockstep' | 'realtime'; step : float [s] (nominal communication step, sent in the
    HELLO); watchdog : float [s] (0 = the server's default); reset : ask an emulator to reset;
    key : the pre-shared key (bytes, see :func:`~.auth.load_key`) or None; key_name : how to
    name it in messages (its file); spin : busy-poll budget per wait [s] (0: block at once).
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 0, timeout: float = DEFAULT_TIMEOUT, retries: int = -1,
                 mode: str = "lockstep", step: float = 1e-3, watchdog: float = 0.0, reset: bool = True,
                 clock: Callable[[], float] = time.monotonic, key: Optional[bytes] = None, key_name: str = "",
                 spin: float = 0.0) -> None:
        if not (isinstance(port, int) and 0 < port < 65536):
            raise ValueError(f"robot server port must be an integer in 1..65535, got {port!r}")
        if not (timeout > 0.0 and math.isfinite(timeout)):
            raise ValueError(f"time-out must be a positive time in s, got {timeout!r}")
        if not (isinstance(retries, int) and retries >= -1):
            raise ValueError(f"retries must be a non-negative integer (or -1: derived from the watchdog), "
                             f"got {retries!r}")
        if not (step > 0.0 and math.isfinite(step)):
            raise ValueError(f"step must be a positive time in s, got {step!r}")
        if not (watchdog >= 0.0 and math.isfinite(watchdog)):
            raise ValueError(f"watchdog must be a non-negative time in s, got {watchdog!r}")
        if not (0.0 <= spin < timeout):
            raise ValueError(f"spin budget must be a time in s in [0, timeout), got {spin!r}")
        self.host, self.port = str(host), int(port)
        self.timeout, self.retries = float(timeout), int(retries)
        self.mode = P.mode_code(mode)
        self.step, self.watchdog, self.reset = float(step), float(watchdog), bool(reset)
        self.clock = clock
        self.key, self.key_name, self.spin = key, key_name or "the key", float(spin)
        self.session = 0
        self.session_key: Optional[bytes] = None
        self.welcome: Optional[P.Welcome] = None
        self.attempts = self._attempts(min(self.watchdog or P.DEFAULT_WATCHDOG, P.DEFAULT_WATCHDOG))
        self.notes: list[str] = []          # warnings of the handshake (granted watchdog, retry rule)
        self.last: Optional[P.Sample] = None
        self._seq = 0
        self.sock: Optional[socket.socket] = None
        # link statistics
        self.requests = 0
        self.retransmissions = 0
        self.timeouts = 0
        self.stale_replies = 0
        self.malformed_replies = 0
        self.unauthenticated_replies = 0
        self.rtt_last = math.nan
        self.rtt_max = 0.0
        self.rtt_sum = 0.0

    @property
    def address(self) -> str:
        return f"{self.host}:{self.port}"

    def stats(self) -> dict:
        return {"requests": self.requests, "retransmissions": self.retransmissions, "timeouts": self.timeouts,
                "stale_replies": self.stale_replies, "malformed_replies": self.malformed_replies,
                "unauthenticated_replies": self.unauthenticated_replies,
                "rtt_max_s": self.rtt_max, "rtt_mean_s": self.rtt_sum / self.requests if self.requests else 0.0}

    # -- session ----------------------------------------------------------------------------
    def _attempts(self, watchdog: float) -> int:
        """Attempts per request under ``watchdog`` [s]: retries + 1, the retries given or derived."""
        return (self.retries if self.retries >= 0 else auto_retries(watchdog, self.timeout)) + 1

    def connect(self) -> P.Welcome:
        """Open the socket and run the handshake (HELLO, CHALLENGE, CONFIRM, WELCOME); returns the WELCOME."""
        self.close()
        try:
            infos = socket.getaddrinfo(self.host, self.port, socket.AF_INET, socket.SOCK_DGRAM)
        except socket.gaierror as exc:
            raise LinkError(f"robot server address {self.address}: cannot resolve host ({exc})") from None
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.connect(infos[0][4])
        except OSError as exc:
            sock.close()
            raise LinkError(f"robot server address {self.address}: {exc}") from None
        self.sock = sock
        self.notes = []
        self.attempts = self._attempts(min(self.watchdog or P.DEFAULT_WATCHDOG, P.DEFAULT_WATCHDOG))
        nonce = auth.new_nonce()
        head, ch = self._request("HELLO", lambda seq: P.encode_hello(seq, self.clock(), self.mode, self.step,
                                                                     self.watchdog, self.reset, nonce, self.key),
                                 expect=P.MsgType.CHALLENGE, any_session=True, key=self.key, handshake=True,
                                 accept=lambda msg: msg.client_nonce == nonce)
        sid = head.session
        skey = auth.session_key(self.key, nonce, ch.server_nonce, sid) if self.key is not None else None
        self.session, self.session_key = sid, skey
        head, msg = self._request("CONFIRM", lambda seq: P.encode_confirm(sid, seq, self.clock(), ch.server_nonce,
                                                                          skey),
                                  expect=P.MsgType.WELCOME, key=skey,
                                  accept=lambda msg: msg.client_nonce == nonce and msg.server_nonce == ch.server_nonce)
        self.welcome = msg
        self.attempts = self._attempts(msg.watchdog)
        if self.watchdog > 0.0 and msg.watchdog < self.watchdog:
            self.notes.append(f"robot server {self.address} granted a watchdog of {msg.watchdog:g} s, less than the "
                              f"{self.watchdog:g} s asked (the server's --watchdog is a cap)")
        budget = self.attempts * self.timeout
        if budget > msg.watchdog / 2.0:
            self.notes.append(f"retry policy: {self.attempts} attempt(s) of {self.timeout:g} s ({budget:g} s) exceed "
                              f"half the watchdog of {msg.watchdog:g} s: a burst of lost datagrams trips the "
                              f"watchdog before the client gives up (rule: (retries + 1) x timeout <= watchdog / 2; "
                              f"retries = -1 derives it)")
        return msg

    def exchange(self, k: int, h: float, f1: float, f2: float) -> P.Sample:
        """Send the forces f1, f2 [N] for step k of size h [s]; return the server's sample."""
        if self.sock is None or self.welcome is None:
            raise LinkError(f"robot server {self.address}: no session (connect first)")
        sid, key = self.session, self.session_key
        head, msg = self._request(f"COMMAND for step {k}",
                                  lambda seq: P.encode_command(sid, seq, self.clock(), k, h, f1, f2, key),
                                  expect=P.MsgType.SAMPLE, key=key, accept=lambda msg: msg.k == k)
        if head.flags & P.Flag.STOPPED:
            raise ServerFault(f"robot server {self.address}: safety stop, {P.describe_stop(msg.stop)}; the robot's "
                              f"forces were set to zero (reply to step {k} at robot time {msg.t:.6g} s; a new "
                              f"session re-arms)")
        if head.flags & P.Flag.WATCHDOG:
            raise ServerFault(f"robot server {self.address}: the watchdog tripped (no command for more than "
                              f"{self.welcome.watchdog:g} s); the robot's forces were set to zero "
                              f"(reply to step {k} at robot time {msg.t:.6g} s)")
        if head.flags & P.Flag.FAULT:
            raise ServerFault(f"robot server {self.address}: backend fault reported with step {k}")
        self.last = msg
        return msg

    def close(self) -> None:
        """Send BYE (best effort, no retry) and close the socket."""
        if self.sock is None:
            return
        if self.session:
            try:
                self._seq = (self._seq + 1) & 0xFFFFFFFF
                self.sock.send(P.encode_bye(self.session, self._seq, self.clock(), key=self.session_key))
            except OSError:
                pass
        self.sock.close()
        self.sock = None
        self.session = 0
        self.session_key = None

    def __enter__(self) -> "RobotClient":
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- the request/response loop ------------------------------------------------------------
    def _request(self, what: str, make: Callable[[int], bytes], expect: int, any_session: bool = False,
                 key: Optional[bytes] = None, handshake: bool = False,
                 accept: Callable[[P.Payload], bool] = lambda msg: True):
        """Send ``make(seq)`` until a reply of type ``expect`` that ``accept``s arrives (at most :attr:`attempts` times)."""
        seqs = set()
        t_first = self.clock()
        for attempt in range(self.attempts):
            self._seq = (self._seq + 1) & 0xFFFFFFFF or 1
            seq = self._seq
            seqs.add(seq)
            if attempt:
                self.retransmissions += 1
            t_sent = self.clock()
            try:
                self.sock.send(make(seq))
            except ConnectionRefusedError:
                raise self._refused(what) from None
            except OSError as exc:
                raise LinkError(f"robot server {self.address}: cannot send {what}: {exc}") from None
            deadline = t_sent + self.timeout
            while True:
                data = self._receive(what, deadline)
                if data is None:
                    break
                reply = self._screen(data, seqs, what, any_session, key, handshake)
                if reply is None:
                    continue
                head, msg = reply
                if head.type != expect or not accept(msg):
                    self.stale_replies += 1
                    continue
                rtt = self.clock() - t_sent
                self.requests += 1
                self.rtt_last = rtt
                self.rtt_sum += rtt
                self.rtt_max = max(self.rtt_max, rtt)
                return head, msg
            self.timeouts += 1
        waited = self.clock() - t_first
        hint = (f" (a robot server of an older protocol version drops version-{P.VERSION} datagrams without a word)"
                if handshake else "")
        raise LinkTimeout(f"no reply from robot server at {self.address} to {what}: {self.attempts} attempt(s) "
                          f"of {self.timeout:g} s each went unanswered ({waited:.3g} s){hint}")

    def _receive(self, what: str, deadline: float) -> Optional[bytes]:
        """The next datagram before ``deadline`` (spinning first, up to the spin budget), or None."""
        sock = self.sock
        if self.spin > 0.0:
            sock.setblocking(False)
            spin_end = min(deadline, self.clock() + self.spin)
            try:
                while self.clock() < spin_end:
                    data = self._recv_queued(sock, what)
                    if data is not None:
                        return data
            finally:
                sock.setblocking(True)
        left = deadline - self.clock()
        if left <= 0.0:
            # the deadline passed while this process did not run: take a reply already queued
            sock.setblocking(False)
            try:
                return self._recv_queued(sock, what)
            finally:
                sock.setblocking(True)
        sock.settimeout(left)
        try:
            return sock.recv(P.MAX_DATAGRAM + 1)
        except socket.timeout:
            return None
        except ConnectionRefusedError:
            raise self._refused(what) from None
        except OSError as exc:
            raise LinkError(f"robot server {self.address}: receive failed during {what}: {exc}") from None

    def _screen(self, data: bytes, seqs: set, what: str, any_session: bool, key: Optional[bytes],
                handshake: bool):
        """The decoded reply if it answers this request and authenticates; None (counted) otherwise."""
        try:
            head, msg = P.decode(data, key)
        except P.AuthError as exc:
            if handshake and exc.header.seq in seqs:
                raise self._auth_failed(exc) from None
            self.unauthenticated_replies += 1
            return None
        except P.VersionError as exc:
            if handshake and exc.header.seq in seqs:
                raise LinkError(f"robot server at {self.address} speaks protocol version {exc.version}, this client "
                                f"version {P.VERSION}: use the same ckc-fmu version on both sides") from None
            self.malformed_replies += 1
            return None
        except P.ProtocolError:
            self.malformed_replies += 1
            return None
        if head.seq not in seqs or not (any_session or head.session == self.session):
            self.stale_replies += 1
            return None
        if head.type == P.MsgType.ERROR:
            name = P.ERROR_NAMES.get(msg.code, str(msg.code))
            raise ServerFault(f"robot server {self.address} refused {what} ({name}): {msg.text}", msg.code)
        return head, msg

    def _auth_failed(self, exc: "P.AuthError") -> AuthenticationFailed:
        if self.key is None:
            why = "the server requires a key and this client has none (HardwarePlant parameter key_file)"
        elif exc.carried == P.AUTH_NONE:
            why = (f"the server has no key (started without --key-file) but this client has {self.key_name}; "
                   f"refusing an unauthenticated link")
        else:
            why = f"the server's reply does not verify with {self.key_name}: the keys differ"
        return AuthenticationFailed(f"authentication failed with robot server at {self.address}: {why}")

    def _recv_queued(self, sock, what: str) -> Optional[bytes]:
        """A datagram already queued on the non-blocking ``sock``, or None; LinkError as a receive fails."""
        try:
            return sock.recv(P.MAX_DATAGRAM + 1)
        except BlockingIOError:
            return None
        except ConnectionRefusedError:
            raise self._refused(what) from None
        except OSError as exc:
            raise LinkError(f"robot server {self.address}: receive failed during {what}: {exc}") from None

    def _refused(self, what: str) -> LinkError:
        return LinkRefused(f"no robot server at {self.address}: {what} was refused (nothing listens on that "
                           f"UDP port; is 'ckc-fmu robot-server' running?)")
