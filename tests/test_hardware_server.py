"""The robot I/O server and the client, driven directly (no FMU): sessions, lock-step and real
time, watchdog, faults, fault injection and the acceptance rules. Every wait is bounded."""
import socket
import threading
import time
from contextlib import contextmanager

import pytest
from scipy.integrate import solve_ivp

from conftest import ROOT, free_port
from ckc_fmu.core.dynamics import derivative, gravity
from ckc_fmu.hardware import auth, protocol as P
from ckc_fmu.hardware.driver import DriverFault
from ckc_fmu.hardware.client import LinkRefused, LinkTimeout, RobotClient, ServerFault, auto_retries
from ckc_fmu.hardware.emulator import Emulator, make_emulator
from ckc_fmu.hardware.config import ServerConfig
from ckc_fmu.hardware.server import RobotServer
from ckc_fmu.core.params import REPORT


@contextmanager
def serving(driver=None, **kw):
    srv = RobotServer(driver or make_emulator("ideal"), ServerConfig(port=0, **kw)).open()
    th = threading.Thread(target=srv.serve, kwargs={"duration": 60.0}, daemon=True)
    th.start()
    try:
        yield srv
    finally:
        srv.stop()
        th.join(5.0)
        assert not th.is_alive()


def client(srv, **kw):
    kw.setdefault("timeout", 1.0)
    return RobotClient("127.0.0.1", srv.address[1], **kw)


def run_steps(c, n, h=1e-3, forces=lambda k: (-5.0, -4.0)):
    out = []
    for k in range(n):
        out.append(c.exchange(k, h, *forces(k)))
    return out


def wait_for(condition, limit=60.0, what="the condition"):
    """Poll ``condition()`` until it is true (every 2 ms, at most ``limit`` s); the time it took [s]."""
    t0 = time.monotonic()
    while not condition():
        assert time.monotonic() - t0 < limit, f"{what} did not come true within {limit:g} s"
        time.sleep(2e-3)
    return time.monotonic() - t0


def handshake(sock, key=None, nonce=b"\0" * 16, seq=1, watchdog=0.0):
    """HELLO, CHALLENGE, CONFIRM, WELCOME on a connected raw socket: (header, welcome, session key)."""
    sock.send(P.encode_hello(seq, 0.0, P.LOCKSTEP, 1e-3, watchdog, nonce=nonce, key=key))
    head, ch = P.decode(sock.recv(2048), key)
    assert head.type == P.MsgType.CHALLENGE and ch.client_nonce == nonce
    skey = None if key is None else auth.session_key(key, nonce, ch.server_nonce, head.session)
    sock.send(P.encode_confirm(head.session, seq + 1, 0.0, ch.server_nonce, skey))
    head, w = P.decode(sock.recv(2048), skey)
    assert head.type == P.MsgType.WELCOME
    return head, w, skey




# ------------------------------------------------------------------------------------------
# handshake and lock-step physics

def test_handshake_carries_the_robot_parameters_and_sample_rate():
    with serving(watchdog=0.75) as srv, client(srv) as c:
        w = c.welcome
        assert w.robot == tuple(float(getattr(REPORT, n)) for n in P.ROBOT_FIELDS)
        assert w.sample_rate == 1000.0 and w.watchdog == 0.75 and w.lockstep_ok
        assert w.backend == "emulator/ideal" and w.max_step == 1e-3
        t, l1, l2, v1, v2, x, y = w.sample
        assert (t, l1, l2, v1, v2) == (0.0, REPORT.home_l1, REPORT.home_l2, 0.0, 0.0)
        assert x == pytest.approx(0.34432, abs=1e-5) and y == pytest.approx(-0.76399, abs=1e-5)  # MODEL.md home


def test_lockstep_over_the_wire_matches_a_tight_solve_ivp_solution():
    f = (-5.0, -4.0)
    with serving() as srv, client(srv) as c:
        samples = run_steps(c, 400, forces=lambda k: f)
    ref = solve_ivp(lambda t, z: derivative(tuple(z), f, REPORT), (0.0, 0.41),
                    [REPORT.home_l1, REPORT.home_l2, 0.0, 0.0], method="DOP853", rtol=1e-12, atol=1e-14,
                    t_eval=[s.t for s in samples[::50]] + [samples[-1].t])
    got = samples[::50] + [samples[-1]]
    for s, i in zip(got, range(ref.y.shape[1])):
        assert abs(s.l1 - ref.y[0, i]) < 1e-8 and abs(s.l2 - ref.y[1, i]) < 1e-8
        assert abs(s.l1_dot - ref.y[2, i]) < 1e-7
    assert samples[-1].t == pytest.approx(0.4, abs=1e-12)
    assert [s.k for s in samples] == list(range(400))


def test_gravity_hold_keeps_the_ideal_robot_still():
    g1, g2 = gravity(REPORT.home_l1, REPORT.home_l2, REPORT)
    with serving() as srv, client(srv) as c:
        s = run_steps(c, 200, forces=lambda k: (g1, g2))[-1]
    assert abs(s.l1 - REPORT.home_l1) < 1e-12 and abs(s.l2 - REPORT.home_l2) < 1e-12
    assert (s.f1, s.f2) == (g1, g2)


def test_a_second_peer_is_refused_while_a_session_is_live():
    with serving() as srv, client(srv) as a:
        run_steps(a, 3)
        with pytest.raises(ServerFault, match="busy"):
            client(srv).connect()
        assert a.exchange(3, 1e-3, 0.0, 0.0).k == 3        # the first session is untouched


# ------------------------------------------------------------------------------------------
# acceptance rules: malformed, foreign, stale, duplicate

def test_malformed_and_foreign_datagrams_are_dropped_and_counted_and_the_session_continues():
    with serving() as srv, client(srv) as c:
        run_steps(c, 5)
        target = ("127.0.0.1", srv.address[1])
        intruder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        intruder.bind(("127.0.0.1", 0))
        good = P.encode_command(c.session, 999, 0.0, 5, 1e-3, 100.0, 100.0)
        corrupt = bytearray(good)
        corrupt[30] ^= 1
        for data in (b"", b"hello robot", bytes(corrupt), good[:-1], b"CKCR" + b"\0" * 40):
            c.sock.send(data)                                           # malformed, from the peer
        intruder.sendto(good, target)                                   # right session id, wrong peer
        c.sock.send(P.encode_command(c.session ^ 0xFFFF, 999, 0.0, 5, 1e-3, 100.0, 100.0))  # wrong session
        intruder.sendto(P.encode_bye(c.session, 1, 0.0), target)        # a stranger cannot end the session
        intruder.close()
        s = c.exchange(5, 1e-3, -5.0, -4.0)
        assert s.counter("malformed") == 5 and s.counter("foreign") == 3
        assert (s.f1, s.f2) == (-5.0, -4.0)                             # the intruder's 100 N never applied
        assert c.exchange(6, 1e-3, -5.0, -4.0).k == 6


def test_stale_commands_are_dropped_and_repeats_answered_from_the_cache():
    with serving() as srv, client(srv) as c:
        samples = run_steps(c, 10)
        c.sock.send(P.encode_command(c.session, 4242, 0.0, 3, 1e-3, 50.0, 50.0))   # step 3 again: stale
        head, dup = _raw(c, P.encode_command(c.session, 4243, 0.0, 9, 1e-3, 50.0, 50.0))  # repeat of step 9
        assert head.flags & P.Flag.DUPLICATE
        assert (dup.l1, dup.l2, dup.f1, dup.f2, dup.t) == (samples[9].l1, samples[9].l2, -5.0, -4.0, samples[9].t)
        nxt = c.exchange(10, 1e-3, -5.0, -4.0)
        assert nxt.counter("stale") == 1 and nxt.counter("duplicate") == 1
        assert nxt.t == pytest.approx(0.011, abs=1e-12)                  # nothing advanced twice


def test_lockstep_step_gap_is_a_bad_request():
    with serving() as srv, client(srv) as c:
        run_steps(c, 2)
        with pytest.raises(ServerFault, match="bad_request"):
            c.exchange(5, 1e-3, 0.0, 0.0)


def _raw(c, data, timeout=30.0):
    c.sock.settimeout(timeout)
    c.sock.send(data)
    return P.decode(c.sock.recv(2048), c.session_key)


# ------------------------------------------------------------------------------------------
# watchdog

def test_watchdog_trips_when_the_master_stalls_and_forces_go_to_zero():
    emu = make_emulator("ideal")
    with serving(emu, watchdog=0.15) as srv, client(srv) as c:
        run_steps(c, 20, forces=lambda k: (-5.0, -4.0))
        assert (emu.f1, emu.f2) == (-5.0, -4.0)
        # the master stalls: the server zeroes the forces without any command
        wait_for(lambda: (emu.f1, emu.f2) == (0.0, 0.0), what="the watchdog trip")
        assert srv.counters["watchdog_trips"] == 1
        with pytest.raises(ServerFault, match="watchdog tripped"):
            c.exchange(20, 1e-3, -5.0, -4.0)
        for k in (21, 22):                                               # every following reply says so
            head, s = _raw(c, P.encode_command(c.session, 100 + k, 0.0, k, 1e-3, -5.0, -4.0))
            assert head.flags & P.Flag.WATCHDOG and (s.f1, s.f2) == (0.0, 0.0)
            assert s.counter("watchdog_trips") == 1
        assert (emu.f1, emu.f2) == (0.0, 0.0)


def test_watchdog_in_realtime_zeroes_the_emulated_force():
    emu = make_emulator("ideal")
    g = gravity(REPORT.home_l1, REPORT.home_l2, REPORT)
    with serving(emu, watchdog=0.1) as srv, client(srv, mode="realtime") as c:
        for k in range(30):
            c.exchange(k, 1e-3, *g)
            time.sleep(1e-3)
        assert (emu.f1, emu.f2) == g
        wait_for(lambda: (emu.f1, emu.f2) == (0.0, 0.0), what="the watchdog trip")
        with pytest.raises(ServerFault, match="watchdog"):
            c.exchange(30, 1e-3, *g)
        # with zero force gravity takes over: the links extend (G < 0 means gravity lengthens them);
        # every reply (flagged WATCHDOG, forces zero) carries the latest sample of the running robot
        replies = []

        def extended():
            head, s = _raw(c, P.encode_command(c.session, 1000 + len(replies), 0.0, 31, 1e-3, *g), timeout=30.0)
            replies.append((head, s))
            return s.l1 > REPORT.home_l1 + 1e-3
        wait_for(extended, what="link 1 extending under gravity")
        assert all(h.flags & P.Flag.WATCHDOG and (s.f1, s.f2) == (0.0, 0.0) for h, s in replies)


# ------------------------------------------------------------------------------------------
# real time

def test_realtime_physics_follows_the_wall_clock():
    g = gravity(REPORT.home_l1, REPORT.home_l2, REPORT)
    with serving() as srv, client(srv, mode="realtime") as c:
        first = c.exchange(0, 1e-3, *g)
        w0 = time.monotonic()
        ts = []
        for k in range(1, 300):
            ts.append(c.exchange(k, 1e-3, *g).t)
            time.sleep(5e-4)
        wall = time.monotonic() - w0
    assert all(b >= a for a, b in zip(ts, ts[1:]))                       # never backwards
    assert ts[-1] - first.t == pytest.approx(wall, abs=0.05)             # robot time ~ wall time
    assert all(abs(round(t * 1000) - t * 1000) < 1e-6 for t in ts)       # samples on the 1 kHz DAQ grid


# ------------------------------------------------------------------------------------------
# failures: no server, no reply, server fault, injected loss

def test_no_server_fails_fast_naming_the_address():
    port = free_port()
    t0 = time.monotonic()
    with pytest.raises(LinkRefused, match=f"127.0.0.1:{port}"):
        RobotClient("127.0.0.1", port, timeout=0.5, retries=2).connect()
    assert time.monotonic() - t0 < 30.0           # at once: no retry policy waited out (0.5 s x 3)


def test_a_silent_server_times_out_after_the_retry_policy():
    hole = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    hole.bind(("127.0.0.1", 0))                  # receives, never answers
    port = hole.getsockname()[1]
    t0 = time.monotonic()
    try:
        with pytest.raises(LinkTimeout, match=rf"127.0.0.1:{port}.*3 attempt\(s\) of 0.1 s"):
            RobotClient("127.0.0.1", port, timeout=0.1, retries=2).connect()
    finally:
        hole.close()
    waited = time.monotonic() - t0
    assert 0.3 <= waited < 30.0                   # (retries + 1) * timeout, and a loaded machine's delays


def test_backend_fault_is_reported_and_latched():
    with serving() as srv, client(srv) as c:
        with pytest.raises(ServerFault, match="fault"):
            for k in range(2000):                                        # 500 N pulls link 1 through the chain
                c.exchange(k, 1e-3, -500.0, 0.0)
        with pytest.raises(ServerFault, match="fault"):
            c.exchange(k + 1, 1e-3, 0.0, 0.0)
        assert srv.counters["faults"] == 1


def test_twenty_percent_loss_changes_nothing_in_lockstep_and_is_counted():
    with serving() as srv, client(srv) as c:
        clean = run_steps(c, 300)
    with serving(drop_rate=0.2, seed=3) as srv, client(srv, timeout=0.02, retries=12) as c:
        lossy = run_steps(c, 300)
        st = c.stats()
        drops = srv.counters["injected_drops"]
        received = srv.counters["commands"] + 1                          # + the HELLO that got through
    assert [(s.l1, s.l2, s.l1_dot, s.l2_dot) for s in lossy] == [(s.l1, s.l2, s.l1_dot, s.l2_dot) for s in clean]
    # each datagram is dropped with p = 0.2: a request is lost before the server sees it with 0.2,
    # a reply after with 0.2 * 0.8; retransmissions make up the losses
    attempts = st["requests"] + st["retransmissions"]
    assert st["retransmissions"] == st["timeouts"] > 0
    assert 0.25 < st["timeouts"] / attempts < 0.47                      # 1 - 0.8^2 = 0.36 expected
    assert drops == pytest.approx(0.2 * (attempts + received), rel=0.35)
    assert lossy[-1].counter("duplicate") > 0                            # repeats served from the cache


def test_a_retransmitted_hello_names_the_same_session_and_a_later_one_starts_afresh():
    with serving() as srv:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.settimeout(30.0)
        s.connect(("127.0.0.1", srv.address[1]))
        try:
            s.send(P.encode_hello(1, 0.0, P.LOCKSTEP, 1e-3, nonce=b"a" * 16))
            h1, c1 = P.decode(s.recv(2048))
            s.send(P.encode_hello(2, 0.1, P.LOCKSTEP, 1e-3, nonce=b"a" * 16))   # as if the CHALLENGE were lost
            h2, c2 = P.decode(s.recv(2048))
            assert h1.type == h2.type == P.MsgType.CHALLENGE
            assert h1.session == h2.session != 0 and c1 == c2 and srv.session is None   # a handshake holds nothing
            s.send(P.encode_confirm(h1.session, 3, 0.0, c1.server_nonce))
            h3, w3 = P.decode(s.recv(2048))
            s.send(P.encode_confirm(h1.session, 4, 0.0, c1.server_nonce))        # as if the WELCOME were lost
            h4, w4 = P.decode(s.recv(2048))
            assert h3.type == h4.type == P.MsgType.WELCOME and h3.session == h4.session == h1.session
            assert w3 == w4 and srv.counters["sessions"] == 1
            s.send(P.encode_command(h1.session, 5, 0.2, 0, 1e-3, 0.0, 0.0))
            h5, m5 = P.decode(s.recv(2048))
            assert h5.type == P.MsgType.SAMPLE and m5.k == 0
            h6, w6, _ = handshake(s, nonce=b"b" * 16, seq=6)                 # after a command: a new session
            assert h6.session != h1.session and w6.sample[0] == 0.0           # reset to the initial state
        finally:
            s.close()


# ------------------------------------------------------------------------------------------
# never locked out: session expiry, the watchdog cap, the handshake's challenge

VANISHING = """
import sys, time
from ckc_fmu.hardware.client import RobotClient
c = RobotClient("127.0.0.1", int(sys.argv[1]), timeout=1.0)
c.connect()
print("connected", flush=True)
time.sleep(120)
"""


def test_a_client_killed_after_the_handshake_frees_the_robot_within_the_watchdog_time():
    import signal
    import subprocess
    import sys
    emu = make_emulator("ideal")
    with serving(emu, watchdog=0.3) as srv:
        p = subprocess.Popen([sys.executable, "-c", VANISHING, str(srv.address[1])], stdout=subprocess.PIPE,
                             text=True)
        try:
            assert p.stdout.readline().strip() == "connected"
            assert srv.session is not None and srv.session.live and not srv.session.started
            p.send_signal(signal.SIGKILL)                                  # kill -9 before its first command
            p.wait(30)
            t0 = time.monotonic()
        finally:
            if p.poll() is None:
                p.kill()
                p.wait(30)
        got = []

        def second_client_gets_the_robot():
            c = client(srv)
            try:
                c.connect()
            except ServerFault as exc:
                assert "busy" in str(exc)
                return False
            got.append(c)
            return True
        waited = wait_for(second_client_gets_the_robot, what="a second client getting the robot")
        with got[0] as b:
            assert run_steps(b, 3)[-1].k == 2
        assert time.monotonic() - t0 >= 0.0 and waited < 0.3 + 10.0    # watchdog time + a loaded machine's margin
        assert srv.counters["expired"] == 1 and srv.counters["watchdog_trips"] == 0


def test_an_expired_session_answers_with_the_watchdog_flag_and_a_new_hello_replaces_it():
    with serving(watchdog=0.2) as srv, client(srv) as a:
        wait_for(lambda: srv.counters["expired"] == 1, what="the session's expiry")
        with pytest.raises(ServerFault, match="watchdog tripped"):
            a.exchange(0, 1e-3, -5.0, -4.0)
        a.connect()                                                         # the same client again
        assert a.exchange(0, 1e-3, -5.0, -4.0).k == 0


def test_a_watchdog_beyond_the_cap_is_granted_the_cap_and_forces_go_to_zero_when_the_client_vanishes():
    emu = make_emulator("ideal")
    with serving(emu, watchdog=0.3) as srv:
        c = client(srv, watchdog=1e6)
        w = c.connect()
        assert w.watchdog == 0.3 == srv.session.watchdog                    # min(asked, cap)
        assert any("granted a watchdog of 0.3 s, less than the 1e+06 s asked" in n for n in c.notes)
        run_steps(c, 20, forces=lambda k: (-5.6, -4.6))
        assert (emu.f1, emu.f2) == (-5.6, -4.6)
        c.sock.close()                                                      # vanishes: no BYE (kill -9)
        c.sock = None
        wait_for(lambda: (emu.f1, emu.f2) == (0.0, 0.0), what="forces at zero")
        assert srv.counters["watchdog_trips"] == 1 and srv.forces == (0.0, 0.0)
    with serving(watchdog=0.5) as srv, client(srv, watchdog=0.1, timeout=0.02) as c:
        assert c.welcome.watchdog == 0.1 and not c.notes                  # a shorter wish is granted as asked
    with serving(watchdog=0.5) as srv, client(srv) as c:
        assert c.welcome.watchdog == 0.5                                    # none asked: the cap


def test_a_recorded_hello_replayed_after_a_server_restart_holds_no_session():
    key = b"restart-key-0123456789abcdef0123"
    with serving(key=key) as srv, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.settimeout(30.0)
        s.connect(("127.0.0.1", srv.address[1]))
        recorded = P.encode_hello(1, 0.0, P.LOCKSTEP, 1e-3, 1e6, nonce=b"r" * 16, key=key)
        s.send(recorded)
        s.recv(2048)
    with serving(key=key) as srv, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as eve:
        eve.bind(("127.0.0.1", 0))
        for _ in range(3):                                                  # the new process never saw its nonce
            eve.sendto(recorded, ("127.0.0.1", srv.address[1]))
        wait_for(lambda: srv.counters["received"] == 3, what="the replays' arrival")
        assert srv.session is None and srv.counters["sessions"] == 0
        with client(srv, key=key) as c:                                    # the robot is free at once
            assert run_steps(c, 3)[-1].k == 2 and c.welcome.watchdog == 1.0
        assert srv.counters["sessions"] == 1


def test_a_confirm_without_the_challenge_opens_nothing():
    with serving() as srv, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.settimeout(30.0)
        s.connect(("127.0.0.1", srv.address[1]))
        s.send(P.encode_hello(1, 0.0, P.LOCKSTEP, 1e-3, nonce=b"g" * 16))
        head, ch = P.decode(s.recv(2048))
        s.send(P.encode_confirm(head.session, 2, 0.0, b"guess-at-nonce!!"))   # a blind guess at the nonce
        s.send(P.encode_command(head.session, 3, 0.0, 0, 1e-3, 50.0, 50.0))   # a command before the session
        wait_for(lambda: srv.counters["foreign"] == 2, what="the two datagrams judged")
        assert srv.session is None and srv.forces == (0.0, 0.0)


# ------------------------------------------------------------------------------------------
# the retry policy: (retries + 1) x timeout <= watchdog / 2

def largest_fitting_retries(watchdog, timeout):
    r = -1
    while (r + 2) * timeout <= watchdog / 2 + 1e-12:
        r += 1
    return max(r, 0)


def test_derived_retries_fit_in_half_the_watchdog():
    for watchdog, timeout in ((1.0, 0.02), (0.3, 0.02), (2.0, 0.05), (0.1, 0.03), (5.0, 0.001)):
        assert auto_retries(watchdog, timeout) == largest_fitting_retries(watchdog, timeout)
    assert auto_retries(1.0, 0.02) == 24                                 # the shipped default: 25 x 20 ms = 0.5 s
    with serving(watchdog=0.3) as srv, client(srv, timeout=0.02) as c:
        assert c.attempts == 7 and 7 * 0.02 <= 0.15 < 8 * 0.02 and not c.notes
    with serving(watchdog=0.3) as srv, client(srv, timeout=0.1, retries=3) as c:
        assert c.attempts == 4 and any("exceed half the watchdog" in n for n in c.notes)


@pytest.mark.parametrize("drop_rate, steps", [(0.002, 3000), (0.05, 1000)])
def test_lost_datagrams_are_recovered_inside_the_watchdog_with_the_default_policy(drop_rate, steps):
    with serving() as srv:
        ref = client(srv)
        with ref:
            clean = run_steps(ref, steps)
    with serving(drop_rate=drop_rate, seed=11) as srv, RobotClient("127.0.0.1", srv.address[1]) as c:
        assert (c.timeout, c.attempts) == (0.02, 25)                    # the defaults, under a 1 s watchdog
        lossy = run_steps(c, steps)
        st = c.stats()
        assert srv.counters["watchdog_trips"] == 0
        assert srv.counters["injected_drops"] > 0 and st["timeouts"] >= srv.counters["injected_drops"] > 0
        assert st["retransmissions"] == st["timeouts"]
    assert [(s.l1, s.l2) for s in lossy] == [(s.l1, s.l2) for s in clean]


@pytest.mark.parametrize("args, message", [
    (("--param", "frobnicate=1"), "frobnicate"),
    (("--profile", "lab", "--param", "lead=-1"), "lead must be positive"),
    (("--port", "70000"), "--port 70000"),
    (("--backend", "nosuchmodule:Driver"), "--backend 'nosuchmodule:Driver'"),
    (("--drop-rate", "1.5"), "drop rate"),
])
def test_robot_server_bad_input_exits_2_naming_it(cli, args, message):
    r = cli("robot-server", "--port", "0", "--duration", "0.1", *args, timeout=30)
    assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr


def test_robot_server_serves_and_reports_its_counters(cli, tmp_path):
    r = cli("robot-server", "--port", "0", "--duration", "0.3", "--stats", str(tmp_path / "s.json"), timeout=30)
    assert r.returncode == 0 and "listening on 127.0.0.1:" in r.stdout
    import json
    st = json.loads((tmp_path / "s.json").read_text())
    assert st["sessions"] == 0 and st["backend"] == "emulator/ideal" and st["address"].startswith("127.0.0.1:")


# ------------------------------------------------------------------------------------------
# real-time scheduling and the client's spin budget

def test_spin_budget_changes_no_value():
    with serving() as srv, client(srv) as c:
        plain = run_steps(c, 50)
    with serving() as srv, client(srv, spin=2e-3) as c:
        spun = run_steps(c, 50)
    assert [(s.t, s.l1, s.l2, s.l1_dot, s.l2_dot) for s in spun] == [(s.t, s.l1, s.l2, s.l1_dot, s.l2_dot)
                                                                     for s in plain]
    with pytest.raises(ValueError, match="spin budget"):
        RobotClient("127.0.0.1", 1, timeout=0.1, spin=0.5)


def test_refused_real_time_scheduling_is_one_warning(monkeypatch):
    from ckc_fmu.hardware import realtime

    def refuse(*args):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(realtime.os, "sched_setscheduler", refuse)
    monkeypatch.setattr(realtime, "_lock_memory", lambda: "Cannot allocate memory")
    warnings = realtime.apply_rt_priority(50)
    assert len(warnings) == 1
    assert "SCHED_FIFO priority 50: Operation not permitted" in warnings[0] and "mlockall" in warnings[0]
    assert "goes on" in warnings[0]
    assert realtime.apply_rt_priority(0) == []
    with pytest.raises(ValueError, match="1..99"):
        realtime.apply_rt_priority(100)


def test_cpu_lists():
    from ckc_fmu.hardware.realtime import parse_cpus
    assert parse_cpus("1") == {1} and parse_cpus("0-2,5") == {0, 1, 2, 5}
    for bad in ("a", "3-1", "-1", ""):
        with pytest.raises(ValueError, match="CPU list"):
            parse_cpus(bad)


def test_robot_server_rt_priority_is_applied_or_warned(cli, tmp_path):
    r = cli("robot-server", "--port", "0", "--duration", "0.2", "--rt-priority", "10", "--cpus", "0",
            "--stats", str(tmp_path / "s.json"), timeout=30)
    assert r.returncode == 0 and "Traceback" not in r.stderr
    import json
    sched = json.loads((tmp_path / "s.json").read_text())["scheduling"]
    # granted (root / CAP_SYS_NICE): the server ran at fifo 10; refused: exactly one warning saying so
    assert sched == "fifo 10" or r.stderr.count("real-time scheduling refused") == 1
    r = cli("robot-server", "--port", "0", "--duration", "0.1", "--rt-priority", "150", timeout=30)
    assert r.returncode == 2 and "--rt-priority" in r.stderr


# ------------------------------------------------------------------------------------------
# the declared contracts: ServerConfig and open(), DriverFault, the step, the refusal log

class RecordingDriver(Emulator):
    """The ideal emulator, recording open/close, raising ``fail`` when step ``fail_at`` is to be computed."""

    def __init__(self, fail_at=None, fail=None):
        ideal = make_emulator("ideal")
        super().__init__(ideal.model, ideal.name)
        self.calls, self.fail_at, self.fail = [], fail_at, fail

    def open(self):
        self.calls.append("open")

    def close(self):
        self.calls.append("close")
        super().close()

    def step(self, h):
        if self.model.n == self.fail_at:
            raise self.fail
        super().step(h)


def test_constructing_binds_and_opens_nothing_open_does_and_the_with_block_closes():
    port = free_port()
    driver = RecordingDriver()
    srv = RobotServer(driver, ServerConfig(port=port))
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", port))                                 # the port is still free
    assert driver.calls == []
    with pytest.raises(RuntimeError, match="before open"):
        srv.address
    with pytest.raises(RuntimeError, match="before open"):
        srv.serve(0.01)
    with srv:
        assert srv.address == ("127.0.0.1", port) and driver.calls == ["open"]
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe, pytest.raises(OSError):
            probe.bind(("127.0.0.1", port))                             # now the server holds it
    assert driver.calls == ["open", "close"] and srv.sock.fileno() == -1
    srv.close()                                                         # once only
    assert driver.calls == ["open", "close"]
    with pytest.raises(RuntimeError, match="closed"):
        srv.open()


def test_server_config_refuses_bad_values_naming_them():
    for kw, what in (({"watchdog": 0.0}, "watchdog"), ({"drop_rate": 1.0}, "drop rate"), ({"port": 70000}, "port"),
                     ({"modes": ("warp",)}, "warp"), ({"modes": ()}, "modes"), ({"key": b"short"}, "key"),
                     ({"poll": float("nan")}, "poll"), ({"host": "0.0.0.0"}, "only loopback")):
        with pytest.raises(ValueError, match=what):
            ServerConfig(**kw)
    assert "secret" not in repr(ServerConfig(key=b"a-secret-key-0123456789abcdef"))   # never shown


def test_a_driver_fault_reaches_the_peer_as_written_and_a_defect_only_by_its_type():
    text = "amplifier 2 tripped: over-current 12.5 A"
    with serving(RecordingDriver(fail_at=3, fail=DriverFault(text))) as srv, client(srv) as c:
        with pytest.raises(ServerFault, match=rf"\(fault\): {text}$"):
            run_steps(c, 5)
        assert srv.forces == (0.0, 0.0) and srv.counters["faults"] == 1
    defect = ZeroDivisionError("float division by zero in /home/lab/secret/driver.py")
    with serving(RecordingDriver(fail_at=2, fail=defect)) as srv, client(srv) as c:
        with pytest.raises(ServerFault) as info:
            run_steps(c, 5)
        assert "internal error of backend emulator/ideal (ZeroDivisionError" in str(info.value)
        assert "secret" not in str(info.value) and srv.forces == (0.0, 0.0)


def test_step_notes_in_real_time_only():
    assert P.step_notes(P.LOCKSTEP, 1e-5, 1000.0, 0.1) == []
    assert P.step_notes(P.REALTIME, 1e-3, 1000.0, 1.0) == []            # one DAQ period, far below the watchdog
    short, = P.step_notes(P.REALTIME, 5e-4, 1000.0, 1.0)
    assert "shorter than the backend's data-acquisition period 0.001 s" in short
    long_, = P.step_notes(P.REALTIME, 0.5, 1000.0, 1.0)                 # 0.5 s = half of 1 s: not shorter
    assert "not shorter than half the watchdog time 1 s" in long_
    assert P.step_notes(P.REALTIME, 0.499, 1000.0, 1.0) == []


def test_the_first_commands_step_is_the_sessions_and_is_logged(caplog):
    with caplog.at_level("INFO", logger="ckc_fmu.hardware.server"):
        with serving() as srv, client(srv, step=1e-3) as c:
            run_steps(c, 3, h=2e-3)
            assert srv.session.step == 2e-3
        with serving() as srv, client(srv, step=2e-3) as c:
            run_steps(c, 3, h=2e-3)
    lines = [r.getMessage() for r in caplog.records if "communication step" in r.getMessage()]
    assert len(lines) == 1 and lines[0].endswith("communication step 0.002 s (the HELLO announced 0.001 s)")
    caplog.clear()
    with caplog.at_level("WARNING", logger="ckc_fmu.hardware.server"):
        with serving(watchdog=1.0) as srv, client(srv, step=1e-3, mode="realtime") as c:
            c.exchange(0, 0.6, 0.0, 0.0)
    warned = [r.getMessage() for r in caplog.records if "communication step" in r.getMessage()]
    assert len(warned) == 1 and "first COMMAND's communication step 0.6 s is not shorter than half" in warned[0]


class ListLog:
    def __init__(self):
        self.lines = []

    def warning(self, fmt, *args):
        self.lines.append(fmt % args)


def test_refusal_log_writes_one_line_per_reason_and_source_then_the_count():
    from ckc_fmu.hardware.refusals import REFUSAL_LINES, RefusalLog
    now = [0.0]
    out = ListLog()
    refusals = RefusalLog(out, 10.0, lambda: now[0])
    for i in range(1000):                                   # a flood from two sources, two reasons
        now[0] = i * 1e-3
        refusals.note("malformed", ("10.0.0.1", 4000 + i))
        refusals.note("unauthenticated", ("10.0.0.2", 5000))
    refusals.flush()
    assert out.lines == ["refused a datagram from 10.0.0.1:4000: malformed (one line per reason and source per 10 s, "
                         "the rest counted)",
                         "refused a datagram from 10.0.0.2:5000: unauthenticated (one line per reason and source per "
                         "10 s, the rest counted)"]
    now[0] = 10.0                                           # the period is over: the counts
    refusals.flush()
    assert out.lines[2:] == ["refused 999 more datagram(s) from 10.0.0.1: malformed (within 10 s of the first)",
                             "refused 999 more datagram(s) from 10.0.0.2: unauthenticated (within 10 s of the first)"]
    refusals.note("malformed", ("10.0.0.1", 4000))          # a new period: a new line
    assert len(out.lines) == 5 and out.lines[4].startswith("refused a datagram from 10.0.0.1:4000: malformed")
    # many sources (spoofed): at most REFUSAL_LINES lines per period, the rest summed up in one line
    out.lines.clear()
    now[0] = 100.0
    for i in range(500):
        refusals.note("foreign", (f"10.1.{i // 256}.{i % 256}", 9))
    assert len(out.lines) == REFUSAL_LINES
    now[0] = 110.0
    refusals.flush()
    assert len(out.lines) == REFUSAL_LINES + 1
    assert out.lines[-1] == (f"refused {500 - REFUSAL_LINES} more datagram(s) of other kinds or sources in the "
                             f"last 10 s (more than {REFUSAL_LINES} refusal lines)")
    assert refusals._kinds == {}                            # nothing kept after the period


def test_bad_clients_get_a_bounded_number_of_log_lines_naming_reason_and_source(caplog):
    sources = ("127.0.0.2", "127.0.0.3", "127.0.0.4")
    n, key = 40, b"a-refusal-test-key-0123456789ab"
    with caplog.at_level("WARNING", logger="ckc_fmu.hardware.server"):
        with serving(key=key, refusal_period=600.0) as srv, client(srv, key=key) as holder:
            run_steps(holder, 2)                            # a live session: a right HELLO is refused busy
            socks = []
            try:
                for host in sources:
                    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                    socks.append(s)
                    s.bind((host, 0))
                    for i in range(n):
                        s.sendto(b"garbage %d" % i, ("127.0.0.1", srv.address[1]))                 # malformed
                        s.sendto(P.encode_hello(i + 1, 0.0, P.LOCKSTEP, 1e-3, nonce=bytes([i]) * 16,
                                                key=b"the-wrong-key-0123456789abcdef!!"),
                                 ("127.0.0.1", srv.address[1]))                                     # wrong key
                        s.sendto(P.encode_hello(i + 1, 0.0, P.LOCKSTEP, 1e-3, nonce=host.encode() + bytes([i]) * 7,
                                                key=key), ("127.0.0.1", srv.address[1]))           # busy
                        sent = 3 * (n * len(socks[:-1]) + i + 1)
                        if i % 10 == 9:                     # paced: a socket buffer never overflows
                            wait_for(lambda: srv.counters["received"] >= sent + 4, what="the datagrams' arrival")
                assert srv.counters["malformed"] == srv.counters["unauthenticated"] == n * len(sources)
            finally:
                for s in socks:
                    s.close()
    lines = [r.getMessage() for r in caplog.records if r.getMessage().startswith("refused")]
    assert len(lines) == 6 * len(sources), lines            # per reason and source: the first, then the count
    for host in sources:
        for reason in ("malformed", "unauthenticated", "busy HELLO"):
            first = [x for x in lines if x.startswith(f"refused a datagram from {host}:") and f": {reason} (" in x]
            count = [x for x in lines if x.startswith(f"refused {n - 1} more datagram(s) from {host}: {reason} (")]
            assert len(first) == len(count) == 1, lines


def test_with_server_repeats_the_servers_warnings_after_the_run(tmp_path):
    """Refused datagrams sent to the server of a --with-server run: its warning lines (one per
    reason and source, rate-limited) are repeated on the run's stderr after the run, not lost in
    the launcher's captured log (issue 23)."""
    import re
    import select
    import socket
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-m", "ckc_fmu", "run", str(ROOT / "scenarios" / "line_hardware.toml"),
                             "--with-server", "--realtime", "--stop", "3", "--out", str(tmp_path / "o"),
                             "--no-plots"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        port = None
        while port is None:
            assert select.select([proc.stdout], [], [], 120)[0], "no server address announced"
            line = proc.stdout.readline()
            assert line, proc.stderr.read().decode()
            m = re.search(rb"local robot server \(ideal\) on 127\.0\.0\.1:(\d+)", line)
            port = m and int(m.group(1))
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for _ in range(5):
                s.sendto(b"not a datagram of the protocol", ("127.0.0.1", port))
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    err = err.decode(errors="replace")
    assert proc.returncode == 0, err
    said = [ln for ln in err.splitlines() if ln.startswith("robot-server: WARNING: refused")]
    assert said and all("127.0.0.1" in ln for ln in said), err
    assert len(said) <= 3, said  # rate-limited: one line per reason and source (and a count of the rest)
