"""Benchmark of ``ckc-fmu animate`` (not a test): ``python benchmarks/bench_animate.py``.

Animates the 8 s line study (``scenarios/line.toml``) at 25 frames/s (201 frames, GIF) and
compares it with the run that produced it, each the best of ``--repeat`` interleaved
measurements (the machine is shared):

1. end to end, as a user types them: ``ckc-fmu run scenarios/line.toml`` (build check,
   co-simulation, metrics, plots) against ``ckc-fmu animate RUN_DIR`` (read the folder,
   render, encode);
2. in process: the animation (read, render, encode; split) against the co-simulation's own
   wall time recorded in metrics.json (``wall_time_s``, the master loop alone).

Target (issue 14): the animation costs at most 2x the run that produced it.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def timed(cmd: list[str], cwd: Path) -> float:
    """Wall time [s] of a command (which must succeed)."""
    w0 = time.perf_counter()
    subprocess.run(cmd, cwd=cwd, check=True, capture_output=True)
    return time.perf_counter() - w0


def in_process(run_dir: Path, out: Path, fps: float) -> dict:
    """Wall times [s] of reading the run folder, rendering the frames and encoding the GIF."""
    from ckc_fmu.analysis import animate, rundir

    w0 = time.perf_counter()
    run = rundir.load(run_dir)
    w1 = time.perf_counter()
    scene = animate.Scene(run, animate.frame_rows(run.time, fps, 1.0), None, 1.0)
    frames = [scene.render(k) for k in range(scene.count)]
    w2 = time.perf_counter()
    animate.write_gif(frames, out, animate.gif_delay(fps))
    w3 = time.perf_counter()
    return {"load": w1 - w0, "render": w2 - w1, "encode": w3 - w2, "total": w3 - w0, "frames": scene.count}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="measurements of each; the best counts")
    ap.add_argument("--fps", type=float, default=25.0, help="frames per second (default 25)")
    args = ap.parse_args()
    exe = [sys.executable, "-m", "ckc_fmu"]
    best: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        run_dir = tmp / "line"
        for _ in range(args.repeat):
            meas = {"run (CLI)": timed(exe + ["run", str(ROOT / "scenarios" / "line.toml"), "--out", str(run_dir),
                                              "--quiet"], tmp),
                    "animate (CLI)": timed(exe + ["animate", str(run_dir), "-o", str(tmp / "cli.gif"),
                                                  "--fps", f"{args.fps:g}"], tmp)}
            meas["co-simulation (wall_time_s)"] = json.loads((run_dir / "metrics.json").read_text())["wall_time_s"]
            parts = in_process(run_dir, tmp / "inproc.gif", args.fps)
            frames = parts.pop("frames")
            meas.update({f"animation in process: {k}": v for k, v in parts.items()})
            for k, v in meas.items():
                best[k] = min(best.get(k, v), v)
        size = (tmp / "cli.gif").stat().st_size
    print(f"line.toml, 8 s simulated; animation: {frames} frames at {args.fps:g} fps, GIF {size / 1e6:.2f} MB "
          f"(best of {args.repeat})")
    for k, v in best.items():
        print(f"  {k:<36} {v:7.3f} s")
    print(f"  ratio animate / run, end to end (CLI):          {best['animate (CLI)'] / best['run (CLI)']:.2f}  "
          "(target <= 2)")
    print(f"  ratio animation / co-simulation loop (in process): "
          f"{best['animation in process: total'] / best['co-simulation (wall_time_s)']:.2f}")
    print(f"  per frame: render {1e3 * best['animation in process: render'] / frames:.1f} ms, "
          f"encode {1e3 * best['animation in process: encode'] / frames:.1f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
