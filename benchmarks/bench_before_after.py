"""Two trees of ckc-fmu against each other in one run (not a test):
``python benchmarks/bench_before_after.py BEFORE_TREE [--after TREE] [--rounds 9]``.

Issue 21 asks for the same table before and after the restructuring; on a shared machine
only ratios measured in one run compare. This runs ``python -m ckc_fmu run line --stop 20
--no-plots --quiet`` of both trees alternately (before, after; after, before; ...), each with
``PYTHONPATH=<tree>/src`` and a cache and build folder of its own (so each builds and caches
its own FMUs first, in the warm-up runs), and prints for each the end-to-end wall time and the
stepping time (``wall_time_s`` of metrics.json) per round, best and median, the ratios
after / before, the load and steal over the rounds, and whether the two results.csv are the
same bytes (``--plots``: the runs draw their plots too, e.g. ``--stop 0.01 --plots`` for
the fixed cost of a plotting run). Each tree's package is byte-compiled first, as pip does on install (this machine
sets PYTHONDONTWRITEBYTECODE). A tree is e.g. ``git archive e69f553 | tar -x -C /tmp/before``.
"""
from __future__ import annotations

import argparse
import compileall
import hashlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from machine import busy_percent, cpu_ticks, load_text, steal_percent  # noqa: E402


def run_once(tree: Path, env: dict[str, str], out: Path, args: argparse.Namespace) -> tuple[float, float]:
    """One run of the tree: (end-to-end wall time, metrics.json's wall_time_s) [s]."""
    cmd = [sys.executable, "-m", "ckc_fmu", "run", args.scenario, "--stop", f"{args.stop:g}",
           *(() if args.plots else ("--no-plots",)), "--quiet", "--out", str(out)]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, cwd=tree, env=env, stdout=subprocess.DEVNULL)
    e2e = time.perf_counter() - t0
    return e2e, float(json.loads((out / "metrics.json").read_text())["wall_time_s"])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before", type=Path, help="the 'before' tree (a checkout or git archive of ckc-fmu)")
    ap.add_argument("--after", type=Path, default=HERE.parent, help="the 'after' tree (default: this one)")
    ap.add_argument("--rounds", type=int, default=9, help="interleaved rounds (default 9)")
    ap.add_argument("--stop", type=float, default=20.0, help="simulated time [s] (default 20)")
    ap.add_argument("--scenario", default="line", help="scenario name or file (default line)")
    ap.add_argument("--plots", action="store_true", help="draw the plots too (default: --no-plots)")
    args = ap.parse_args()
    trees = {"before": args.before.resolve(), "after": args.after.resolve()}
    for name, tree in trees.items():
        if not (tree / "src" / "ckc_fmu" / "__init__.py").is_file():
            ap.error(f"{name} tree {tree} has no src/ckc_fmu/__init__.py")
    with tempfile.TemporaryDirectory(prefix="ckc_bench_ba_") as tmp:
        tmp = Path(tmp)
        envs = {}
        for name, tree in trees.items():
            compileall.compile_dir(str(tree / "src" / "ckc_fmu"), quiet=2)
            env = dict(os.environ, PYTHONPATH=str(tree / "src"), CKC_FMU_CACHE_DIR=str(tmp / name / "cache"),
                       CKC_FMU_BUILD_DIR=str(tmp / name / "build"))
            envs[name] = env
            for _ in range(2):   # the first builds the tree's FMUs and fills its cache; the second warms
                run_once(tree, env, tmp / name / "out", args)
        digest = {n: hashlib.sha256((tmp / n / "out" / "results.csv").read_bytes()).hexdigest() for n in trees}
        times: dict[str, list[tuple[float, float]]] = {n: [] for n in trees}
        names = list(trees)
        ticks, load0, t0 = cpu_ticks(), os.getloadavg(), time.time()
        for r in range(args.rounds):   # B A, A B, ...: neither always first after the other
            for n in (names if r % 2 == 0 else names[::-1]):
                times[n].append(run_once(trees[n], envs[n], tmp / n / "out", args))
        after_ticks = cpu_ticks()

    print(f"before / after: {args.scenario} --stop {args.stop:g} {'with plots' if args.plots else '--no-plots'}, "
          f"{args.rounds} interleaved rounds "
          f"over {time.time() - t0:.0f} s")
    for n, tree in trees.items():
        print(f"  {n:<6} {tree}")
    print(f"  load average (1 min) {load0[0]:.2f} before, {os.getloadavg()[0]:.2f} after; over the rounds: "
          f"CPUs busy {busy_percent(ticks, after_ticks):.0f} %, steal {steal_percent(ticks, after_ticks):.1f} %; "
          f"{load_text()}")
    stats = {}
    for n, ts in times.items():
        for i, what in enumerate(("end to end", "stepping (metrics.json wall_time_s)")):
            v = [t[i] for t in ts]
            stats[n, i] = (min(v), statistics.median(v))
            print(f"  {n:<6} {what:<38} best {min(v):6.3f} s   median {statistics.median(v):6.3f} s   "
                  f"({', '.join(f'{x:.3f}' for x in v)})")
    for i, what in enumerate(("end to end", "stepping")):
        (bb, bm), (ab, am) = stats["before", i], stats["after", i]
        print(f"  after / before, {what:<11} {ab / bb:5.3f}x best, {am / bm:5.3f}x median")
    same = digest["before"] == digest["after"]
    print(f"  results.csv: {'the same bytes' if same else 'DIFFERENT'} (sha256 after {digest['after']})")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
