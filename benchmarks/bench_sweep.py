"""Benchmark of ``ckc-fmu sweep`` (not a test): ``python benchmarks/bench_sweep.py``.

Measured in one run on this machine, so that the ratios compare like with like:

1. **per-run overhead inside a sweep** (FMU instances reset, not re-created): the wall
   time of ``sweep.worker.run_one`` minus the master's stepping loop, for the 5 s line, in
   one process; against the overhead of a fresh ``ckc-fmu run line --stop 5 --no-plots``
   (the command's wall time minus its stepping loop, from metrics.json). Target: the
   in-sweep overhead <= 5 % of the 5 s line's simulation time.
2. **throughput**, the same sweep of ``--runs`` line runs on a LocalCluster of 2 worker
   processes against 1 (cluster start-up excluded). Target on a 2-core machine: >= 1.7x.
3. **an existing cluster**: the same sweep through a real ``dask scheduler`` and two
   ``dask worker`` processes on 127.0.0.1 against the 2-process LocalCluster: the rows
   must be the same; the overhead is printed.
"""
from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SWEEP = """scenario = "{scenario}"
name = "bench"
[experiment]
stop = {stop}
[sweep]
mode = "grid"
[sweep.parameters]
"controller.kp1" = [{values}]
"""


def write_sweep(folder: Path, runs: int, stop: float) -> Path:
    values = ", ".join(repr(2300.0 + 10.0 * i) for i in range(runs))
    path = folder / "bench.toml"
    path.write_text(SWEEP.format(scenario=ROOT / "scenarios" / "line.toml", stop=stop, values=values))
    return path


def in_sweep_overhead(sweep, prepared, repeat: int) -> tuple[float, float]:
    """(median overhead [s], median loop time [s]) of run_one after the first (reused) run."""
    from ckc_fmu.cosim import master
    from ckc_fmu.sweep import worker

    blobs = {d: p.read_bytes() for d, p in prepared.files.items()}
    loops, totals = [], []
    original = master.simulate

    def timed(*a, **k):
        r = original(*a, **k)
        loops.append(r.wall_time)
        return r

    worker.simulate = timed
    try:
        for i in range(repeat + 1):
            t0 = time.perf_counter()
            worker.run_one(0, prepared.scenarios[0], blobs, prepared.digests, False)
            totals.append(time.perf_counter() - t0)
    finally:
        worker.simulate = original
        worker.shutdown()
    over = sorted(t - l for t, l in zip(totals[1:], loops[1:]))
    return over[len(over) // 2], sorted(loops[1:])[len(loops) // 2]


def fresh_run_overhead(stop: float, out: Path) -> tuple[float, float]:
    """(overhead [s], loop time [s]) of one fresh ``ckc-fmu run line --stop STOP --no-plots``."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "ckc_fmu", "run", str(ROOT / "scenarios" / "line.toml"), "--stop",
                    str(stop), "--no-plots", "--quiet", "--out", str(out)], check=True, cwd=ROOT,
                   stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    loop = json.loads((out / "metrics.json").read_text())["wall_time_s"]
    return wall - loop, loop


def sweep_wall(sweep, prepared, out: Path, client) -> tuple[float, dict]:
    from ckc_fmu.sweep import execute
    from ckc_fmu.sweep.table import RunTable

    from ckc_fmu.sweep import worker

    out.mkdir(parents=True, exist_ok=True)
    table = RunTable(out, sweep, resume=False)
    # every worker extracts and instantiates its FMUs once, before the clock starts: a long
    # sweep pays that once per worker, which a dozen runs would overstate
    blobs = {d: p.read_bytes() for d, p in prepared.files.items()}
    warm = [client.submit(worker.run_one, 0, prepared.scenarios[0], blobs, prepared.digests, False,
                          workers=[w], pure=False, allow_other_workers=False)
            for w in client.scheduler_info()["workers"]]
    client.gather(warm)
    t0 = time.perf_counter()
    execute.execute(sweep, prepared, table, client, None, lambda *a: None)
    return time.perf_counter() - t0, table.rows


def local(sweep, prepared, out: Path, workers: int) -> tuple[float, dict]:
    from ckc_fmu.sweep import execute

    client, cluster = execute.connect(None, workers)
    try:
        return sweep_wall(sweep, prepared, out, client)
    finally:
        client.close()
        cluster.close()


def existing(sweep, prepared, out: Path) -> tuple[float, dict]:
    from ckc_fmu.sweep import execute

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    dask = str(Path(sys.executable).parent / "dask")
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    procs.append(subprocess.Popen([dask, "worker", f"tcp://127.0.0.1:{port}", "--nworkers", "2", "--nthreads", "1",
                                   "--no-dashboard", "--host", "127.0.0.1"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    try:
        client, _ = execute.connect(f"tcp://127.0.0.1:{port}", 2)
        client.wait_for_workers(2, timeout=30)
        try:
            return sweep_wall(sweep, prepared, out, client)
        finally:
            client.close()
    finally:
        for p in procs:
            p.terminate()
            p.wait(timeout=30)


def same_rows(a: dict, b: dict) -> bool:
    keys = ("status", "steps", "max_path_deviation_mm", "rms_path_deviation_mm", "velocity_ratio")
    return sorted(a) == sorted(b) and all(a[k][c] == b[k][c] for k in a for c in keys)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=12, help="runs in the throughput sweeps (default 12)")
    ap.add_argument("--stop", type=float, default=5.0, help="simulated time per run [s] (default 5)")
    ap.add_argument("--repeat", type=int, default=5, help="runs for the in-sweep overhead (median)")
    args = ap.parse_args()
    from ckc_fmu.export.build.versions import resolve_model
    from ckc_fmu.sweep import execute, spec

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        sweep = spec.load(write_sweep(tmp, args.runs, args.stop), resolve_model)
        prepared = execute.prepare(sweep, list(range(len(sweep.runs))), resolve_model)
        over_sweep, loop = in_sweep_overhead(sweep, prepared, args.repeat)
        over_fresh, loop_fresh = fresh_run_overhead(args.stop, tmp / "fresh")
        w2, rows2 = local(sweep, prepared, tmp / "l2", 2)
        w1, rows1 = local(sweep, prepared, tmp / "l1", 1)
        we, rowse = existing(sweep, prepared, tmp / "ex")
    print(f"line, {args.stop:g} s simulated per run; load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"  simulation (stepping loop) of one run        {loop:7.3f} s  (fresh run: {loop_fresh:.3f} s)")
    print(f"  overhead per run inside a sweep (reused FMUs) {over_sweep * 1e3:7.1f} ms = "
          f"{over_sweep / loop * 100:5.1f} % of the simulation   (target <= 5 %)")
    print(f"  overhead of a fresh ckc-fmu run               {over_fresh * 1e3:7.1f} ms = "
          f"{over_fresh / loop_fresh * 100:5.1f} % of the simulation")
    print(f"  {args.runs} runs, LocalCluster 1 worker      {w1:7.2f} s")
    print(f"  {args.runs} runs, LocalCluster 2 workers     {w2:7.2f} s   throughput 2 vs 1: {w1 / w2:4.2f}x"
          f"   (target >= 1.7x)")
    print(f"  {args.runs} runs, dask scheduler + 2 dask workers {we:7.2f} s   vs LocalCluster 2: {we / w2:4.2f}x; "
          f"same rows: {same_rows(rows2, rowse) and same_rows(rows1, rows2)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
