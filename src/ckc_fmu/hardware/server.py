"""The robot I/O server: one UDP socket, one session at a time, a driver behind it.

The server is a single-threaded loop (``select`` with a short time-out), so that the
watchdog, the real-time physics of an emulator and the network are handled in one
place without locks. Policies (``docs/protocol.md``):

* **Handshake** (:mod:`.handshake`: HELLO, CHALLENGE, CONFIRM; a pending handshake holds
  nothing). A session replaces a previous one if that one is closed, tripped, expired,
  faulted or from the same peer; otherwise the new peer gets ERROR ``busy``. A repeated
  HELLO (CONFIRM) gets the same CHALLENGE (WELCOME) again.
* **Acceptance.** Every datagram that fails to decode is *malformed*; a COMMAND or BYE
  from another address or with another session id is *foreign*; a COMMAND for a step
  older than the last one is *stale*; a repeat of the last step is a *duplicate* (lock-
  step: the cached reply is sent again, nothing advances). All are counted, none stops
  the server, and the counters travel in every SAMPLE.
* **Timing modes.** lock-step: a COMMAND for step k = last + 1 holds its forces and
  advances the physics by exactly its h, then replies with the sample at the step's end.
  real-time: the physics follows the wall clock; a COMMAND sets the forces at once and the
  reply carries the latest sample.
* **Watchdog** (:meth:`RobotServer.grant`: min(asked, the server's cap)). A session from which
  no accepted datagram has come for longer than its watchdog time, started or not, sets the
  forces to zero and latches the trip (before the first command: it *expires*): every
  following reply has the WATCHDOG flag, the forces stay zero and another peer may open a
  session. A pending handshake is forgotten after the watchdog time too.
* **Faults.** An exception from the driver (a fault) zeroes the forces, latches the fault
  and answers this and every later command of the session with ERROR ``fault``. The text of a
  :class:`~.driver.DriverFault` is meant for the peer and sent as it is; any other exception is
  a defect of the driver: the peer learns its type only, the log gets the traceback.
* **Communication step.** The HELLO's step is the client's nominal one (an FMU learns its
  real step only with its first doStep, after the handshake); every COMMAND carries its h,
  and the first one's is the session's step. Both are logged and checked against the
  backend's data-acquisition period and the watchdog (:func:`.protocol.step_notes`): a warning, never
  a refusal.
* **Refusals in the log.** Every refused datagram is counted, and logged at most once per
  reason and source address per ``refusal_period`` (:class:`.refusals.RefusalLog`). Stale
  datagrams (late copies from the session's own peer) are counted only.
* **Authentication** (with a key). Every datagram carries an HMAC tag (:mod:`.auth`); one
  that does not verify is *unauthenticated*, one whose seq is not above the last accepted
  one of its session is *replayed*, and so is a HELLO nonce seen before. Both are dropped
  and counted; only a HELLO that fails gets an answer (ERROR ``auth_failed``, at most one
  per 10 ms), so that a wrong key is reported, not a time-out. Without a key the server binds
  loopback addresses only.
* **Life cycle.** Constructing a :class:`RobotServer` (from a :class:`.config.ServerConfig`, checked
  when it is made) binds nothing and opens nothing; :meth:`RobotServer.open` binds the socket
  and opens the driver, :meth:`RobotServer.close` (also the end of a ``with`` block and of
  :meth:`RobotServer.serve`) tells the peer, zeroes the forces and releases both.
* **Safety envelope** (:mod:`.envelope`). Forces are saturated before the driver sees them;
  a measurement outside the soft stroke or above the speed limit latches a *stop*: forces
  zero, flag STOPPED and the cause in every later answer, until a new session.
* **Accounting.** Every datagram read is ``received`` and lands in exactly one of
  ``injected_drops, malformed, unauthenticated, replayed, foreign, stale, accepted``.
"""
from __future__ import annotations

import logging
import math
import random
import select
import socket
import time
from typing import Callable, Optional

from ..core.kinematics import forward
from . import protocol as P
from .config import ServerConfig
from .driver import DriverFault, Reading, RobotDriver
from .envelope import Envelope
from .handshake import Handshakes, Pending
from .refusals import RefusalLog
from .session import Session

log = logging.getLogger("ckc_fmu.hardware.server")

VERDICTS = ("injected_drops", "malformed", "unauthenticated", "replayed", "foreign", "stale", "accepted")
COUNTERS = P.COUNTER_FIELDS + ("received", "accepted", "commands", "sessions", "faults", "replies", "stops",
                               "saturated", "expired", "challenges")
#: the verdicts that refuse a datagram and are logged (stale ones, late copies from the peer, are not)
REFUSED = ("malformed", "unauthenticated", "replayed", "foreign")



class RobotServer:
    """Serve one :class:`~ckc_fmu.hardware.driver.RobotDriver` over UDP, as ``config`` says.

    Constructing binds nothing and opens nothing (a ValueError if the driver offers none of
    the configured timing modes); :meth:`open` binds the socket and opens the driver,
    :meth:`close` releases both, and a ``with`` block opens (if not yet open) and closes::

        with RobotServer(driver, ServerConfig(port=0)) as server:
            server.serve()

    clock : the server's clock [s] (watchdog, pending handshakes, answer and log rates).
    """

    def __init__(self, driver: RobotDriver, config: ServerConfig = ServerConfig(),
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.driver = driver
        self.config = config
        self.watchdog = float(config.watchdog)
        self.modes = tuple(P.mode_code(m) for m in config.modes)
        if P.LOCKSTEP in self.modes and not driver.lockstep:
            self.modes = tuple(m for m in self.modes if m != P.LOCKSTEP)
        if not self.modes:
            raise ValueError(f"backend {driver.name!r} offers none of the timing modes {config.modes}")
        self.drop_rate = float(config.drop_rate)
        self.rng = random.Random(config.seed)
        self.poll_period = float(config.poll)
        self.clock = clock
        self.key = config.key
        self.envelope = config.envelope or Envelope()
        self.refusals = RefusalLog(log, config.refusal_period, clock)
        self.counters = {name: 0 for name in COUNTERS}
        self.forces = (0.0, 0.0)            # the forces last written to the driver [N]
        self.session: Optional[Session] = None
        self.handshakes = Handshakes(self.key, clock, self._robot_time)
        self.sock: Optional[socket.socket] = None
        self._address: Optional[tuple] = None
        self._closed = False
        self._stop = False

    # -- lifecycle ------------------------------------------------------------------------
    def open(self) -> "RobotServer":
        """Bind the socket and open the driver (OSError: cannot bind; the driver's own errors); self."""
        if self.sock is not None or self._closed:
            raise RuntimeError("RobotServer.open(): the server is " + ("closed" if self._closed else "already open"))
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind((self.config.host, self.config.port))
            sock.setblocking(False)
            self.driver.open()
        except BaseException:
            sock.close()
            raise
        self.sock = sock
        self._address = sock.getsockname()
        return self

    def __enter__(self) -> "RobotServer":
        return self if self.sock is not None else self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def address(self) -> tuple:
        """(host, port) the socket is bound to (after :meth:`open`)."""
        if self._address is None:
            raise RuntimeError("RobotServer.address before open(): constructing a server binds nothing")
        return self._address

    def stop(self) -> None:
        """Ask :meth:`serve` to return (safe from a signal handler or another thread)."""
        self._stop = True

    def serve(self, duration: Optional[float] = None) -> None:
        """Run the loop until :meth:`stop` (or for ``duration`` [s]); then close."""
        if self.sock is None:
            raise RuntimeError("RobotServer.serve() before open()")
        end = None if duration is None else self.clock() + duration
        try:
            while not self._stop and (end is None or self.clock() < end):
                self.tick()
        finally:
            self.close()

    def tick(self) -> None:
        """One pass of the loop: wait briefly for datagrams, handle them, run the watchdog and the envelope."""
        s = self.session
        realtime = s is not None and s.live and s.mode == P.REALTIME
        wait = self.poll_period if realtime else 0.005
        try:
            ready, _, _ = select.select([self.sock], [], [], wait)
        except (InterruptedError, ValueError):
            return
        if ready:
            for _ in range(64):
                try:
                    data, addr = self.sock.recvfrom(P.MAX_DATAGRAM + 1)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:      # e.g. ICMP from a vanished peer
                    break
                self.handle(data, addr)
        self._watchdog()
        self.refusals.flush()
        s = self.session
        if s is not None and s.live and s.mode == P.REALTIME and s.started:
            try:
                self.driver.poll()
                self._guard(s, self.driver.read())
            except Exception as exc:  # a driver fault never kills the server
                self._fault(s, exc)

    def close(self) -> None:
        """Tell the peer, zero the forces, close the driver and the socket (once; a no-op before :meth:`open`)."""
        if self.sock is None or self._closed:
            return
        self._closed = True
        s = self.session
        if s is not None and not s.closed:
            self._send(P.encode_error(s.id, 0, self._robot_time(), s.flags, P.ErrorCode.SHUTDOWN,
                                      "robot server is shutting down", s.key), s.peer, inject=False)
        self._zero()
        self.refusals.close()
        try:
            self.driver.close()
        finally:
            self.sock.close()

    def stats(self) -> dict:
        out = dict(self.counters)
        out["address"] = f"{self.address[0]}:{self.address[1]}" if self._address else ""
        out["backend"] = self.driver.name
        out["authenticated"] = self.key is not None
        out["forces"] = list(self.forces)
        out["realtime_lag_s"] = float(self.driver.lag)      # physics given up by a driver that fell behind
        s = self.session
        out["stop"] = P.describe_stop(s.stop) if s is not None and s.stop else ""
        return out

    # -- datagrams ------------------------------------------------------------------------
    def handle(self, data: bytes, addr) -> None:
        """Account for one received datagram and act on it if it is acceptable."""
        self.counters["received"] += 1
        if self.drop_rate and self.rng.random() < self.drop_rate:
            self.counters["injected_drops"] += 1
            return
        verdict = self._accept(data, addr)
        self.counters[verdict] += 1
        if verdict in REFUSED:
            self.refusals.note(verdict, addr)

    def _accept(self, data: bytes, addr) -> str:
        """The verdict on one datagram (a :data:`VERDICTS` name), acting on it if 'accepted'."""
        try:
            head = P.peek(data)
        except P.VersionError as exc:
            answer = self.handshakes.version_answer(exc, data)
            if answer is not None:
                self._send(answer, addr)
            return "malformed"
        except P.ProtocolError as exc:
            log.debug("malformed datagram from %s: %s", addr, exc)
            return "malformed"
        if head.type == P.MsgType.HELLO:
            return self._hello_datagram(data, addr)
        s = self.session
        if s is None or s.closed or head.session != s.id:
            pending = self.handshakes.get(head.session)
            return "foreign" if pending is None else self._confirm_datagram(pending, data, addr)
        try:
            head, msg = P.decode(data, s.key)
        except P.AuthError:
            return "unauthenticated"
        except P.ProtocolError:
            return "malformed"
        if head.type not in (P.MsgType.COMMAND, P.MsgType.BYE, P.MsgType.CONFIRM):
            return "malformed"                  # server-to-client types sent to the server
        if addr != s.peer:
            return "foreign"
        if s.key is not None:
            if head.seq <= s.last_seq:
                return "replayed"
            s.last_seq = head.seq
        if head.type == P.MsgType.CONFIRM:      # a retransmission (its WELCOME was lost or is late)
            if s.started or not s.live or msg.server_nonce != s.server_nonce:
                return "stale"
            s.last_heard = self.clock()
            self.counters["duplicate"] += 1
            self._send(s.welcome, addr)
            return "accepted"
        if head.type == P.MsgType.BYE:
            s.closed = True
            self._zero()
            self._send(P.encode_bye(s.id, head.seq, self._robot_time(), s.flags, s.key), addr)
            return "accepted"
        if not s.fault and (msg.k < s.last_k or msg.k < 0):
            return "stale"
        self._command(s, head, msg, addr)
        return "accepted"

    def _hello_datagram(self, data: bytes, addr) -> str:
        try:
            head, hello = P.decode(data, self.key)
        except P.AuthError as exc:
            answer = self.handshakes.auth_answer(exc)
            if answer is not None:
                self._send(answer, addr)
            return "unauthenticated"
        except P.ProtocolError:
            return "malformed"
        return self._hello(head, hello, addr)

    def _refuse_hello(self, head: P.Header, addr, code: int, text: str) -> str:
        self.refusals.note(f"{P.ERROR_NAMES[code]} HELLO", addr)
        self._send(P.encode_error(0, head.seq, self._robot_time(), 0, code, text, self.key), addr)
        return "accepted"

    def grant(self, asked: float) -> float:
        """The watchdog time [s] granted to a HELLO that asks for ``asked`` (0: the default): min(asked, cap)."""
        return self.watchdog if asked <= 0.0 else min(float(asked), self.watchdog)

    def _hello(self, head: P.Header, hello: P.Hello, addr) -> str:
        p = self.handshakes.retransmitted(hello, addr)
        if p is not None:
            # a retransmitted HELLO (its CHALLENGE was lost or is late): the same CHALLENGE again,
            # so that whichever copy arrives names the one handshake
            self.counters["duplicate"] += 1
            self._send(p.challenge, addr)
            return "accepted"
        if self.handshakes.replayed(hello):
            return "replayed"
        s = self.session
        if s is not None and s.live and s.peer != addr:
            return self._refuse_hello(head, addr, P.ErrorCode.BUSY,
                                      f"robot server busy: a session with {s.peer[0]}:{s.peer[1]} is active")
        if hello.mode not in self.modes:
            return self._refuse_hello(head, addr, P.ErrorCode.UNSUPPORTED,
                                      f"timing mode {P.MODE_NAMES[hello.mode]} is not offered by backend "
                                      f"{self.driver.name} (offered: "
                                      f"{', '.join(P.MODE_NAMES[m] for m in self.modes)})")
        if not (hello.step > 0.0 and math.isfinite(hello.step)) or not (hello.watchdog >= 0.0
                                                                         and math.isfinite(hello.watchdog)):
            return self._refuse_hello(head, addr, P.ErrorCode.BAD_REQUEST,
                                      f"HELLO needs a positive step and a non-negative watchdog, "
                                      f"got step={hello.step!r} s, watchdog={hello.watchdog!r} s")
        self._challenge(head, hello, addr)
        return "accepted"

    def _challenge(self, head: P.Header, hello: P.Hello, addr) -> None:
        """Answer a HELLO with a CHALLENGE and remember the pending handshake (it holds nothing)."""
        challenge = self.handshakes.challenge(head, hello, addr, self.grant(hello.watchdog),
                                              None if self.session is None else self.session.id)
        self.counters["challenges"] += 1
        self._send(challenge, addr)

    def _confirm_datagram(self, p: Pending, data: bytes, addr) -> str:
        """The verdict on a datagram for a pending handshake: only its CONFIRM, from its peer, opens the session."""
        verdict, head = self.handshakes.confirm(p, data, addr)
        if head is None:
            return verdict
        s = self.session
        if s is not None and s.live and s.peer != addr:
            self.refusals.note("busy CONFIRM", addr)
            self._send(P.encode_error(p.id, head.seq, self._robot_time(), 0, P.ErrorCode.BUSY,
                                      f"robot server busy: a session with {s.peer[0]}:{s.peer[1]} is active",
                                      p.key), addr)
            return "accepted"
        self._open_session(p, head, addr)
        return "accepted"

    def _open_session(self, p: Pending, head: P.Header, addr) -> None:
        if self.session is not None and not self.session.closed:
            self._zero()
        hello, sid = p.hello, p.id
        s = Session(sid, addr, hello.mode, hello.step, p.watchdog, p.hello_seq, 0.0, nonce=hello.nonce,
                    key=p.key, last_seq=head.seq, server_nonce=p.server_nonce, last_heard=self.clock())
        self.session = s
        self.counters["sessions"] += 1
        try:
            if hello.reset:
                self.driver.reset()
            self._write(0.0, 0.0)
            self.driver.begin(hello.mode == P.REALTIME)
            sample = self._sample(-1, self.driver.read(), 0.0, 0.0)
        except Exception as exc:
            self._fault(s, exc)
            self._send(P.encode_error(sid, head.seq, self._robot_time(), s.flags, P.ErrorCode.FAULT, s.fault,
                                      s.key), addr)
            return
        s.last_sample = sample
        s.welcome = P.encode_welcome(sid, head.seq, sample.t, s.flags, self._welcome(s, sample, p.server_nonce),
                                     s.key)
        log.info("session %08x with %s:%s, %s, nominal step %g s, watchdog %g s (asked %g s), %s", sid, addr[0],
                 addr[1], P.MODE_NAMES[hello.mode], hello.step, s.watchdog, hello.watchdog,
                 "authenticated" if self.key is not None else "unauthenticated")
        self._check_step(s, hello.step, "nominal")
        self._send(s.welcome, addr)

    def _welcome(self, s: Session, sample: P.Sample, server_nonce: bytes) -> P.Welcome:
        p = self.driver.params
        return P.Welcome(s.mode, self.driver.lockstep, float(self.driver.sample_rate), s.watchdog,
                         float(self.driver.max_step), tuple(float(getattr(p, n)) for n in P.ROBOT_FIELDS),
                         self.driver.name, (sample.t, sample.l1, sample.l2, sample.l1_dot, sample.l2_dot,
                                            sample.x, sample.y), self.envelope.wire, s.nonce, server_nonce)

    def _error(self, s: Session, seq: int, code: int, text: str, addr) -> None:
        self._send(P.encode_error(s.id, seq, self._robot_time(), s.flags, code, text, s.key), addr)

    def _command(self, s: Session, head: P.Header, cmd: P.Command, addr) -> None:
        if s.fault:
            self._error(s, head.seq, P.ErrorCode.FAULT, s.fault, addr)
            return
        if not (cmd.h > 0.0 and math.isfinite(cmd.h) and math.isfinite(cmd.f1) and math.isfinite(cmd.f2)):
            self._error(s, head.seq, P.ErrorCode.BAD_REQUEST,
                        f"COMMAND k={cmd.k} needs a positive finite h and finite forces, got "
                        f"h={cmd.h!r} s, F1={cmd.f1!r} N, F2={cmd.f2!r} N", addr)
            return
        s.last_heard = self.clock()
        if not s.started:
            s.started = True
            self._first_step(s, cmd.h)
        self.counters["commands"] += 1
        if cmd.k == s.last_k:
            self.counters["duplicate"] += 1
            if s.mode == P.LOCKSTEP and s.last_sample is not None:
                self._reply(s, head.seq, s.last_sample, addr, extra=P.Flag.DUPLICATE)
                return
        elif s.mode == P.LOCKSTEP and cmd.k != s.last_k + 1:
            self._error(s, head.seq, P.ErrorCode.BAD_REQUEST, f"lock-step COMMAND for step {cmd.k} after step "
                        f"{s.last_k}: steps must follow one another", addr)
            return
        try:
            sample, extra = self._apply(s, cmd)
        except Exception as exc:
            self._fault(s, exc)
            self._error(s, head.seq, P.ErrorCode.FAULT, s.fault, addr)
            return
        s.last_k = cmd.k
        s.last_sample = sample
        self._reply(s, head.seq, sample, addr, extra)

    def _apply(self, s: Session, cmd: P.Command) -> tuple[P.Sample, int]:
        """Hold the command's forces (saturated; zero once tripped or stopped), advance, read, check."""
        if s.stop:                      # latched: the robot is held at zero force, nothing advances
            r = self.driver.read()
            return self._sample(cmd.k, r, 0.0, 0.0), 0
        f1, f2 = (0.0, 0.0) if s.tripped else (cmd.f1, cmd.f2)
        f1, f2, saturated = self.envelope.saturate(f1, f2)
        self.counters["saturated"] += saturated
        self._write(f1, f2)
        if s.mode == P.LOCKSTEP:
            self.driver.step(cmd.h)
        r = self.driver.read()
        if self._guard(s, r):
            f1, f2 = 0.0, 0.0
        return self._sample(cmd.k, r, f1, f2), P.Flag.SATURATED if saturated else 0

    def _guard(self, s: Session, r: Reading) -> bool:
        """Check a reading against the envelope; latch a stop (forces zero) on a crossing."""
        stop = self.envelope.check(r)
        if stop is None:
            return False
        s.stop = stop
        self.counters["stops"] += 1
        self._zero()
        log.error("session %08x: safety stop, %s: forces set to zero", s.id, P.describe_stop(stop))
        return True

    # -- helpers --------------------------------------------------------------------------
    def _sample(self, k: int, r: Reading, f1: float, f2: float) -> P.Sample:
        x, y = forward(r.l1, r.l2, self.driver.params, stroke=False)
        return P.Sample(k, r.t, r.l1, r.l2, r.l1_dot, r.l2_dot, x, y, f1, f2, ())

    def _reply(self, s: Session, seq: int, sample: P.Sample, addr, extra: int = 0) -> None:
        c = self.counters
        sample = P.Sample(sample.k, sample.t, sample.l1, sample.l2, sample.l1_dot, sample.l2_dot, sample.x,
                          sample.y, sample.f1, sample.f2, tuple(c[n] for n in P.COUNTER_FIELDS),
                          s.stop or P.NO_STOP)
        self.counters["replies"] += 1
        self._send(P.encode_sample(s.id, seq, sample.t, s.flags | extra, sample, s.key), addr)

    def _send(self, data: bytes, addr, inject: bool = True) -> None:
        if inject and self.drop_rate and self.rng.random() < self.drop_rate:
            self.counters["injected_drops"] += 1
            return
        try:
            self.sock.sendto(data, addr)
        except OSError as exc:
            log.debug("send to %s failed: %s", addr, exc)

    def _robot_time(self) -> float:
        try:
            return float(self.driver.time())
        except Exception:
            return 0.0

    def _write(self, f1: float, f2: float) -> None:
        self.driver.write(f1, f2)
        self.forces = (f1, f2)

    def _zero(self) -> None:
        try:
            self._write(0.0, 0.0)
        except Exception as exc:  # never kills the server, but a failed zero-force write must be seen
            log.error("cannot set the forces to zero: %s: %s", type(exc).__name__, exc)

    def _fault(self, s: Session, exc: Exception) -> None:
        """Latch a fault: a DriverFault's text is for the peer; any other exception is a driver defect."""
        if isinstance(exc, DriverFault):
            s.fault = str(exc) or f"backend {self.driver.name} reported a fault"
            log.error("session %08x: backend fault: %s", s.id, s.fault)
        else:
            s.fault = (f"internal error of backend {self.driver.name} ({type(exc).__name__}; the robot server's "
                       f"log has the details)")
            log.error("session %08x: backend %s failed: %s: %s", s.id, self.driver.name, type(exc).__name__, exc,
                      exc_info=exc)
        self.counters["faults"] += 1
        self._zero()

    def _first_step(self, s: Session, h: float) -> None:
        """The first COMMAND's h is the session's communication step: logged, and checked if it is not the HELLO's."""
        if h == s.step:
            return
        log.info("session %08x: communication step %g s (the HELLO announced %g s)", s.id, h, s.step)
        s.step = h
        self._check_step(s, h, "first COMMAND's")

    def _check_step(self, s: Session, step: float, which: str) -> None:
        for note in P.step_notes(s.mode, step, float(self.driver.sample_rate), s.watchdog):
            log.warning("session %08x: %s %s", s.id, which, note)

    def _watchdog(self) -> None:
        """Trip a session silent for longer than its watchdog time (started or not); forget stale handshakes."""
        now = self.clock()
        self.handshakes.expire(now)
        s = self.session
        if s is None or not s.live:
            return
        idle = now - s.last_heard
        if idle > s.watchdog:
            s.tripped = True
            self._zero()
            if s.started:
                self.counters["watchdog_trips"] += 1
                log.warning("session %08x: watchdog tripped after %.3g s without a command: forces set to zero",
                            s.id, idle)
            else:
                self.counters["expired"] += 1
                log.warning("session %08x with %s:%s expired: no command within its watchdog time %.3g s",
                            s.id, s.peer[0], s.peer[1], s.watchdog)
