"""The robot I/O server and the client, driven directly (no FMU): sessions, lock-step and real
time, watchdog, faults, fault injection and the acceptance rules. Every wait is bounded."""
import socket
import threading
import time
from contextlib import contextmanager

import pytest
from scipy.integrate import solve_ivp

from conftest import free_port
from ckc_fmu.core.dynamics import derivative, gravity
from ckc_fmu.hardware import protocol as P
from ckc_fmu.hardware.client import LinkRefused, LinkTimeout, RobotClient, ServerFault
from ckc_fmu.hardware.emulator import make_emulator
from ckc_fmu.hardware.server import RobotServer
from ckc_fmu.core.params import REPORT


@contextmanager
def serving(driver=None, **kw):
    srv = RobotServer(driver or make_emulator("ideal"), port=0, **kw)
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


def _raw(c, data, timeout=2.0):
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
        time.sleep(0.4)                                                  # the master stalls
        assert (emu.f1, emu.f2) == (0.0, 0.0)                            # tripped without any command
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
        time.sleep(0.3)
        assert (emu.f1, emu.f2) == (0.0, 0.0)
        with pytest.raises(ServerFault, match="watchdog"):
            c.exchange(30, 1e-3, *g)
    # with zero force gravity takes over: the links extend (G < 0 means gravity lengthens them)
    assert emu.model.z[0] > REPORT.home_l1 + 1e-3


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
    assert time.monotonic() - t0 < 1.5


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
    assert 0.3 <= waited < 0.6                    # (retries + 1) * timeout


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
        s.settimeout(2.0)
        s.connect(("127.0.0.1", srv.address[1]))
        try:
            s.send(P.encode_hello(1, 0.0, P.LOCKSTEP, 1e-3))
            h1, _ = P.decode(s.recv(2048))
            s.send(P.encode_hello(2, 0.1, P.LOCKSTEP, 1e-3))        # as if the first WELCOME were lost
            h2, _ = P.decode(s.recv(2048))
            assert h1.session == h2.session != 0
            s.send(P.encode_command(h1.session, 3, 0.2, 0, 1e-3, 0.0, 0.0))
            h3, m3 = P.decode(s.recv(2048))
            assert h3.type == P.MsgType.SAMPLE and m3.k == 0
            s.send(P.encode_hello(4, 0.3, P.LOCKSTEP, 1e-3))        # after a command: a new session
            h4, m4 = P.decode(s.recv(2048))
            assert h4.session != h1.session and m4.sample[0] == 0.0  # reset to the initial state
        finally:
            s.close()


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
