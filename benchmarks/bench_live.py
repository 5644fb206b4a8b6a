"""Benchmark of the live page's cost to the run (not a test): ``python benchmarks/bench_live.py``.

Interleaved in one run (A B A B ...; the machine is shared): ``ckc-fmu run line --stop S
--no-plots`` without and with ``--live`` watched by a page in Debian's chromium (Playwright;
without them, by a plain event-stream reader, said in the output). Printed per mode: the
stepping time the run records (metrics.json ``wall_time_s``: the loop, what a live page
could slow) best and median, and their ratio; with ``--realtime`` also the deadline misses
and the step latency p99 of ``timing``. Target (issue 24): live / plain <= 1.05, and the
page receiving >= 20 updates/s.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from machine import cpu_ticks, load_text, steal_percent  # noqa: E402  (the benchmarks' /proc helpers)

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def _watch_with_browser(url: str, done: threading.Event, out: dict) -> None:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        pg = b.new_page()
        pg.goto(url)
        pg.wait_for_function("window.ckcView && window.ckcView.ready", timeout=120_000)
        while not done.is_set():
            time.sleep(0.2)
            try:
                out["stats"] = pg.evaluate("window.ckcView.stats()")
            except Exception:
                break
        b.close()


def _watch_with_reader(url: str, done: threading.Event, out: dict) -> None:
    n, first, last = 0, None, None
    with urllib.request.urlopen(url + "events", timeout=120) as r:
        for line in r:
            if line.startswith(b"data: ") and b'"rows"' in line:
                now = time.perf_counter()
                n += 1
                first = first or now
                last = now
                out["stats"] = {"updates": n, "first": 1e3 * first, "last": 1e3 * last}


def one(live: bool, stop: float, realtime: bool, browser: bool, extra: list) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "ckc_fmu", "run", "line", "--stop", str(stop), "--no-plots", "--out", tmp]
        if realtime:
            cmd.append("--realtime")
        cmd += extra
        if live:
            cmd += ["--live", "--no-browser"]
        niceness = os.nice(0)
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                                preexec_fn=(lambda: os.nice(-niceness)) if niceness else None)
        watched: dict = {}
        done = threading.Event()
        watcher = None
        if live:
            for line in proc.stderr:
                m = re.search(r"live page at (http://\S+/)", line)
                if m:
                    target = _watch_with_browser if browser else _watch_with_reader
                    watcher = threading.Thread(target=target, args=(m.group(1), done, watched), daemon=True)
                    watcher.start()
                    break
        proc.stderr.read()
        proc.wait()
        done.set()
        if watcher is not None:
            watcher.join(timeout=30)
        info = json.loads((Path(tmp) / "metrics.json").read_text())
    st = watched.get("stats") or {}
    rate = ((st["updates"] - 1) / ((st["last"] - st["first"]) / 1e3)
            if st.get("updates", 0) > 1 and st["last"] > st["first"] else float("nan"))
    timing = info.get("timing") or {}
    return {"wall": info["wall_time_s"], "misses": timing.get("deadline_misses"),
            "p99_ms": timing.get("step_latency_p99_s", float("nan")) * 1e3
            if timing.get("step_latency_p99_s") is not None else None, "rate": rate}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="rounds of (plain, live) (default 5)")
    ap.add_argument("--stop", type=float, default=20.0, help="simulated seconds of the line per run (default 20)")
    ap.add_argument("--realtime", action="store_true", help="paced runs (deadline misses) instead of as fast as possible")
    ap.add_argument("--watcher", choices=("browser", "reader"), default="browser",
                    help="what watches the live run: a page in chromium (default; a plain event-stream reader "
                         "without chromium or Playwright) or the reader (the server's own cost, no browser "
                         "competing for the CPUs)")
    ap.add_argument("--run-arg", action="append", default=[], metavar="ARG",
                    help="one more 'ckc-fmu run' argument for both modes, e.g. --run-arg=--rt-priority=50 (repeatable)")
    ap.add_argument("--nice-browser", type=int, default=0, metavar="N",
                    help="start the watching browser at this niceness (default 0: as the run)")
    args = ap.parse_args()
    if args.nice_browser:
        os.nice(args.nice_browser)  # (the runs are started with their niceness restored below)
    try:
        import playwright  # noqa: F401
        browser = os.path.exists(CHROMIUM) and args.watcher == "browser"
    except ImportError:
        browser = False
    print(f"watcher: {'a page in chromium (Playwright)' if browser else 'a plain event-stream reader (no chromium/Playwright)'}")
    cpu0 = cpu_ticks()
    rows: dict = {False: [], True: []}
    for k in range(args.repeat):
        for live in ((False, True) if k % 2 == 0 else (True, False)):
            r = one(live, args.stop, args.realtime, browser, args.run_arg)
            rows[live].append(r)
            print(f"  round {k + 1} {'live ' if live else 'plain'}: stepping {r['wall']:.3f} s"
                  + (f", misses {r['misses']}" if r["misses"] is not None else "")
                  + (f", page {r['rate']:.1f} updates/s" if live else ""), flush=True)
    load, steal = load_text(), steal_percent(cpu0, cpu_ticks())
    best = {m: min(r["wall"] for r in rows[m]) for m in rows}
    med = {m: statistics.median(r["wall"] for r in rows[m]) for m in rows}
    print(f"\n{args.stop:g} s line, {'real time' if args.realtime else 'as fast as possible'}, "
          f"{args.repeat} rounds interleaved; load average {load}, steal {steal:.1f} %")
    print(f"  stepping time  plain best {best[False]:.3f} s median {med[False]:.3f} s | live best {best[True]:.3f} s "
          f"median {med[True]:.3f} s | live / plain best {best[True] / best[False]:.3f}, median "
          f"{med[True] / med[False]:.3f} (target <= 1.05)")
    rates = [r["rate"] for r in rows[True] if r["rate"] == r["rate"]]
    if rates:
        print(f"  page updates   min {min(rates):.1f}/s, median {statistics.median(rates):.1f}/s (target >= 20)")
    if args.realtime:
        for m in (False, True):
            print(f"  {'live ' if m else 'plain'} deadline misses per run: {[r['misses'] for r in rows[m]]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
