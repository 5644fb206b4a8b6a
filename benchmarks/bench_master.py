"""Benchmark of the co-simulation master (not a test): ``python benchmarks/bench_master.py``.

Measured in one run, each the best of ``--repeat`` interleaved runs (the machine is shared):

1. co-simulation of ``scenarios/line.toml`` (three pythonfmu FMUs, 1 ms communication
   step, Gauss-Seidel): wall time per simulated second, and the real-time factor;
2. the same closed loop monolithic, without FMI, two ways: the test reference
   (``ckc_fmu.analysis.reference``, scipy DOP853 at rtol 1e-10 between communication points) and a
   plain loop calling the same core objects the FMUs call (Trajectory, CartesianPD, the
   plant's RK4 ``integrator.advance``): the cost of the models alone;
3. the FMI floor: three trivial FMUs with the same ports, step and master
   (``benchmarks/floor``): what FMI + pythonfmu + this master cost per step.

Targets (2-core machine): >= 10x faster than real time at 1 ms; within 2x of the floor.
"""
from __future__ import annotations

import argparse
import sys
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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=8.0, help="simulated time per run [s] (default 8, line.toml)")
    ap.add_argument("--repeat", type=int, default=3, help="runs per measurement; the best counts")
    args = ap.parse_args()

    from build_floor import build_floor

    from ckc_fmu.cosim import master, scenario

    from ckc_fmu.analysis import reference
    from ckc_fmu.export.fmubuild import resolve_model
    from ckc_fmu.export.fmubuild import build_all

    build_all()
    build_floor()
    ov = scenario.Overrides(stop=args.stop)
    line = scenario.load(ROOT / "scenarios" / "line.toml", ov, resolve_model=resolve_model)
    floor = scenario.load(HERE / "floor" / "floor.toml", ov, resolve_model=resolve_model)
    quiet = master.LogSink(level=5)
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
    print("ratios:")
    print(f"  co-simulation / FMI floor            {t_cosim / t_floor:5.2f}   (target <= 2)")
    print(f"  co-simulation / monolithic reference {t_cosim / t_ref:5.2f}")
    print(f"  co-simulation / monolithic plain     {t_cosim / t_plain:5.2f}")
    print(f"  real-time factor                     {T / t_cosim:5.1f}   (target >= 10)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
