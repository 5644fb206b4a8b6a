"""The FMU side of the robot link: handshake, request/response by sequence number, retries.

Retry policy (documented in ``docs/protocol.md``; the FMU's ``timeout`` and ``retries``
parameters set it):

* every request (HELLO, COMMAND) is sent with a fresh sequence number and waits up to
  ``timeout`` seconds for the reply that echoes it;
* if none comes, the *same* request is sent again (new seq, same content) up to
  ``retries`` more times. COMMANDs are idempotent by step index k: the server answers a
  repeat of the last step from its cache (lock-step) and never advances twice;
* replies that answer an older seq (late duplicates), that come from another session or
  that fail to decode are dropped and counted here; the wait goes on;
* after ``retries + 1`` unanswered attempts the client raises :class:`LinkTimeout`
  naming the address, the request and the total time waited (bounded by
  ``(retries + 1) * timeout``). A refused datagram (ICMP port unreachable: nothing listens)
  raises :class:`LinkRefused` at once. An ERROR reply, or a SAMPLE flagged WATCHDOG or FAULT,
  raises :class:`ServerFault`. Nothing is ever made up: every value returned came from
  the server in a reply to this very request.

Imports only the standard library and :mod:`.protocol` (vendored into the FMU).
"""
from __future__ import annotations

import math
import socket
import time
from typing import Callable, Optional

from . import protocol as P


class LinkError(RuntimeError):
    """The robot link failed; the message names the server address."""


class LinkTimeout(LinkError):
    """No valid reply within the retry policy."""


class LinkRefused(LinkError):
    """Nothing listens at the server address (ICMP port unreachable)."""


class ServerFault(LinkError):
    """The server answered with an error, a fault, or a watchdog trip."""

    def __init__(self, message: str, code: int = 0) -> None:
        super().__init__(message)
        self.code = code


class RobotClient:
    """A client of one robot I/O server session.

    host : str; port : int; timeout : float [s] per attempt; retries : int (extra attempts);
    mode : 'lockstep' | 'realtime'; step : float [s] (nominal communication step, sent in the
    HELLO); watchdog : float [s] (0 = the server's default); reset : ask an emulator to reset.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 0, timeout: float = 1.0, retries: int = 3,
                 mode: str = "lockstep", step: float = 1e-3, watchdog: float = 0.0, reset: bool = True,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if not (isinstance(port, int) and 0 < port < 65536):
            raise ValueError(f"robot server port must be an integer in 1..65535, got {port!r}")
        if not (timeout > 0.0 and math.isfinite(timeout)):
            raise ValueError(f"time-out must be a positive time in s, got {timeout!r}")
        if not (isinstance(retries, int) and retries >= 0):
            raise ValueError(f"retries must be a non-negative integer, got {retries!r}")
        if not (step > 0.0 and math.isfinite(step)):
            raise ValueError(f"step must be a positive time in s, got {step!r}")
        if not (watchdog >= 0.0 and math.isfinite(watchdog)):
            raise ValueError(f"watchdog must be a non-negative time in s, got {watchdog!r}")
        self.host, self.port = str(host), int(port)
        self.timeout, self.retries = float(timeout), int(retries)
        self.mode = P.mode_code(mode)
        self.step, self.watchdog, self.reset = float(step), float(watchdog), bool(reset)
        self.clock = clock
        self.session = 0
        self.welcome: Optional[P.Welcome] = None
        self.last: Optional[P.Sample] = None
        self._seq = 0
        self.sock: Optional[socket.socket] = None
        # link statistics
        self.requests = 0
        self.retransmissions = 0
        self.timeouts = 0
        self.stale_replies = 0
        self.malformed_replies = 0
        self.rtt_last = math.nan
        self.rtt_max = 0.0
        self.rtt_sum = 0.0

    @property
    def address(self) -> str:
        return f"{self.host}:{self.port}"

    def stats(self) -> dict:
        return {"requests": self.requests, "retransmissions": self.retransmissions, "timeouts": self.timeouts,
                "stale_replies": self.stale_replies, "malformed_replies": self.malformed_replies,
                "rtt_max_s": self.rtt_max, "rtt_mean_s": self.rtt_sum / self.requests if self.requests else 0.0}

    # -- session ----------------------------------------------------------------------------
    def connect(self) -> P.Welcome:
        """Open the socket and run the handshake; returns the server's WELCOME."""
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
        head, msg = self._request("HELLO", lambda seq: P.encode_hello(seq, self.clock(), self.mode, self.step,
                                                                      self.watchdog, self.reset),
                                  expect=P.MsgType.WELCOME, any_session=True)
        self.session = head.session
        self.welcome = msg
        return msg

    def exchange(self, k: int, h: float, f1: float, f2: float) -> P.Sample:
        """Send the forces f1, f2 [N] for step k of size h [s]; return the server's sample."""
        if self.sock is None or self.welcome is None:
            raise LinkError(f"robot server {self.address}: no session (connect first)")
        sid = self.session
        head, msg = self._request(f"COMMAND for step {k}",
                                  lambda seq: P.encode_command(sid, seq, self.clock(), k, h, f1, f2),
                                  expect=P.MsgType.SAMPLE, k=k)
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
                self.sock.send(P.encode_bye(self.session, self._seq, self.clock()))
            except OSError:
                pass
        self.sock.close()
        self.sock = None
        self.session = 0

    def __enter__(self) -> "RobotClient":
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- the request/response loop ------------------------------------------------------------
    def _request(self, what: str, make: Callable[[int], bytes], expect: int, any_session: bool = False,
                 k: Optional[int] = None):
        sock = self.sock
        seqs = set()
        t_first = self.clock()
        for attempt in range(self.retries + 1):
            self._seq = (self._seq + 1) & 0xFFFFFFFF or 1
            seq = self._seq
            seqs.add(seq)
            if attempt:
                self.retransmissions += 1
            t_sent = self.clock()
            try:
                sock.send(make(seq))
            except ConnectionRefusedError:
                raise self._refused(what) from None
            except OSError as exc:
                raise LinkError(f"robot server {self.address}: cannot send {what}: {exc}") from None
            deadline = t_sent + self.timeout
            while True:
                left = deadline - self.clock()
                if left <= 0.0:
                    break
                sock.settimeout(left)
                try:
                    data = sock.recv(P.MAX_DATAGRAM + 1)
                except socket.timeout:
                    break
                except ConnectionRefusedError:
                    raise self._refused(what) from None
                except OSError as exc:
                    raise LinkError(f"robot server {self.address}: receive failed during {what}: {exc}") from None
                try:
                    head, msg = P.decode(data)
                except P.ProtocolError:
                    self.malformed_replies += 1
                    continue
                if head.seq not in seqs or not (any_session or head.session == self.session):
                    self.stale_replies += 1
                    continue
                if head.type == P.MsgType.ERROR:
                    name = P.ERROR_NAMES.get(msg.code, str(msg.code))
                    raise ServerFault(f"robot server {self.address} refused {what} ({name}): {msg.text}", msg.code)
                if head.type != expect or (k is not None and msg.k != k):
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
        raise LinkTimeout(f"no reply from robot server at {self.address} to {what}: {self.retries + 1} attempt(s) "
                          f"of {self.timeout:g} s each went unanswered ({waited:.3g} s)")

    def _refused(self, what: str) -> LinkError:
        return LinkRefused(f"no robot server at {self.address}: {what} was refused (nothing listens on that "
                           f"UDP port; is 'ckc-fmu robot-server' running?)")
