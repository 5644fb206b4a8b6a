"""Benchmark of the co-simulation master (not a test): ``python benchmarks/bench_master.py``.

Measured in one run, interleaved (each the best of ``--repeat``; the machine is shared):

1. **end to end**, as a user waits for it: ``ckc-fmu run scenarios/line.toml`` with and
   without plots (8 s), the same over 20 s with plots, and the fixed cost of a run
   (``--stop 0.01``) beside the imports it cannot avoid: without plots against
   ``python -c "import numpy, fmpy.fmi2"``, with plots against the same and matplotlib as
   :mod:`ckc_fmu.analysis.plots` imports it (:data:`PLOT_IMPORTS`: the plots are matplotlib's,
   so its import is part of any plotting run); ``--fixed-cost-only`` runs these four alone,
   interleaved (A B C D, D C B A, ...), with best, median and the load;
2. **libcosim end to end** on the same FMUs: the line exported as SSP (Jacobi, 20 s) run by
   ``benchmarks/libcosim_run.py`` (libcosimpy: load + simulate + a file observer of every
   variable) against our whole 20 s run with its CSV and plots;
3. **the step loop**: the co-simulation of ``scenarios/line.toml`` in process (three
   pythonfmu FMUs, 1 ms step, Gauss-Seidel and Jacobi) per step and as a real-time factor;
4. **the FMI floor**: three trivial FMUs with the same ports, step and master
   (``benchmarks/floor``): what FMI + pythonfmu + this master cost per step;
5. the same closed loop monolithic, without FMI: the test reference (scipy DOP853 at
   rtol 1e-10) and a plain loop calling the same core objects the FMUs call;
6. **the C-master anchor** (issue 21), the limit for these FMUs: the same three FMUs of the
   line (PathGenerator, CartesianPD, CkcPlant as ``ckc-fmu build`` builds them) closed in the
   container FMU of ``fmu-manipulation-toolbox`` (FMUContainer, a C runtime inside the FMU,
   ``-sequential`` = Gauss-Seidel; ``benchmarks/c_master.py``) and run end to end, 20 s with
   every output written as CSV, by fmpy (``fmpy.simulate_fmu``) and by the C ``fmusim`` of
   modelica/Reference-FMUs (``--fmusim PATH`` or ``$CKC_FMUSIM``; built by
   ``benchmarks/build_fmusim.sh``, skipped when absent), beside ``ckc-fmu run --no-plots`` of
   the same 20 s line; interleaved (A B C, C B A, ...), each time printed, best and median,
   the ratio ours / C master, the load and steal over the measurement, and the largest
   difference of the gripper path between the runs (the same computation).
   ``--c-master-only`` runs this part alone (the README's before / after table).

Targets (issue 12, this 2-core machine): end to end >= 2.5x faster than libcosim end to end;
fixed cost of a run <= 3x the imports it cannot avoid (with plots: numpy, fmpy.fmi2, matplotlib;
without: numpy, fmpy.fmi2); co-simulation <= 1.5x the
FMI floor and >= 15x real time at 1 ms; (issue 21) ours / C master in fmusim <= 1.0x.
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE / "floor"))
sys.path.insert(0, str(HERE))

from machine import busy_percent, cpu_ticks, load_text, steal_percent  # noqa: E402

#: the imports no run can avoid, and those a plotting run adds (matplotlib as analysis/plots.py's _plt imports it)
RUN_IMPORTS = "import numpy, fmpy.fmi2"
PLOT_IMPORTS = RUN_IMPORTS + ", matplotlib; matplotlib.use('Agg'); import matplotlib.pyplot"
#: the commands of the fixed cost and its baselines (:func:`commands`), as --fixed-cost-only runs them
FIXED = ("imports, no plots", "fixed, no plots", "imports, plots", "fixed")

#: how to get the C fmusim when it is not there
FMUSIM_HOWTO = ("build it with `sh benchmarks/build_fmusim.sh REFERENCE_FMUS_SRC OUT` (a modelica/Reference-FMUs "
                "checkout before commit 7b3fc08, see the script's header) and pass --fmusim OUT or set CKC_FMUSIM")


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
    return {"imports, no plots": [py, "-c", RUN_IMPORTS],
            "imports, plots": [py, "-c", PLOT_IMPORTS],
            "fixed": run + ["--stop", "0.01", "--out", str(tmp / "fixed")],
            "fixed, no plots": run + ["--stop", "0.01", "--no-plots", "--out", str(tmp / "fixed_np")],
            "line 8 s": run + ["--out", str(tmp / "l8")],
            "line 8 s, no plots": run + ["--no-plots", "--out", str(tmp / "l8np")],
            "line 20 s": run + ["--stop", "20", "--out", str(tmp / "l20")],
            "libcosim 20 s": [py, str(HERE / "libcosim_run.py"), str(ssp), "20", str(tmp / "libcosim")]}


def compile_package() -> None:
    """Byte-compile the package, as pip does when it installs the wheel (see :func:`end_to_end`)."""
    import compileall

    compileall.compile_dir(str(ROOT / "src" / "ckc_fmu"), quiet=2)


def end_to_end(repeat: int, only: tuple[str, ...] = ()) -> dict[str, list[float]]:
    """Wall times of each command of :func:`commands` (or of those named in ``only``),
    interleaved (in order, then in reverse, ...); the best counts.

    The package is byte-compiled first, as pip does when it installs the wheel: a checkout
    run under PYTHONDONTWRITEBYTECODE (set on this machine) would otherwise compile every
    ckc_fmu module at every start, which no installed user pays (the baseline's numpy and
    fmpy were compiled by pip too)."""
    compile_package()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        ssp = tmp / "line20.ssp"
        cmds = commands(tmp, ssp)
        if only:
            cmds = {k: cmds[k] for k in only}
        if "libcosim 20 s" in cmds:
            subprocess.run([sys.executable, "-m", "ckc_fmu", "export-ssp", str(ROOT / "scenarios" / "line.toml"),
                            "--stop", "20", "--algorithm", "jacobi", "-o", str(ssp)], check=True,
                           stdout=subprocess.DEVNULL, cwd=ROOT)
        for cmd in cmds.values():  # warm: FMUs built, caches filled, files in the page cache
            (tmp / "libcosim").mkdir(exist_ok=True)
            wall(cmd)
        times: dict[str, list[float]] = {k: [] for k in cmds}
        names = list(cmds)
        for r in range(repeat):
            for k in (names if r % 2 == 0 else names[::-1]):
                times[k].append(wall(cmds[k]))
    return times


def print_fixed_cost(times: dict[str, list[float]]) -> None:
    """The fixed cost of a run with and without plots against the imports each cannot avoid."""
    e = {k: min(v) for k, v in times.items()}
    m = {k: statistics.median(v) for k, v in times.items()}
    for plots, fixed, imports, what in (("with plots", "fixed", "imports, plots", "numpy, fmpy.fmi2, matplotlib"),
                                        ("without plots", "fixed, no plots", "imports, no plots",
                                         "numpy, fmpy.fmi2")):
        print(f"  fixed cost (--stop 0.01) {plots:<13} / imports of {what:<28} {e[fixed]:.3f} s / "
              f"{e[imports]:.3f} s = {e[fixed] / e[imports]:5.2f}x best, {m[fixed] / m[imports]:5.2f}x median"
              f"   (target <= 3)")


def print_end_to_end(times: dict[str, list[float]], load0: tuple[float, float, float]) -> None:
    e = {k: min(v) for k, v in times.items()}
    print(f"end to end (whole commands, best of the interleaved repeats; load average (1 min) {load0[0]:.2f} "
          f"before, {load_text()} after):")
    for k, v in e.items():
        print(f"  {k:<24} {v:6.3f} s")
    if "libcosim 20 s" in e:
        print(f"  libcosim 20 s / ours 20 s with CSV and plots        {e['libcosim 20 s'] / e['line 20 s']:5.2f}x"
              "   (target >= 2.5)")
    print_fixed_cost(times)
    if "line 8 s" in e:
        print(f"  plots' share of the 8 s line                         "
              f"{(e['line 8 s'] - e['line 8 s, no plots']) / e['line 8 s'] * 100:5.1f} %")


def read_columns(path: Path) -> dict:
    """The columns of a CSV file with a header row, by name, as float arrays."""
    import numpy as np

    with open(path) as f:
        names = [n.strip().strip('"') for n in f.readline().split(",")]
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {n: data[:, i] for i, n in enumerate(names)}


def fmusim_path(option: str | None) -> tuple[Path | None, str]:
    """The fmusim to run (the option, else $CKC_FMUSIM, else ``fmusim`` on PATH) or None and why not."""
    given = option or os.environ.get("CKC_FMUSIM")
    if given:
        p = Path(given)
        if p.is_file() and os.access(p, os.X_OK):
            return p, ""
        return None, f"{given} (from {'--fmusim' if option else 'CKC_FMUSIM'}) is not an executable file"
    found = shutil.which("fmusim")
    return (Path(found), "") if found else (None, "fmusim not built")


def c_master(repeat: int, fmusim_option: str | None, stop: float = 20.0) -> None:
    """Ours end to end against the C master (the FMUContainer in fmpy and in fmusim) on the same
    FMUs, interleaved; prints every time, best, median, the ratios, load, steal and agreement."""
    import importlib.util

    import numpy as np

    from c_master import build_container, port_name

    if importlib.util.find_spec("fmu_manipulation_toolbox") is None:
        print("C master (issue 21): skipped: fmu-manipulation-toolbox not installed "
              "(pip install fmu-manipulation-toolbox; a benchmark-only dependency, not in the package's extras)")
        return

    from ckc_fmu.cosim import scenario
    from ckc_fmu.export.build.versions import resolve_model

    fmusim, why = fmusim_path(fmusim_option)
    compile_package()
    line_toml = ROOT / "scenarios" / "line.toml"
    s = scenario.load(line_toml, scenario.Overrides(stop=stop), resolve_model=resolve_model)
    h = s.experiment.step
    py = sys.executable
    with tempfile.TemporaryDirectory(prefix="ckc_bench_cmaster_") as tmp:
        tmp = Path(tmp)
        container = build_container(s, tmp / "line_container.fmu")
        ours_out, fmpy_csv, fmusim_csv = tmp / "ours", tmp / "fmpy.csv", tmp / "fmusim.csv"
        cmds = {"ours: ckc-fmu run --no-plots": [py, "-m", "ckc_fmu", "run", str(line_toml), "--stop", f"{stop:g}",
                                                 "--no-plots", "--quiet", "--out", str(ours_out)],
                "C master in fmpy": [py, str(HERE / "c_master.py"), "fmpy", str(container), f"{stop:g}",
                                     str(fmpy_csv), "--step", repr(h)]}
        if fmusim is not None:
            cmds["C master in fmusim"] = [str(fmusim), "--interface-type", "cs", "--stop-time", f"{stop:g}",
                                          "--output-interval", repr(h), "--output-file", str(fmusim_csv),
                                          str(container)]
        # the fixed cost of each (start, load, instantiate, 10 steps, write): the rest is the loop
        short = f"{10 * h:g}"
        fixed = {"ours, fixed cost": [py, "-m", "ckc_fmu", "run", str(line_toml), "--stop", short, "--no-plots",
                                      "--quiet", "--out", str(tmp / "ours_fixed")]}
        if fmusim is not None:
            fixed["fmusim, fixed cost"] = [str(fmusim), "--interface-type", "cs", "--stop-time", short,
                                           "--output-interval", repr(h), "--output-file", str(tmp / "fixed.csv"),
                                           str(container)]
        cmds.update(fixed)
        for cmd in cmds.values():   # warm: caches filled, files in the page cache
            wall(cmd)
        times: dict[str, list[float]] = {k: [] for k in cmds}
        names = list(cmds)
        ticks, load0 = cpu_ticks(), os.getloadavg()
        t0 = time.time()
        for r in range(repeat):     # A B C, C B A, ...: no command always first after a pause
            for k in (names if r % 2 == 0 else names[::-1]):
                times[k].append(wall(cmds[k]))
        after = cpu_ticks()
        ours = read_columns(ours_out / "results.csv")
        others = {"C master in fmpy": read_columns(fmpy_csv)}
        if fmusim is not None:
            others["C master in fmusim"] = read_columns(fmusim_csv)

    print(f"C master (issue 21): line.toml, {stop:g} s at {h * 1e3:g} ms, every output written as CSV, the same three "
          f"FMUs; FMUContainer of fmu-manipulation-toolbox (sequential = Gauss-Seidel), {repeat} interleaved rounds "
          f"over {time.time() - t0:.0f} s:")
    print(f"  load average (1 min) {load0[0]:.2f} before, {os.getloadavg()[0]:.2f} after; over the rounds: "
          f"CPUs busy {busy_percent(ticks, after):.0f} %, steal {steal_percent(ticks, after):.1f} %; "
          f"{load_text()}")
    for k, ts in times.items():
        print(f"  {k:<31} best {min(ts):6.3f} s   median {statistics.median(ts):6.3f} s   "
              f"({', '.join(f'{t:.3f}' for t in ts)})")
    ours_name = names[0]
    for k in names[1:]:
        if "fixed" in k:
            continue
        print(f"  ours / {k:<24} {min(times[ours_name]) / min(times[k]):5.2f}x best, "
              f"{statistics.median(times[ours_name]) / statistics.median(times[k]):5.2f}x median"
              f"{'   (target <= 1.0)' if 'fmusim' in k else ''}")
    if "fmusim, fixed cost" in times:
        f_ours, f_c = min(times["ours, fixed cost"]), min(times["fmusim, fixed cost"])
        loop_ours = min(times[ours_name]) - f_ours
        loop_c = min(times["C master in fmusim"]) - f_c
        print(f"  fixed cost ({short} s run), best: ours {f_ours:.3f} s, fmusim {f_c:.3f} s ({f_ours / f_c:.2f}x); "
              f"the rest (the {stop:g} s loop and its CSV): ours {loop_ours:.3f} s, fmusim {loop_c:.3f} s "
              f"({loop_ours / loop_c:.2f}x)")
    if fmusim is None:
        print(f"  C master in fmusim: skipped: {why} ({FMUSIM_HOWTO})")
    for k, cols in others.items():
        n = len(ours["time"])
        if len(cols["time"]) != n:
            print(f"  results of {k}: {len(cols['time'])} rows against our {n}: NOT the same computation")
            continue
        dt = float(np.max(np.abs(cols["time"] - ours["time"])))
        dx = max(float(np.max(np.abs(cols[port_name("plant", v)] - ours[f"plant.{v}"]))) for v in ("x", "y"))
        df = max(float(np.max(np.abs(cols[port_name("controller", v)] - ours[f"controller.{v}"])))
                 for v in ("F1", "F2"))
        print(f"  results of {k} against ours ({n} rows): gripper path (plant.x, plant.y) max difference "
              f"{dx:.2e} m, forces {df:.2e} N, time {dt:.1e} s (our results.csv has 12 significant digits)")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=8.0, help="simulated time per run [s] (default 8, line.toml)")
    ap.add_argument("--repeat", type=int, default=3, help="runs per measurement; the best counts")
    ap.add_argument("--skip-end-to-end", action="store_true", help="only the in-process measurements")
    ap.add_argument("--c-master-only", action="store_true",
                    help="only the C-master anchor (ours end to end against the FMUContainer in fmpy and fmusim)")
    ap.add_argument("--skip-c-master", action="store_true", help="leave out the C-master anchor")
    ap.add_argument("--fixed-cost-only", action="store_true",
                    help="only the fixed cost of a run (--stop 0.01, with and without plots) and the imports "
                         "each cannot avoid, --repeat interleaved rounds")
    ap.add_argument("--c-master-repeat", type=int, default=None,
                    help="interleaved rounds of the C-master anchor (default: 2 x --repeat + 1)")
    ap.add_argument("--fmusim", default=None,
                    help="the C fmusim of modelica/Reference-FMUs (default $CKC_FMUSIM, else fmusim on PATH)")
    args = ap.parse_args()
    c_repeat = args.c_master_repeat or 2 * args.repeat + 1
    if args.fixed_cost_only:
        from ckc_fmu.export.build.v2 import BUILDER

        BUILDER.build_all()
        load0 = os.getloadavg()
        print_end_to_end(end_to_end(args.repeat, FIXED), load0)
        return 0
    if args.c_master_only:
        from ckc_fmu.export.build.v2 import BUILDER

        BUILDER.build_all()
        c_master(c_repeat, args.fmusim)
        return 0

    from build_floor import build_floor

    from ckc_fmu.cosim import master, scenario
    from ckc_fmu.cosim.fmi import LogSink

    from ckc_fmu.analysis import reference
    from ckc_fmu.export.build.versions import resolve_model
    from ckc_fmu.export.build.v2 import BUILDER

    BUILDER.build_all()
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
        load0 = os.getloadavg()
        print_end_to_end(end_to_end(args.repeat), load0)
    if not args.skip_c_master:
        c_master(c_repeat, args.fmusim)
    return 0


if __name__ == "__main__":
    sys.exit(main())
