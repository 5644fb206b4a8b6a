"""Benchmark of the co-simulation master (not a test): ``python benchmarks/bench_master.py``.

Measured in one run, interleaved (each the best of ``--repeat``; the machine is shared):

1. **end to end**, as a user waits for it: ``ckc-fmu run scenarios/line.toml`` with and
   without plots (8 s), the same over 20 s with plots, and the fixed cost of a run
   (``--stop 0.01``, with and without plots) beside ``python -c "import numpy, fmpy.fmi2"``
   (the imports no run can avoid);
2. **libcosim end to end** on the same FMUs: the line exported as SSP (Jacobi, 20 s) run by
   ``benchmarks/libcosim_run.py`` (libcosimpy: load + simulate + a file observer of every
   variable) against our whole 20 s run with its CSV and plots;
3. **the step loop**: the co-simulation of ``scenarios/line.toml`` in process (three
   pythonfmu FMUs, 1 ms step, Gauss-Seidel and Jacobi) per step and as a real-time factor;
4. **the FMI floor**: three trivial FMUs with the same ports, step and master
   (``benchmarks/floor``): what FMI + pythonfmu + this master cost per step;
5. the same closed loop monolithic, without FMI: the test reference (scipy DOP853 at
   rtol 1e-10) and a plain loop calling the same core objects the FMUs call.

Targets (issue 12, this 2-core machine): end to end >= 2.5x faster than libcosim end to end;
fixed cost of a run with plots <= 3x the unavoidable imports; co-simulation <= 1.5x the
FMI floor and >= 15x real time at 1 ms.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE / "floor"))


def plain_loop(s, stop: float) -> float:
    """The closed loop monolithic in plain Python with the FMUs' own core calls; wall time [s]."""
    from ckc_fmu.analysis.models import controller_of, robot_of, trajectory_of
    from ckc_fmu.core.dynamics import make_rhs
    from ckc_fmu.core.integrator import advance
    from ckc_fmu.core.kinematics import forward

    traj = trajectory_of(s.component("path"))
    ctl, plant = s.component("controller"), s.component("plant")
    law = controller_of(ctl)
    robot = robot_of(plant)
    rhs = make_rhs(robot, plant.parameter("coriolis"))
    max_step = plant.parameter("max_step")
    z = tuple(plant.parameter(n) for n in ("l1_0", "l2_0", "l1_dot_0", "l2_dot_0"))
    h = s.experiment.step
    n = int(round(stop / h))
    w0 = time.perf_counter()
    for k in range(n + 1):
        t = k * h
        xd, yd, vxd, vyd = traj.evaluate(t)
        f1, f2 = law.output(t, xd, yd, vxd, vyd, z[0], z[1])
        forward(z[0], z[1], robot, stroke=False)
        if k < n:
            z = advance(rhs, z, f1, f2, h, max_step)
    return time.perf_counter() - w0


def wall(cmd: list[str]) -> float:
    """Wall time [s] of one command (output discarded; a failure stops the benchmark)."""
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
    return time.perf_counter() - t0


def commands(tmp: Path, ssp: Path) -> dict[str, list[str]]:
    """The end-to-end commands, by name."""
    py, line = sys.executable, str(ROOT / "scenarios" / "line.toml")
    run = [py, "-m", "ckc_fmu", "run", line, "--quiet"]
    return {"imports": [py, "-c", "import numpy, fmpy.fmi2"],
            "fixed": run + ["--stop", "0.01", "--out", str(tmp / "fixed")],
            "fixed, no plots": run + ["--stop", "0.01", "--no-plots", "--out", str(tmp / "fixed_np")],
            "line 8 s": run + ["--out", str(tmp / "l8")],
            "line 8 s, no plots": run + ["--no-plots", "--out", str(tmp / "l8np")],
            "line 20 s": run + ["--stop", "20", "--out", str(tmp / "l20")],
            "libcosim 20 s": [py, str(HERE / "libcosim_run.py"), str(ssp), "20", str(tmp / "libcosim")]}


def end_to_end(repeat: int) -> dict[str, float]:
    """Best wall time of each command of :func:`commands`, interleaved.

    The package is byte-compiled first, as pip does when it installs the wheel: a checkout
    run under PYTHONDONTWRITEBYTECODE (set on this machine) would otherwise compile every
    ckc_fmu module at every start, which no installed user pays (the baseline's numpy and
    fmpy were compiled by pip too)."""
    import compileall

    compileall.compile_dir(str(ROOT / "src" / "ckc_fmu"), quiet=2)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        ssp = tmp / "line20.ssp"
        subprocess.run([sys.executable, "-m", "ckc_fmu", "export-ssp", str(ROOT / "scenarios" / "line.toml"),
                        "--stop", "20", "--algorithm", "jacobi", "-o", str(ssp)], check=True,
                       stdout=subprocess.DEVNULL, cwd=ROOT)
        cmds = commands(tmp, ssp)
        for cmd in cmds.values():  # warm: FMUs built, caches filled, files in the page cache
            (tmp / "libcosim").mkdir(exist_ok=True)
            wall(cmd)
        best = {k: float("inf") for k in cmds}
        for _ in range(repeat):
            for k, cmd in cmds.items():
                best[k] = min(best[k], wall(cmd))
    return best


def print_end_to_end(e: dict[str, float]) -> None:
    print("end to end (whole commands, best of the interleaved repeats):")
    for k, v in e.items():
        print(f"  {k:<24} {v:6.2f} s")
    print(f"  libcosim 20 s / ours 20 s with CSV and plots        {e['libcosim 20 s'] / e['line 20 s']:5.2f}x"
          "   (target >= 2.5)")
    print(f"  fixed cost with plots / imports                      {e['fixed'] / e['imports']:5.2f}x   (target <= 3)")
    print(f"  fixed cost without plots / imports                   {e['fixed, no plots'] / e['imports']:5.2f}x")
    print(f"  plots' share of the 8 s line                         "
          f"{(e['line 8 s'] - e['line 8 s, no plots']) / e['line 8 s'] * 100:5.1f} %")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=8.0, help="simulated time per run [s] (default 8, line.toml)")
    ap.add_argument("--repeat", type=int, default=3, help="runs per measurement; the best counts")
    ap.add_argument("--skip-end-to-end", action="store_true", help="only the in-process measurements")
    args = ap.parse_args()

    from build_floor import build_floor

    from ckc_fmu.cosim import master, scenario
    from ckc_fmu.cosim.fmi import LogSink

    from ckc_fmu.analysis import reference
    from ckc_fmu.export.fmubuild import resolve_model
    from ckc_fmu.export.fmubuild import build_all

    build_all()
    build_floor()
    ov = scenario.Overrides(stop=args.stop)
    line = scenario.load(ROOT / "scenarios" / "line.toml", ov, resolve_model=resolve_model)
    floor = scenario.load(HERE / "floor" / "floor.toml", ov, resolve_model=resolve_model)
    quiet = LogSink(level=5)
    T = args.stop

    # interleaved, so that a change of the machine's load hits every measurement alike
    runs = {"cosim": lambda: master.simulate(line, log=quiet).wall_time,
            "jacobi": lambda: master.simulate(scenario.with_experiment(line, algorithm="jacobi"),
                                              log=quiet).wall_time,
            "floor": lambda: master.simulate(floor, log=quiet).wall_time,
            "plain": lambda: plain_loop(line, T)}
    walls: dict[str, list[float]] = {k: [] for k in runs}
    for _ in range(args.repeat):
        for k, fn in runs.items():
            walls[k].append(fn())
    t_cosim, t_jacobi, t_floor, t_plain = (min(walls[k]) for k in ("cosim", "jacobi", "floor", "plain"))
    t_ref = reference.simulate(line).wall_time

    steps = line.experiment.steps
    print(f"line.toml, {T:g} s simulated at a {line.experiment.step * 1e3:g} ms communication step "
          f"({steps} steps), best of {args.repeat}:")
    print(f"  co-simulation (Gauss-Seidel)   {t_cosim / T * 1e3:8.1f} ms wall per simulated s   "
          f"{T / t_cosim:6.1f}x faster than real time   {t_cosim / steps * 1e6:6.1f} us/step")
    print(f"  co-simulation (Jacobi)         {t_jacobi / T * 1e3:8.1f} ms wall per simulated s   "
          f"{T / t_jacobi:6.1f}x faster than real time")
    print(f"  FMI floor (3 trivial FMUs)     {t_floor / T * 1e3:8.1f} ms wall per simulated s   "
          f"{T / t_floor:6.1f}x faster than real time   {t_floor / steps * 1e6:6.1f} us/step")
    print(f"  monolithic, plain Python/RK4   {t_plain / T * 1e3:8.1f} ms wall per simulated s")
    print(f"  monolithic reference (scipy)   {t_ref / T * 1e3:8.1f} ms wall per simulated s")
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print("ratios:")
    print(f"  co-simulation / FMI floor            {t_cosim / t_floor:5.2f}   (target <= 1.5)")
    print(f"  co-simulation / monolithic reference {t_cosim / t_ref:5.2f}")
    print(f"  co-simulation / monolithic plain     {t_cosim / t_plain:5.2f}")
    print(f"  real-time factor                     {T / t_cosim:5.1f}   (target >= 15)")
    if not args.skip_end_to_end:
        print_end_to_end(end_to_end(args.repeat))
    return 0


if __name__ == "__main__":
    sys.exit(main())
