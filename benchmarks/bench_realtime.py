"""Benchmark: the hardware-backed line in real time at a 1 ms step over loopback.

Runs, measured in one invocation, as a user would:

1. ``ckc-fmu run scenarios/line_hardware.toml --with-server --realtime --set plant.timing=realtime``
   for ``--stop`` seconds (default 10): the master paces the steps to the wall clock, the
   emulator (ideal profile) runs against the wall clock; prints the deadline-miss rate
   (target below 1 % on a 2-core machine) and the step latency p50 / p99 / max from
   ``metrics.json``;
2. ``line.toml`` (CkcPlant in process) paced the same way: the baseline miss rate of this
   machine without the network hop (other load on the machine shows here too);
3. the hardware scenario in lock-step without pacing, and ``line.toml``: the real-time
   factor of each and their ratio = the cost of the network hop per step.

Not a test: nothing is asserted. Usage: ``python benchmarks/bench_realtime.py [--stop 10]``.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run(scenario: str, out: Path, *args: str) -> dict:
    cmd = [sys.executable, "-m", "ckc_fmu", "run", str(ROOT / "scenarios" / scenario), "--out", str(out),
           "--no-plots", "--quiet", *args]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=ROOT,
                       env={**os.environ, "PYTHONUNBUFFERED": "1"})
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stderr}")
    return json.loads((out / "metrics.json").read_text())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=10.0, help="simulated (= wall) seconds of the real-time run")
    ap.add_argument("--step", type=float, default=1e-3, help="communication step [s]")
    a = ap.parse_args()
    common = ("--stop", f"{a.stop:g}", "--step", f"{a.step:g}")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        rt = run("line_hardware.toml", tmp / "rt", "--with-server", "--realtime", "--set", "plant.timing=realtime",
                 *common)
        base = run("line.toml", tmp / "base", "--realtime", *common)
        ls = run("line_hardware.toml", tmp / "ls", "--with-server", *common)
        sim = run("line.toml", tmp / "sim", *common)
    tm = rt["timing"]
    steps = tm["steps"]
    miss = tm["deadline_misses"]
    print(f"cpu count: {os.cpu_count()}")
    print(f"real time, {a.step * 1e3:g} ms step, {a.stop:g} s, loopback, ideal emulator in real-time mode:")
    print(f"  deadline misses     {miss} of {steps} steps = {100.0 * miss / steps:.3f} %  (target < 1 %)")
    print(f"  step latency        p50 {tm['step_latency_p50_s'] * 1e6:.0f} us, p99 {tm['step_latency_p99_s'] * 1e6:.0f} us, "
          f"max {tm['step_latency_max_s'] * 1e6:.0f} us")
    print(f"  wall time           {rt['wall_time_s']:.3f} s for {a.stop:g} s simulated")
    srv = rt.get("robot_server", {})
    print(f"  server              {srv.get('commands')} commands, {srv.get('duplicate')} duplicates, "
          f"{srv.get('watchdog_trips')} watchdog trips")
    bt = base["timing"]
    print("baseline, line.toml (CkcPlant in process) paced the same way:")
    print(f"  deadline misses     {bt['deadline_misses']} of {bt['steps']} steps = "
          f"{100.0 * bt['deadline_misses'] / bt['steps']:.3f} %")
    print(f"  step latency        p50 {bt['step_latency_p50_s'] * 1e6:.0f} us, p99 {bt['step_latency_p99_s'] * 1e6:.0f} us, "
          f"max {bt['step_latency_max_s'] * 1e6:.0f} us")
    print(f"load average (1, 5, 15 min) after the runs: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print("unpaced (as fast as possible):")
    print(f"  HardwarePlant lock-step  {ls['real_time_factor']:.2f}x real time")
    print(f"  CkcPlant in process      {sim['real_time_factor']:.2f}x real time")
    print(f"  ratio                    {sim['real_time_factor'] / ls['real_time_factor']:.1f}x "
          f"(cost of one UDP round trip per step)")


if __name__ == "__main__":
    main()
