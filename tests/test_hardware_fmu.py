"""The HardwarePlant FMU and the swap: through fmpy directly and through ``ckc-fmu run``.

Every wait is bounded (subprocess time-outs, the client's retry policy, the watchdog)."""
import json
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from ckc_fmu.core.dynamics import gravity
from ckc_fmu.hardware.emulator import make_emulator
from ckc_fmu.hardware.config import ServerConfig
from ckc_fmu.hardware.server import RobotServer
from ckc_fmu.core.params import REPORT
from conftest import ROOT, free_port, run_cli
from fmu_driver import FmuFailure, Instance
from test_hardware_server import wait_for

SC = ROOT / "scenarios"




def read_results(path: Path):
    with open(path) as fh:
        names = fh.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {n: data[:, i] for i, n in enumerate(names)}


class ThreadServer:
    """An in-process server; after answering ``die_after`` steps it closes its socket without a word (a kill)."""

    def __init__(self, driver=None, die_after=None, **kw):
        self.driver = driver or make_emulator("ideal")
        self.srv = RobotServer(self.driver, ServerConfig(port=0, **kw)).open()
        self.port = self.srv.address[1]
        self.die_after = die_after
        self.done = threading.Event()
        self.th = threading.Thread(target=self._loop, daemon=True)
        self.th.start()

    def _loop(self):
        end = time.monotonic() + 60.0
        handle, self.dead = self.srv.handle, False

        def handle_then_maybe_die(data, addr):
            # checked after every datagram, not every pass of the loop (which reads up to 64): the
            # server dies right after answering step die_after - 1, however fast the client is
            if self.dead:
                return
            handle(data, addr)
            s = self.srv.session
            if self.die_after is not None and s is not None and s.last_k + 1 >= self.die_after:
                self.dead = True
                self.srv.sock.close()           # gone: no SHUTDOWN message, like a SIGKILL
        self.srv.handle = handle_then_maybe_die
        while not self.done.is_set() and not self.dead and time.monotonic() < end:
            self.srv.tick()
        if not self.dead:
            self.srv.close()

    def stop(self):
        self.done.set()
        self.th.join(5.0)


# ------------------------------------------------------------------------------------------
# through fmpy

def test_fmu_reproduces_the_server_and_fails_on_a_watchdog_trip(built_fmus):
    emu = make_emulator("ideal")
    server = ThreadServer(emu, watchdog=0.2)
    g = gravity(REPORT.home_l1, REPORT.home_l2, REPORT)
    try:
        fmu = Instance(built_fmus["HardwarePlant"], "plant", port=server.port, timeout=0.5)
        try:
            assert fmu.get("l1", "l2") == [REPORT.home_l1, REPORT.home_l2]
            assert any("session with robot server" in m and "lockstep" in m for _, m in fmu.log)
            fmu.set(F1=g[0], F2=g[1])
            for _ in range(20):
                fmu.step(1e-3)
            l1, l2 = fmu.get("l1", "l2")
            assert abs(l1 - REPORT.home_l1) < 1e-12 and abs(l2 - REPORT.home_l2) < 1e-12
            assert (emu.f1, emu.f2) == g
            # the master stalls past the watchdog: the emulated robot stops pushing
            wait_for(lambda: (emu.f1, emu.f2) == (0.0, 0.0), what="the watchdog trip")
            with pytest.raises(FmuFailure) as err:
                fmu.step(1e-3)
            msg = " ".join(err.value.messages)
            assert "watchdog tripped" in msg and f"127.0.0.1:{server.port}" in msg
            assert all(np.isnan(v) for v in fmu.get("l1", "l2", "x", "y"))   # no invented values
        finally:
            fmu.close()
    finally:
        server.stop()
    assert server.srv.counters["watchdog_trips"] == 1


def test_fmu_announces_its_default_step_and_the_server_takes_the_first_commands(built_fmus):
    from ckc_fmu.core.interfaces import HARDWARE_PLANT
    server = ThreadServer()
    try:
        with Instance(built_fmus["HardwarePlant"], "plant", port=server.port, timing="realtime") as fmu:
            hello_step = server.srv.session.step
            for _ in range(3):
                fmu.step(5e-4)                      # half the emulator's 1 kHz data-acquisition period
            assert server.srv.session.step == 5e-4
            warned = [m for _, m in fmu.log if "data-acquisition period" in m]
    finally:
        server.stop()
    assert hello_step == HARDWARE_PLANT.default_experiment[2] == 1e-3   # what FMI lets the FMU know at the handshake
    assert len(warned) == 1 and "communication step 0.0005 s is shorter than the backend's data-acquisition " \
        "period 0.001 s" in warned[0]


FRESH = """
import json, sys
from fmpy import simulate_fmu
absent = []
for mod in ("ckc_fmu", "scipy"):
    try:
        __import__(mod)
    except ImportError:
        absent.append(mod)
r = simulate_fmu(sys.argv[1], stop_time=0.1, step_size=1e-3, output_interval=0.01,
                 start_values={"F1": -5.0, "F2": -4.0, "port": int(sys.argv[2])}, output=["l1", "l2"])
print(json.dumps({"absent": absent, "last": list(map(float, r[-1]))}))
"""


def test_fmu_runs_in_a_fresh_environment_under_fmpy_simulate(built_fmus, fresh_python, tmp_path):
    import subprocess
    from ckc_fmu.core.dynamics import make_rhs
    from ckc_fmu.core.integrator import advance
    (tmp_path / "run.py").write_text(FRESH)
    server = ThreadServer()
    try:
        r = subprocess.run([str(fresh_python), str(tmp_path / "run.py"), str(built_fmus["HardwarePlant"]),
                            str(server.port)], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    finally:
        server.stop()
    assert r.returncode == 0, r.stderr[-2000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["absent"] == ["ckc_fmu", "scipy"]
    rhs, z = make_rhs(REPORT), (REPORT.home_l1, REPORT.home_l2, 0.0, 0.0)
    for _ in range(100):
        z = advance(rhs, z, -5.0, -4.0, 1e-3, 1e-3)
    assert out["last"][0] == pytest.approx(0.1) and out["last"][1:] == [z[0], z[1]]


def test_fmu_without_server_fails_at_initialization_naming_the_address(built_fmus):
    port = free_port()
    with Instance(built_fmus["HardwarePlant"], "plant", initialize=False, port=port, timeout=0.3,
                  retries=1) as fmu:
        t0 = time.monotonic()                  # the session opens here (not while the FMU loads)
        with pytest.raises(FmuFailure) as init:
            fmu.call("exitInitializationMode")
        assert init.value.status == 3          # fmi2Error
        assert time.monotonic() - t0 < 2.0     # retry policy: 2 attempts of 0.3 s at most
        assert any(f"127.0.0.1:{port}" in m and "no robot server" in m for m in fmu.errors())
        with pytest.raises(FmuFailure) as err:           # the glue refuses every step after the error
            fmu.step(1e-3)
        assert any(f"127.0.0.1:{port}" in m for m in err.value.messages)
        assert all(np.isnan(v) for v in fmu.get("l1", "l2"))


def test_fmu_rejects_an_unknown_timing_mode(built_fmus):
    with Instance(built_fmus["HardwarePlant"], "plant", initialize=False, port=50870, timing="sometimes") as fmu:
        with pytest.raises(FmuFailure):
            fmu.call("exitInitializationMode")
        assert any("timing mode 'sometimes'" in m for m in fmu.errors())


# ------------------------------------------------------------------------------------------
# through the command line

def test_hardware_scenarios_differ_from_their_twins_only_in_the_plant():
    import tomllib
    for name in ("line", "sinusoid", "circle"):
        sim = tomllib.loads((SC / f"{name}.toml").read_text())
        hw = tomllib.loads((SC / f"{name}_hardware.toml").read_text())
        assert hw["components"]["plant"]["fmu"] == "HardwarePlant"
        assert sim["components"]["plant"]["fmu"] == "CkcPlant"
        for d in (sim, hw):
            del d["components"]["plant"], d["name"], d["description"]
        assert sim == hw, name


def test_swap_changes_nothing_line_against_the_ideal_emulator_in_lockstep(tmp_path):
    sim = run_cli("run", str(SC / "line.toml"), "--out", str(tmp_path / "sim"), "--no-plots", "--quiet",
                  timeout=120)
    assert sim.returncode == 0, sim.stderr
    hw = run_cli("run", str(SC / "line_hardware.toml"), "--with-server", "--out", str(tmp_path / "hw"),
                 "--no-plots", "--quiet", timeout=120)
    assert hw.returncode == 0, hw.stderr
    a, b = read_results(tmp_path / "sim" / "results.csv"), read_results(tmp_path / "hw" / "results.csv")
    assert len(a["time"]) == len(b["time"]) == 8001 and np.array_equal(a["time"], b["time"])
    for v in ("x", "y", "l1", "l2"):
        assert np.max(np.abs(a[f"plant.{v}"] - b[f"plant.{v}"])) < 1e-5      # 0.01 mm over the whole run
    assert np.max(np.abs(a["controller.F1"] - b["controller.F1"])) < 1e-6
    m = json.loads((tmp_path / "hw" / "metrics.json").read_text())
    srv = m["robot_server"]
    # 8000 steps; a reply later than the 20 ms attempt time on a loaded machine makes a retransmission,
    # which the server answers as a duplicate without advancing
    assert m["completed"] and srv["commands"] >= 8000 and srv["commands"] - srv["duplicate"] <= 8000
    assert srv["watchdog_trips"] == 0 and srv["faults"] == 0


def test_no_server_running_exits_1_naming_the_address(tmp_path):
    port = free_port()
    t0 = time.monotonic()
    r = run_cli("run", str(SC / "line_hardware.toml"), "--set", f"plant.port={port}", "--set", "plant.timeout=0.5",
                "--out", str(tmp_path), "--no-plots", "--quiet", timeout=60)
    assert r.returncode == 1
    assert f"127.0.0.1:{port}" in r.stderr and "Traceback" not in r.stderr
    assert time.monotonic() - t0 < 30


def test_server_killed_mid_run_exits_1_with_every_step_before_the_fault(tmp_path):
    server = ThreadServer(die_after=1500)
    try:
        r = run_cli("run", str(SC / "line_hardware.toml"), "--set", f"plant.port={server.port}",
                    "--set", "plant.timeout=0.3", "--set", "plant.retries=1", "--out", str(tmp_path),
                    "--no-plots", "--quiet", timeout=60)
    finally:
        server.stop()
    assert r.returncode == 1 and f"127.0.0.1:{server.port}" in r.stderr, r.stderr
    res = read_results(tmp_path / "results.csv")
    t = res["time"]
    assert len(t) == 1501, r.stderr
    # the server answered steps 0..1499; step 1500 (from t = 1.5 s) failed: rows t = 0 .. 1.5 s, none missing
    assert len(t) == 1501 and np.allclose(t, np.arange(1501) * 1e-3, atol=1e-12)
    assert np.all(np.isfinite(res["plant.x"]))
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["completed"] is False and "127.0.0.1" in m["error"]


def test_twenty_percent_loss_completes_identically_with_the_losses_counted(tmp_path):
    args = ("--stop", "0.5", "--no-plots", "--quiet")
    sim = run_cli("run", str(SC / "line.toml"), "--out", str(tmp_path / "sim"), *args, timeout=120)
    assert sim.returncode == 0, sim.stderr
    hw = run_cli("run", str(SC / "line_hardware.toml"), "--with-server", "--server-arg=--drop-rate=0.2",
                 "--server-arg=--seed=7", "--set", "plant.timeout=0.02", "--set", "plant.retries=20",
                 "--out", str(tmp_path / "hw"), *args, timeout=120)
    assert hw.returncode == 0, hw.stderr
    a, b = read_results(tmp_path / "sim" / "results.csv"), read_results(tmp_path / "hw" / "results.csv")
    assert np.array_equal(a["plant.x"], b["plant.x"]) and np.array_equal(a["plant.y"], b["plant.y"])
    srv = json.loads((tmp_path / "hw" / "metrics.json").read_text())["robot_server"]
    # 500 steps, each request and each reply dropped with p = 0.2: about 0.36 retransmissions per step
    assert 100 < srv["injected_drops"] < 400 and srv["duplicate"] > 30
    assert srv["replies"] >= 500 and srv["faults"] == 0


def test_realtime_run_at_1ms_for_10s_reports_latency(tmp_path):
    # the lab emulator: its drive damping keeps the loop stable through scheduling stalls on a
    # loaded machine (the ideal model's sampled loop is unstable when a step is 10 ms late)
    # a 5 s watchdog: the retry budget is half of it (2.5 s), so a scheduling stall of the server on a
    # loaded machine (measured up to 0.7 s with two CPU burners) does not end a run that measures latency
    r = run_cli("run", str(SC / "line_hardware.toml"), "--with-server", "lab", "--server-arg=--watchdog=5",
                "--realtime", "--stop", "10", "--set", "plant.timing=realtime", "--out", str(tmp_path), "--no-plots",
                "--quiet", timeout=120)
    assert r.returncode == 0, r.stderr
    m = json.loads((tmp_path / "metrics.json").read_text())
    tm = m["timing"]
    misses = tm["deadline_misses"]
    assert tm["steps"] == 10000 and isinstance(misses, int) and 0 <= misses <= tm["steps"]
    assert (misses > 0) == (tm["max_lateness_s"] > 0)  # a miss is a step that ended late
    assert tm["max_lateness_s"] >= tm["step_latency_max_s"] - tm["step_s"] - 1e-9  # a long step ends late
    assert 0 < tm["step_latency_p50_s"] <= tm["step_latency_p99_s"] <= tm["step_latency_max_s"]
    # how fast a step is (p50 against the 1 ms slot, the deadline-miss rate) depends on the load of
    # the machine: measured by benchmarks/bench_realtime.py, not asserted here
    assert m["wall_time_s"] >= 10.0 - 0.05                       # paced, not faster than real time
    assert m["robot_server"]["commands"] >= 10000 and m["robot_server"]["watchdog_trips"] == 0


# ------------------------------------------------------------------------------------------
# the shipped retry policy against loss and a flood (lock-step, the scenario's own settings)

def test_the_granted_watchdog_and_the_retry_policy_are_logged(built_fmus, tmp_path):
    key = tmp_path / "robot.key"
    key.write_text("k" * 32)
    key.chmod(0o644)
    server = ThreadServer(watchdog=0.4, key=b"k" * 32)
    try:
        with Instance(built_fmus["HardwarePlant"], "plant", port=server.port, watchdog=1e6,
                      key_file=str(key)) as fmu:
            assert server.srv.session.watchdog == 0.4
            text = [m for _, m in fmu.log]
            assert any("granted a watchdog of 0.4 s, less than the 1e+06 s asked" in m for m in text)
            assert any(f"key file {key} has mode 0644" in m for m in text)
            # the default policy under the granted 0.4 s: 20 ms per attempt, (r + 1) x 0.02 <= 0.2
            assert any("watchdog 0.4 s, 10 attempt(s) of 0.02 s per request" in m for m in text)
    finally:
        server.stop()


@pytest.mark.parametrize("drop_rate, stop", [("0.002", "8"), ("0.05", "2")])
def test_line_hardware_completes_under_loss_with_the_shipped_settings(tmp_path, drop_rate, stop):
    r = run_cli("run", str(SC / "line_hardware.toml"), "--with-server", f"--server-arg=--drop-rate={drop_rate}",
                "--server-arg=--seed=5", "--stop", stop, "--out", str(tmp_path), "--no-plots", "--quiet",
                timeout=600)
    assert r.returncode == 0, r.stderr
    m = json.loads((tmp_path / "metrics.json").read_text())
    srv = m["robot_server"]
    steps = round(float(stop) * 1000)
    assert m["completed"] and srv["watchdog_trips"] == 0 and srv["faults"] == 0
    assert srv["injected_drops"] > 0
    # every loss is made up by a retransmission: a lost COMMAND arrives again (a new command), a lost
    # SAMPLE makes the command a duplicate answered from the cache
    assert srv["commands"] > steps and srv["duplicate"] > 0
    assert len(read_results(tmp_path / "results.csv")["time"]) == steps + 1


def _flood(port, stop, counter):
    """Send garbage datagrams at 127.0.0.1:port as fast as possible until ``stop`` is set."""
    import random
    from ckc_fmu.hardware import protocol as P
    rng = random.Random(1)
    payloads = [rng.randbytes(n) for n in (1, 16, 40, 64, 120, 500)] + \
        [P.encode_command(rng.randrange(1, 2 ** 32), 1, 0.0, 0, 1e-3, 50.0, 50.0) for _ in range(4)] + \
        [P.encode_hello(1, 0.0, P.LOCKSTEP, 1e-3, key=b"x" * 16)]
    import socket
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.setblocking(False)
        n = 0
        while not stop.is_set():
            for data in payloads:
                try:
                    s.sendto(data, ("127.0.0.1", port))
                    n += 1
                except (BlockingIOError, ConnectionRefusedError):
                    pass
        counter.append(n)


def test_lockstep_run_completes_under_a_flood_of_garbage_datagrams(tmp_path):
    import subprocess
    import sys
    stats = tmp_path / "server.json"
    server = subprocess.Popen([sys.executable, "-m", "ckc_fmu", "robot-server", "--port", "0", "--quiet",
                               "--stats", str(stats)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    stop, sent = threading.Event(), []
    try:
        line = server.stdout.readline()
        assert "listening on 127.0.0.1:" in line, server.stderr.read()
        port = int(line.split("listening on 127.0.0.1:")[1].split()[0])
        flooder = threading.Thread(target=_flood, args=(port, stop, sent), daemon=True)
        flooder.start()
        t0 = time.monotonic()
        r = run_cli("run", str(SC / "line_hardware.toml"), "--set", f"plant.port={port}", "--stop", "1",
                    "--out", str(tmp_path / "o"), "--no-plots", "--quiet", timeout=600)
        wall = time.monotonic() - t0
        stop.set()
        flooder.join(30)
    finally:
        stop.set()
        server.terminate()
        server.wait(30)
    assert r.returncode == 0, r.stderr
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    st = json.loads(stats.read_text())
    assert m["completed"] and st["watchdog_trips"] == 0 and st["commands"] >= 1000 and st["sessions"] == 1
    rate = sent[0] / wall
    print(f"flood: {sent[0]} datagrams in {wall:.2f} s ({rate:.0f}/s); server judged {st['received']}, "
          f"malformed {st['malformed']}, foreign {st['foreign']}, unauthenticated {st['unauthenticated']}")
    assert st["malformed"] + st["foreign"] > 10 * st["commands"]          # the flood reached the server
