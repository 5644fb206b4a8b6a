"""Benchmark: the hardware-backed line in real time at a 1 ms step over loopback, with and
without real-time priority, quiet and against a competing CPU-bound process; and the cost of
the link's authentication per round trip.

Runs, measured in one invocation, as a user would:

1. ``ckc-fmu run scenarios/line_hardware.toml --with-server --realtime --set plant.timing=realtime``
   for ``--stop`` seconds (default 10): the master paces the steps to the wall clock, the
   emulator (ideal profile) runs against the wall clock; deadline-miss rate and step latency
   p50 / p99 / max from ``metrics.json``. Four times: without and with real-time priority
   (the master's process through ``ckc_fmu.hardware.realtime.apply_rt_priority``, the server
   with ``--rt-priority``), each on the quiet machine and with one CPU-bound process competing
   (started before the run and stopped after it by this benchmark, bounded in time);
2. ``line.toml`` (CkcPlant in process) paced the same way: the baseline miss rate of this
   machine without the network hop;
3. the hardware scenario in lock-step without pacing, and ``line.toml``: the real-time
   factor of each and their ratio = the cost of the network hop per step;
4. the round trip of one lock-step exchange with a keyed and an unkeyed ``robot-server``
   (alternating blocks), and the HMAC computations alone: the cost of authentication.

Not a test: nothing is asserted. Usage: ``python benchmarks/bench_realtime.py [--stop 10]
[--priority 50] [--exchanges 2000]``.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_WITH_PRIORITY = ("import sys\nfrom ckc_fmu.hardware.realtime import apply_rt_priority\n"
                  "for w in apply_rt_priority(int(sys.argv[1])): print('warning:', w, file=sys.stderr)\n"
                  "from ckc_fmu.cli import main\nsys.exit(main(sys.argv[2:]))")


def run(scenario: str, out: Path, *args: str, priority: int = 0) -> dict:
    head = [sys.executable, "-c", _WITH_PRIORITY, str(priority)] if priority else [sys.executable, "-m", "ckc_fmu"]
    if priority and "--with-server" in args:
        args = (*args, f"--server-arg=--rt-priority={priority}")
    cmd = [*head, "run", str(ROOT / "scenarios" / scenario), "--out", str(out), "--no-plots", "--quiet", *args]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=ROOT,
                       env={**os.environ, "PYTHONUNBUFFERED": "1"})
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stderr}")
    for line in r.stderr.splitlines():
        if "warning" in line:
            print(f"  ({line.strip()})")
    return json.loads((out / "metrics.json").read_text())


@contextmanager
def competitor(seconds: float):
    """One CPU-bound process (a busy loop that ends by itself after ``seconds``), stopped on exit."""
    code = f"import time\nend = time.monotonic() + {seconds:g}\nwhile time.monotonic() < end:\n    pass\n"
    proc = subprocess.Popen([sys.executable, "-c", code])
    try:
        time.sleep(0.2)
        yield proc
    finally:
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


def timing(m: dict) -> tuple[float, dict]:
    tm = m["timing"]
    return 100.0 * tm["deadline_misses"] / tm["steps"], tm


def show(label: str, m: dict) -> float:
    miss, tm = timing(m)
    print(f"  {label:<34} misses {tm['deadline_misses']:>5} of {tm['steps']} = {miss:6.3f} %   latency p50 "
          f"{tm['step_latency_p50_s'] * 1e6:4.0f} us, p99 {tm['step_latency_p99_s'] * 1e6:5.0f} us, "
          f"max {tm['step_latency_max_s'] * 1e6:6.0f} us")
    return miss


def realtime_matrix(tmp: Path, common: tuple, priority: int, stop: float) -> None:
    rt = ("--with-server", "--realtime", "--set", "plant.timing=realtime", *common)
    print(f"real time, {common[3]} s step, {stop:g} s, loopback, ideal emulator in real-time mode:")
    res = {}
    for competing in (False, True):
        for prio in (0, priority):
            name = f"{'competing' if competing else 'quiet'}, {'priority ' + str(prio) if prio else 'no priority'}"
            if competing:
                with competitor(stop + 60.0):
                    m = run("line_hardware.toml", tmp / name.replace(", ", "_"), *rt, priority=prio)
            else:
                m = run("line_hardware.toml", tmp / name.replace(", ", "_"), *rt, priority=prio)
            res[name] = show(name, m)
    for load in ("quiet", "competing"):
        a, b = res[f"{load}, no priority"], res[f"{load}, priority {priority}"]
        print(f"  {load}: miss rate without / with priority = {a:.3f} % / {b:.3f} %"
              + (f" = {a / b:.1f}x" if b > 0 else " (no miss with priority)"))
    base = run("line.toml", tmp / "base", "--realtime", *common)
    print("baseline, line.toml (CkcPlant in process) paced the same way, no priority:")
    show("quiet, no priority", base)


def _server(key_file: str | None):
    cmd = [sys.executable, "-m", "ckc_fmu", "robot-server", "--port", "0", "--quiet"]
    if key_file:
        cmd += ["--key-file", key_file]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    return proc, int(line.split("listening on 127.0.0.1:")[1].split()[0])


def _block(client, k0: int, n: int) -> float:
    t0 = time.perf_counter()
    for k in range(k0, k0 + n):
        client.exchange(k, 1e-3, -5.5, -4.5)
    return (time.perf_counter() - t0) / n


def hmac_cost(exchanges: int, rounds: int = 5) -> None:
    from ckc_fmu.hardware import auth
    from ckc_fmu.hardware.client import RobotClient
    with tempfile.TemporaryDirectory() as tmp:
        key_file = os.path.join(tmp, "bench.key")
        Path(key_file).write_text(os.urandom(32).hex())
        key = auth.load_key(key_file)
        procs = [_server(None), _server(key_file)]
        try:
            clients = [RobotClient("127.0.0.1", procs[0][1], timeout=2.0),
                       RobotClient("127.0.0.1", procs[1][1], timeout=2.0, key=key)]
            for c in clients:
                c.connect()
                _block(c, 0, 200)                                        # warm up
            means = [[], []]
            for r in range(rounds):
                for i, c in enumerate(clients):
                    means[i].append(_block(c, 200 + r * exchanges, exchanges))
            for c in clients:
                c.close()
        finally:
            for proc, _ in procs:
                proc.terminate()
                proc.wait(5)
    plain, keyed = statistics.median(means[0]), statistics.median(means[1])
    msg = os.urandom(76)
    n = 20000
    t0 = time.perf_counter()
    for _ in range(n):
        auth.verify(key, msg, auth.tag(key, msg))
    per_pair = (time.perf_counter() - t0) / n
    print(f"authentication, lock-step round trip over loopback ({rounds} alternating blocks of {exchanges}, medians):")
    print(f"  without key   {plain * 1e6:7.1f} us per round trip")
    print(f"  with key      {keyed * 1e6:7.1f} us per round trip")
    print(f"  ratio         {keyed / plain:.3f}  (HMAC cost {100.0 * (keyed - plain) / plain:+.1f} % of the round trip)")
    print(f"  HMAC alone    {2 * per_pair * 1e6:.1f} us per round trip (2 tags + 2 verifications of "
          f"{len(msg)}-byte datagrams)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=10.0, help="simulated (= wall) seconds of each real-time run")
    ap.add_argument("--step", type=float, default=1e-3, help="communication step [s]")
    ap.add_argument("--priority", type=int, default=50, help="SCHED_FIFO priority of the 'with priority' runs")
    ap.add_argument("--exchanges", type=int, default=2000, help="round trips per block of the HMAC measurement")
    a = ap.parse_args()
    common = ("--stop", f"{a.stop:g}", "--step", f"{a.step:g}")
    print(f"cpu count: {os.cpu_count()}, load average (1, 5, 15 min) before: "
          f"{', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        realtime_matrix(tmp, common, a.priority, a.stop)
        ls = run("line_hardware.toml", tmp / "ls", "--with-server", *common)
        sim = run("line.toml", tmp / "sim", *common)
    print(f"load average (1, 5, 15 min) after the runs: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print("unpaced (as fast as possible):")
    print(f"  HardwarePlant lock-step  {ls['real_time_factor']:.2f}x real time")
    print(f"  CkcPlant in process      {sim['real_time_factor']:.2f}x real time")
    print(f"  ratio                    {sim['real_time_factor'] / ls['real_time_factor']:.1f}x "
          f"(cost of one UDP round trip per step)")
    hmac_cost(a.exchanges)


if __name__ == "__main__":
    main()
