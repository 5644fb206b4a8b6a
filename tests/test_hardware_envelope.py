"""The server's safety envelope (docs/protocol.md): saturation, soft stroke and speed limits, the
latched stop, re-arming, and zero forces on SIGTERM. Loopback only; every wait is bounded."""
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from conftest import ROOT, run_cli
from ckc_fmu.core.dynamics import gravity
from ckc_fmu.core.params import REPORT
from ckc_fmu.hardware import protocol as P
from ckc_fmu.hardware.client import RobotClient, ServerFault
from ckc_fmu.hardware.emulator import Emulator, make_emulator
from ckc_fmu.hardware.envelope import Envelope
from test_hardware_server import _raw, client, serving

G = gravity(REPORT.home_l1, REPORT.home_l2, REPORT)      # the hold forces at home [N]
WIDE = dict(max_force=1e3, stroke_min=0.0, stroke_max=2.0, max_speed=10.0)


def envelope(**kw):
    return Envelope(**{**WIDE, **kw})


def drive_until_stopped(c, forces, n=2000):
    """Step until the server stops the robot; the samples before and the ServerFault."""
    samples = []
    for k in range(n):
        try:
            samples.append(c.exchange(k, 1e-3, *forces))
        except ServerFault as exc:
            return samples, exc, k
    raise AssertionError(f"no stop within {n} steps")


def assert_latched(c, emu, k):
    """Later commands get STOPPED replies with zero forces, nothing advances, the driver holds zero."""
    replies = [_raw(c, P.encode_command(c.session, c._seq + 10 + i, 0.0, k + i, 1e-3, -30.0, -30.0))
               for i in range(3)]
    for head, s in replies:
        assert head.flags & P.Flag.STOPPED and (s.f1, s.f2) == (0.0, 0.0) and s.stop[0] != P.Stop.NONE
    assert len({s.t for _, s in replies}) == 1                        # held: the physics does not advance
    assert (emu.f1, emu.f2) == (0.0, 0.0)
    return replies[-1][1]


def test_defaults_are_inside_the_report_stroke_and_above_what_the_studies_use():
    env = Envelope.default(REPORT)
    assert (env.stroke_min, env.stroke_max) == pytest.approx((0.71, 1.09), abs=1e-12)   # MODEL.md [0.70, 1.10]
    assert env.max_force == 100.0 and env.max_speed == 0.25
    # the studies' extremes (docs/hardware.md): lengths 0.813..1.023 m, rates 0.107 m/s, forces 40 N
    assert env.stroke_min < 0.813 and env.stroke_max > 1.023 and env.max_speed > 0.107 and env.max_force > 40.0


def test_force_saturation_clips_what_the_driver_sees_and_says_so():
    emu = make_emulator("ideal")
    with serving(emu, envelope=envelope(max_force=20.0)) as srv, client(srv) as c:
        c.exchange(0, 1e-3, -5.0, -4.0)
        head, s = _raw(c, P.encode_command(c.session, c._seq + 1, 0.0, 1, 1e-3, -500.0, 35.0))
        assert (emu.f1, emu.f2) == (-20.0, 20.0) and (s.f1, s.f2) == (-20.0, 20.0)
        assert head.flags & P.Flag.SATURATED and not head.flags & P.Flag.STOPPED
        assert srv.counters["saturated"] == 1 and c.welcome.envelope == (20.0, 0.0, 2.0, 10.0)


@pytest.mark.parametrize("side, axis, forces", [
    (+1, 2, (0.0, 0.0)),                        # gravity lengthens the links: l2 (the longer) past stroke_max
    (-1, 1, (G[0] - 15.0, G[1] - 15.0)),        # pulled in: l1 (the shorter) past stroke_min
])
def test_soft_stroke_limit_trips_latches_zeroes_and_names_the_limit(side, axis, forces):
    home = (REPORT.home_l1, REPORT.home_l2)[axis - 1]
    bound = home + side * 5e-4
    limits = dict(stroke_max=bound) if side > 0 else dict(stroke_min=bound)
    emu = make_emulator("ideal")
    with serving(emu, envelope=envelope(**limits)) as srv, client(srv) as c:
        before, exc, k = drive_until_stopped(c, forces)
        assert f"safety stop, stroke limit: l{axis} = " in str(exc) and f"limit {bound:g} m" in str(exc)
        assert before and all(side * ((s.l1, s.l2)[axis - 1] - bound) <= 0.0 for s in before)  # first crossing
        s = assert_latched(c, emu, k + 1)
        assert s.stop[:2] == (P.Stop.STROKE, axis) and s.stop[3] == bound and side * (s.stop[2] - bound) > 0.0
        assert srv.counters["stops"] == 1


def test_speed_limit_trips_latches_and_a_new_session_rearms():
    emu = make_emulator("ideal")
    with serving(emu, envelope=envelope(max_speed=0.01)) as srv:
        with client(srv) as c:
            before, exc, k = drive_until_stopped(c, (0.0, 0.0))
            assert "speed limit: |l" in str(exc) and "exceeded 0.01 m/s" in str(exc)
            assert all(abs(s.l1_dot) <= 0.01 and abs(s.l2_dot) <= 0.01 for s in before)
            s = assert_latched(c, emu, k + 1)
            assert s.stop[0] == P.Stop.SPEED and abs(s.stop[2]) > 0.01
        with client(srv) as c:                                           # a new session re-arms
            assert c.exchange(0, 1e-3, *G).k == 0 and (emu.f1, emu.f2) == G
            assert srv.counters["stops"] == 1


def test_realtime_stop_trips_between_commands():
    emu = make_emulator("ideal")
    bound = REPORT.home_l1 - 2e-3
    with serving(emu, watchdog=5.0, envelope=envelope(stroke_min=bound)) as srv, client(srv, mode="realtime") as c:
        c.exchange(0, 1e-3, G[0] - 15.0, G[1] - 15.0)                   # pull in, then stay silent
        end = time.monotonic() + 60.0
        while srv.session.stop is None and time.monotonic() < end:
            time.sleep(0.01)
        assert srv.session.stop[:2] == (P.Stop.STROKE, 1) and (emu.f1, emu.f2) == (0.0, 0.0)
        assert srv.counters["commands"] == 1 and srv.counters["watchdog_trips"] == 0
        with pytest.raises(ServerFault, match="stroke limit"):
            c.exchange(1, 1e-3, 0.0, 0.0)


def test_a_stop_ends_ckc_fmu_run_with_exit_1_naming_the_limit(tmp_path):
    # the line moves the links at up to 0.107 m/s (docs/hardware.md): a 0.05 m/s limit trips mid-run
    r = run_cli("run", str(ROOT / "scenarios" / "line_hardware.toml"), "--with-server",
                "--server-arg=--max-speed=0.05", "--stop", "2", "--out", str(tmp_path), "--no-plots", "--quiet",
                timeout=120)
    assert r.returncode == 1 and "safety stop, speed limit" in r.stderr and "exceeded 0.05 m/s" in r.stderr
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["robot_server"]["stops"] == 1 and "speed limit" in m["robot_server"]["stop"]
    assert m["robot_server"]["forces"] == [0.0, 0.0]


class RecordingDriver(Emulator):
    """The ideal emulator, appending every force write to the file named by $CKC_FORCE_LOG."""

    def __init__(self):
        emu = make_emulator("ideal")
        super().__init__(emu.model, "recording/ideal")
        self.log = open(os.environ["CKC_FORCE_LOG"], "a", buffering=1)

    def write(self, f1, f2):
        super().write(f1, f2)
        self.log.write(f"{f1!r} {f2!r}\n")


def test_sigterm_zeroes_the_forces_and_flushes_the_stats(tmp_path):
    log, stats = tmp_path / "forces.txt", tmp_path / "stats.json"
    env = {**os.environ, "CKC_FORCE_LOG": str(log), "PYTHONPATH": os.pathsep.join([str(ROOT / "tests"),
                                                                                  os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen([sys.executable, "-m", "ckc_fmu", "robot-server", "--port", "0", "--quiet",
                             "--backend", "test_hardware_envelope:RecordingDriver", "--stats", str(stats)],
                            stdout=subprocess.PIPE, text=True, env=env)
    try:
        line = proc.stdout.readline()
        port = int(line.split("listening on 127.0.0.1:")[1].split()[0])
        with RobotClient("127.0.0.1", port, timeout=2.0, mode="realtime", watchdog=30.0) as c:
            c.exchange(0, 1e-3, -7.0, -6.0)
            assert log.read_text().splitlines()[-1] == "-7.0 -6.0"        # the robot is pushing
            proc.send_signal(signal.SIGTERM)
            assert proc.wait(10) == 0
            c.sock.settimeout(30.0)
            head, err = P.decode(c.sock.recv(2048))
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)
    assert head.type == P.MsgType.ERROR and err.code == P.ErrorCode.SHUTDOWN
    assert log.read_text().splitlines()[-1] == "0.0 0.0"
    st = json.loads(stats.read_text())
    assert st["forces"] == [0.0, 0.0] and st["commands"] == 1 and st["backend"] == "recording/ideal"
