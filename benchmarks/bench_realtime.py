"""Benchmark: the hardware-backed line in real time at a 1 ms step over loopback, with and
without real-time priority, quiet and against a competing CPU-bound process; and the cost of
the link's authentication per round trip.

Runs, measured in one invocation, as a user would:

1. ``ckc-fmu run scenarios/line_hardware.toml --with-server --realtime --set plant.timing=realtime``
   for ``--stop`` seconds (default 10): the master paces the steps to the wall clock, the
   emulator (ideal profile) runs against the wall clock; deadline-miss rate and step latency
   p50 / p99 / max from ``metrics.json``, beside the hypervisor's steal time over the run
   (/proc/stat) and the involuntary context switches of the run and its server. Three
   configurations: no priority; ``--rt-priority N`` (SCHED_FIFO and locked memory for the
   master, passed on to the server); the same with the master pinned to CPU 0 and the server
   to CPU 1 (``--cpus 0 --server-arg=--cpus=1``); each on the quiet machine and with one
   CPU-bound process competing (started before the run and stopped after it by this
   benchmark, bounded in time);
2. ``line.toml`` (CkcPlant in process) paced the same way: the baseline miss rate of this
   machine without the network hop;
3. the hardware scenario in lock-step without pacing, and ``line.toml``: the real-time
   factor of each and their ratio = the cost of the network hop per step;
4. ``cyclictest`` (Debian's rt-tests: ``apt-get install rt-tests``) at the same rate (one
   wake-up per step) and priority (SCHED_OTHER for the "no priority" runs, SCHED_FIFO
   ``--priority`` with locked memory for the others), for the same time, interleaved with
   our runs, quiet and against the same competitor: the machine's own wake-up latency
   (p50 / p99 / p99.9 / max from its histogram) and the wake-ups late by more than our loop's
   slack (the step minus our median step latency) and by a whole step, beside our deadline
   misses, each with the load average and steal over its run. Where cyclictest cannot run
   (not installed, no permission for SCHED_FIFO) the benchmark says why and goes on;
5. the round trip of one lock-step exchange with a keyed and an unkeyed ``robot-server``
   (alternating blocks; median and best block), and the codec with and without the HMAC
   alone (encode + decode of COMMAND and SAMPLE, no network): the cost of authentication.

Not a test: nothing is asserted. Usage: ``python benchmarks/bench_realtime.py [--stop 10]
[--priority 50] [--repeat 2] [--exchanges 250] [--no-cyclictest]``.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

from machine import cpu_ticks, steal_percent

ROOT = Path(__file__).resolve().parents[1]


def run(scenario: str, out: Path, *args: str) -> dict:
    """One ``ckc-fmu run`` of ``scenario``; its metrics.json plus the steal time and the
    involuntary context switches of the run and its server over the run (``_steal_pct``, ``_preempted``)."""
    cmd = [sys.executable, "-m", "ckc_fmu", "run", str(ROOT / "scenarios" / scenario), "--out", str(out),
           "--no-plots", "--quiet", *args]
    ticks, preempted = cpu_ticks(), resource.getrusage(resource.RUSAGE_CHILDREN).ru_nivcsw
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=ROOT,
                       env={**os.environ, "PYTHONUNBUFFERED": "1"})
    steal = steal_percent(ticks, cpu_ticks())
    preempted = resource.getrusage(resource.RUSAGE_CHILDREN).ru_nivcsw - preempted
    metrics = out / "metrics.json"
    if r.returncode != 0 and not (r.returncode == 1 and metrics.exists()):
        raise SystemExit(f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stderr}")
    for line in r.stderr.splitlines():
        if "warning" in line:
            print(f"  ({line.strip()})")
    m = json.loads(metrics.read_text())
    if r.returncode:                    # e.g. a safety stop when a loaded machine lets the loop diverge
        m["stopped"] = next((ln for ln in r.stderr.splitlines() if "run failed" in ln), "run failed")
    m["_steal_pct"], m["_preempted"], m["_load"] = steal, preempted, os.getloadavg()[0]
    return m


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
    print(f"  {label:<40} misses {tm['deadline_misses']:>5} of {tm['steps']} = {miss:6.3f} %   latency p50 "
          f"{tm['step_latency_p50_s'] * 1e6:4.0f} us, p99 {tm['step_latency_p99_s'] * 1e6:5.0f} us, "
          f"max {tm['step_latency_max_s'] * 1e6:6.0f} us   steal {m['_steal_pct']:4.1f} %, "
          f"{m['_preempted']} preemptions, load {m['_load']:.2f}")
    if "stopped" in m:
        why = m["stopped"]
        print(f"  {'':<40} the run did not complete: {why[why.find('safety stop'):][:110] if 'safety stop' in why else why[:110]}")
    return miss

def percentile_of_histogram(hist: dict[int, int], q: float) -> int:
    """The q-th percentile [us] of a latency histogram {latency in us: count}."""
    total = sum(hist.values())
    need, seen = q / 100.0 * total, 0
    for lat in sorted(hist):
        seen += hist[lat]
        if seen >= need:
            return lat
    return max(hist) if hist else 0


def cyclictest(priority: int, interval_us: int, seconds: float, tmp: Path) -> dict | str:
    """One ``cyclictest`` thread at ``priority`` (0: SCHED_OTHER, else SCHED_FIFO with locked
    memory) waking every ``interval_us`` for ``seconds``: its latency histogram [us] and the
    load and steal over the run; or why it could not run."""
    json_path = tmp / f"cyclictest_{priority}_{time.monotonic_ns()}.json"
    cmd = ["cyclictest", "-q", "-i", str(interval_us), "-D", f"{max(1, int(round(seconds)))}",
           "-h", "100000", "--histfile=/dev/null", f"--json={json_path}"]
    cmd += ["-m", "-p", str(priority), "--policy=fifo"] if priority > 0 else ["-p", "0", "--policy=other"]
    ticks = cpu_ticks()
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=seconds + 60)
    except FileNotFoundError:
        return "cyclictest not found (Debian: apt-get install rt-tests)"
    except subprocess.TimeoutExpired:
        return f"cyclictest did not end within {seconds + 60:g} s"
    steal = steal_percent(ticks, cpu_ticks())
    if r.returncode != 0 or not json_path.exists():
        why = (r.stderr or r.stdout).strip().splitlines()
        return f"cyclictest failed (exit {r.returncode}): {why[-1] if why else 'no output'}"
    thread = json.loads(json_path.read_text())["thread"]
    hist: dict[int, int] = {}
    for th in thread.values():
        for lat, n in th["histogram"].items():
            hist[int(lat)] = hist.get(int(lat), 0) + int(n)
    return {"hist": hist, "cycles": sum(hist.values()), "max": max(int(th["max"]) for th in thread.values()),
            "steal": steal, "load": os.getloadavg()[0]}


def show_cyclictest(label: str, ct: dict | str, slack_us: float, step_us: int) -> None:
    if isinstance(ct, str):
        print(f"  {label:<40} skipped: {ct}")
        return
    hist, n = ct["hist"], ct["cycles"]
    late_slack = sum(c for lat, c in hist.items() if lat > slack_us)
    late_step = sum(c for lat, c in hist.items() if lat > step_us)
    p = {q: percentile_of_histogram(hist, q) for q in (50, 99, 99.9)}
    print(f"  {label:<40} wake-up latency p50 {p[50]:4d} us, p99 {p[99]:5d} us, p99.9 {p[99.9]:5d} us, "
          f"max {ct['max']:6d} us; late > slack {slack_us:.0f} us: {late_slack} = {100.0 * late_slack / n:6.3f} %, "
          f"> {step_us} us: {late_step} = {100.0 * late_step / n:6.3f} % of {n}   steal {ct['steal']:4.1f} %, "
          f"load {ct['load']:.2f}")


def configurations(priority: int) -> dict[str, tuple[str, ...]]:
    """The real-time configurations by name: the extra ``ckc-fmu run`` arguments of each."""
    configs = {"no priority": (), f"priority {priority}": ("--rt-priority", str(priority))}
    if (os.cpu_count() or 1) >= 2:   # the master on CPU 0, the server it starts on CPU 1
        configs[f"priority {priority}, pinned apart"] = ("--rt-priority", str(priority), "--cpus", "0",
                                                         "--server-arg=--cpus=1")
    return configs


def realtime_matrix(tmp: Path, common: tuple, priority: int, stop: float, repeat: int,
                    with_cyclictest: bool = True) -> None:
    rt = ("--with-server", "--realtime", "--set", "plant.timing=realtime", *common)
    configs = configurations(priority)
    step_us = int(round(float(common[3]) * 1e6))
    cyclic = {"cyclictest, no priority": 0, f"cyclictest, priority {priority}": priority} if with_cyclictest else {}
    print(f"real time, {common[3]} s step, {stop:g} s, loopback, ideal emulator in real-time mode "
          f"({repeat} interleaved repetitions of each configuration; steal = CPU time the hypervisor "
          f"gave to other guests during the run, preemptions = involuntary context switches of the run "
          f"and its server):")
    pooled: dict[str, list] = {}
    ct_pooled: dict[str, dict] = {}
    p50s: list[float] = []          # our median step latencies: the slack of the loop is the step less them
    for rep in range(repeat):
        for competing in (False, True):
            for cname, extra in configs.items():
                name = f"{'competing' if competing else 'quiet'}, {cname}"
                out = tmp / f"{name.replace(', ', '_').replace(' ', '-')}_{rep}"
                if competing:
                    with competitor(stop + 60.0):
                        m = run("line_hardware.toml", out, *rt, *extra)
                else:
                    m = run("line_hardware.toml", out, *rt, *extra)
                show(f"{name} #{rep + 1}", m)
                tot = pooled.setdefault(name, [0, 0, []])
                tot[0] += m["timing"]["deadline_misses"]
                tot[1] += m["timing"]["steps"]
                tot[2].append(m["timing"]["step_latency_p99_s"])
                p50s.append(m["timing"]["step_latency_p50_s"])
            for cname, prio in cyclic.items():   # the machine's own, same rate, priority and condition
                name = f"{'competing' if competing else 'quiet'}, {cname}"
                slack_us = step_us - 1e6 * statistics.median(p50s)
                if competing:
                    with competitor(stop + 60.0):
                        ct = cyclictest(prio, step_us, stop, tmp)
                else:
                    ct = cyclictest(prio, step_us, stop, tmp)
                show_cyclictest(f"{name} #{rep + 1}", ct, slack_us, step_us)
                if isinstance(ct, dict):
                    agg = ct_pooled.setdefault(name, {"hist": {}, "max": 0})
                    for lat, c in ct["hist"].items():
                        agg["hist"][lat] = agg["hist"].get(lat, 0) + c
                    agg["max"] = max(agg["max"], ct["max"])
                elif "not found" in ct:
                    cyclic = {}            # said why once; the rest of the matrix goes on without it
                else:
                    cyclic = {k: v for k, v in cyclic.items() if k != cname}
    print("  all repetitions pooled:")
    for name, (misses, steps, p99) in pooled.items():
        print(f"    {name:<40} {100.0 * misses / steps:7.3f} % misses, p99 per run "
              f"{', '.join(f'{x * 1e6:.0f}' for x in p99)} us")
    slack_us = step_us - 1e6 * statistics.median(p50s) if p50s else step_us
    for name, agg in ct_pooled.items():
        hist, n = agg["hist"], sum(agg["hist"].values())
        late = sum(c for lat, c in hist.items() if lat > slack_us)
        print(f"    {name:<40} {100.0 * late / n:7.3f} % wake-ups late by more than our slack ({slack_us:.0f} us), "
              f"p99 {percentile_of_histogram(hist, 99)} us, p99.9 {percentile_of_histogram(hist, 99.9)} us, "
              f"max {agg['max']} us (the machine's own, {n} wake-ups)")
    base = run("line.toml", tmp / "base", "--realtime", *common)
    print("baseline, line.toml (CkcPlant in process) paced the same way, no priority:")
    show("quiet, no priority", base)


def _server(key_file: str | None):
    cmd = [sys.executable, "-m", "ckc_fmu", "robot-server", "--port", "0", "--quiet", *SERVER_CPU]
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


#: the client and both servers on CPU 1: the same placement for both configurations, so that
#: the comparison is not one of where the scheduler happened to put each process
SERVER_CPU = ("--cpus", "1") if (os.cpu_count() or 1) >= 2 else ()


def network_round_trips(exchanges: int, rounds: int) -> tuple[list, list]:
    """Mean time of one lock-step exchange [s] per block, without and with a key, blocks alternating (ABBA)."""
    from ckc_fmu.hardware import auth
    from ckc_fmu.hardware.client import RobotClient
    with tempfile.TemporaryDirectory() as tmp:
        key_file = os.path.join(tmp, "bench.key")
        Path(key_file).write_text(os.urandom(32).hex())
        os.chmod(key_file, 0o600)   # the server warns about a key others may read
        procs = [_server(None), _server(key_file)]
        try:
            clients = [RobotClient("127.0.0.1", procs[0][1]),
                       RobotClient("127.0.0.1", procs[1][1], key=auth.load_key(key_file))]
            for c in clients:
                c.connect()
                _block(c, 0, 200)                                        # warm up
            means = [[], []]
            for r in range(rounds):
                for i in ((0, 1) if r % 2 == 0 else (1, 0)):
                    means[i].append(_block(clients[i], 200 + r * exchanges, exchanges))
            for c in clients:
                c.close()
        finally:
            for proc, _ in procs:
                proc.terminate()
                proc.wait(5)
    return means[0], means[1]


def codec_round_trip(key, n: int = 20000) -> float:
    """CPU time [s] of the four codec calls of one round trip (encode and decode COMMAND and SAMPLE)."""
    from ckc_fmu.hardware import protocol as P
    sample = P.Sample(1, 1e-3, 0.838, 0.859, 0.0, 0.0, 0.344, -0.764, -5.5, -4.5, (0,) * 8)
    t0 = time.perf_counter()
    for seq in range(n):
        P.decode(P.encode_command(7, seq, 0.0, 1, 1e-3, -5.5, -4.5, key), key)
        P.decode(P.encode_sample(7, seq, 1e-3, 0, sample, key), key)
    return (time.perf_counter() - t0) / n


def hmac_cost(exchanges: int, rounds: int = 20) -> None:
    before = os.sched_getaffinity(0)
    if SERVER_CPU:
        os.sched_setaffinity(0, {1})
    try:
        plain_blocks, keyed_blocks = network_round_trips(exchanges, rounds)
    finally:
        os.sched_setaffinity(0, before)
    key = os.urandom(32)
    codec = [codec_round_trip(k, 5000) for _ in range(5) for k in (None, key)]
    codec_plain, codec_keyed = min(codec[0::2]), min(codec[1::2])
    extra = codec_keyed - codec_plain
    print(f"authentication, lock-step round trip over loopback ({rounds} alternating blocks of {exchanges}"
          f"{', client and servers on CPU 1' if SERVER_CPU else ''}):")
    for name, pick in (("median", statistics.median), ("best", min)):
        plain, keyed = pick(plain_blocks), pick(keyed_blocks)
        print(f"  {name + ' block':<13} without key {plain * 1e6:6.1f} us, with key {keyed * 1e6:6.1f} us per round trip: "
              f"ratio {keyed / plain:.3f} ({100.0 * (keyed - plain) / plain:+.1f} %)")
    plain = min(plain_blocks)
    print(f"  codec alone   {codec_plain * 1e6:.1f} us without, {codec_keyed * 1e6:.1f} us with key per round trip "
          f"(encode + decode of COMMAND and SAMPLE, best of 5): the HMAC adds {extra * 1e6:.1f} us = "
          f"{100.0 * extra / plain:.1f} % of the best unkeyed round trip")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=10.0, help="simulated (= wall) seconds of each real-time run")
    ap.add_argument("--step", type=float, default=1e-3, help="communication step [s]")
    ap.add_argument("--priority", type=int, default=50, help="SCHED_FIFO priority of the 'with priority' runs")
    ap.add_argument("--repeat", type=int, default=2, help="interleaved repetitions of each real-time configuration")
    ap.add_argument("--exchanges", type=int, default=250, help="round trips per block of the HMAC measurement")
    ap.add_argument("--no-cyclictest", action="store_true", help="leave out the cyclictest runs")
    a = ap.parse_args()
    common = ("--stop", f"{a.stop:g}", "--step", f"{a.step:g}")
    print(f"cpu count: {os.cpu_count()}, load average (1, 5, 15 min) before: "
          f"{', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        realtime_matrix(tmp, common, a.priority, a.stop, a.repeat, with_cyclictest=not a.no_cyclictest)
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
