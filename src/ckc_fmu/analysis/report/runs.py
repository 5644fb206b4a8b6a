"""The runs behind the table: each one ``ckc-fmu run`` exactly as a user types it (a
subprocess: FMUs, master and, for the experiment, a local ``--with-server lab`` emulator),
read back from its run folder.

``--quick`` shortens only the lab circle runs (their stop time); every other run is the
same in both modes, so their rows are the full table's. The rows of a shortened run show
their value but are not compared (see :class:`~.table.Row`): a circle fit over a part of
the lap is no reading of the report's number. Running them long enough instead would
cost as much as the full table: one lab circle run took 6.8 s at 16 s and 25.5 s at 45 s
here (a full lap needs 38 s), so the three would add about a minute to --quick's.
"""
from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from ...core.errors import RunError
from ...core.kinematics import inverse, jacobian_inverse
from ...core.params import REPORT
from ...core.paths import PathSpec, Trajectory
from ...core.units import MM
from .. import rundir

#: the report's 3 samples/s, as the controller's sample period [s]
PERIOD_3SPS = "0.3333333333333333"
#: [mm] the report's left shift of the experiment's circle
LEFT_SHIFT_MM = 5.0


@dataclass(frozen=True)
class RunSpec:
    """One run: a bundled scenario, --set items, emulator --param items (a lab run when
    given, or when ``lab``), the stop time of --quick (None: unchanged), and a guard [mm]
    to run under instead of the file's (0: none; written as a scenario variant)."""

    name: str
    scenario: str
    sets: tuple[str, ...] = ()
    lab: bool = False
    server_params: tuple[str, ...] = ()
    quick_stop: Optional[float] = None
    guard_mm: Optional[float] = None


def centre_lengths() -> tuple[float, float]:
    """(l1, l2) [m] at the centre of the report's circle (default path parameters)."""
    xs, ys = Trajectory(PathSpec.of("circle"), REPORT).curve_points(400)
    return inverse(float(np.mean(xs)), float(np.mean(ys)), REPORT)


def left_shift_offsets(shift_mm: float = LEFT_SHIFT_MM) -> tuple[float, float]:
    """LVDT offsets (o1, o2) [m] that move the real gripper ``shift_mm`` to the left at the
    report circle's centre with no vertical shift: the controller puts the *measured* point on
    the path, so the real point is off by -J o; o = J^-1 (shift, 0)."""
    a, _, c, _ = jacobian_inverse(*centre_lengths(), REPORT)
    return a * shift_mm * MM, c * shift_mm * MM


def l1_offset(shift_mm: float = LEFT_SHIFT_MM) -> float:
    """The offset on l1 alone [m] that moves the gripper ``shift_mm`` left at the circle's centre (dx/dl1 = l1/d)."""
    return shift_mm * MM * REPORT.d / centre_lengths()[0]


def specs() -> tuple[RunSpec, ...]:
    """Every run the table needs."""
    o1, o2 = left_shift_offsets()
    sps3 = (f"controller.sample_period={PERIOD_3SPS}",)
    both = (f"lvdt_offset={o1!r},{o2!r}",)
    return (RunSpec("sim_line", "line"), RunSpec("sim_sinusoid", "sinusoid"), RunSpec("sim_circle", "circle"),
            RunSpec("sim_line_100hz", "line", ("controller.sample_period=0.01",)),
            RunSpec("sim_line_3sps", "line_3sps"),
            RunSpec("lab_line", "line_hardware", sps3, lab=True),
            RunSpec("lab_line_limit", "line_hardware", sps3, server_params=("force_limit=11,11",), guard_mm=0.0),
            RunSpec("lab_line_offset", "line_hardware", sps3, server_params=both),
            RunSpec("lab_circle", "circle_hardware", sps3, lab=True, quick_stop=16.0),
            RunSpec("lab_circle_l1", "circle_hardware", sps3, server_params=(f"lvdt_offset={l1_offset()!r},0",),
                    quick_stop=16.0),
            RunSpec("lab_circle_both", "circle_hardware", sps3, server_params=both, quick_stop=16.0))


def full_stop(spec: RunSpec) -> float:
    """The stop time [s] of a run without --quick: its scenario file's [experiment] stop."""
    import tomllib

    from ...cosim.scenario import find_scenario

    source = find_scenario(spec.scenario)
    with open(source, "rb") as f:
        stop = tomllib.load(f).get("experiment", {}).get("stop")
    if not isinstance(stop, (int, float)):
        raise RunError(f"{source}: expected a number for [experiment] stop (the length of run {spec.name})")
    return float(stop)


def command(spec: RunSpec, scenario: str, out: Path, quick: bool) -> list[str]:
    """The ``ckc-fmu run`` command line of a run."""
    cmd = [sys.executable, "-m", "ckc_fmu", "run", scenario, "--out", str(out), "--quiet", "--no-plots"]
    for s in spec.sets:
        cmd += ["--set", s]
    if quick and spec.quick_stop is not None:
        cmd += ["--stop", repr(spec.quick_stop)]
    if spec.lab or spec.server_params:
        cmd += ["--with-server", "lab", *[f"--server-arg=--param={p}" for p in spec.server_params]]
    return cmd


def guarded_variant(spec: RunSpec, folder: Path) -> str:
    """The scenario to run: the bundled one, or a copy in ``folder`` with the guard replaced."""
    from ...cosim.scenario import find_scenario

    source = find_scenario(spec.scenario)
    if spec.guard_mm is None:
        return str(source)
    text = Path(source).read_text(encoding="utf-8")
    line = "max_tracking_error_mm = 50.0"
    if line not in text:
        raise RunError(f"{source}: expected '{line}' in its [guard] to make the variant {spec.name}")
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{spec.name}.toml"
    path.write_text(text.replace(line, f"max_tracking_error_mm = {spec.guard_mm!r}"), encoding="utf-8")
    return str(path)


def run_one(spec: RunSpec, out: Path, quick: bool) -> rundir.Run:
    """Run one spec into out/<name>/ and read the run folder back; RunError on exit status 2
    or a folder without results (a failed run, exit 1, is read back: its rows say how it failed)."""
    folder = out / spec.name
    cmd = command(spec, guarded_variant(spec, out / "variants"), folder, quick)
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode not in (0, 1) or not (folder / "results.csv").is_file():
        last = (r.stderr.strip().splitlines() or ["no message"])[-1]
        raise RunError(f"reproduce: run {spec.name} ({' '.join(cmd[2:])}) failed with status {r.returncode}: {last}")
    return rundir.load(folder)


def run_all(out: Path, quick: bool, progress: Callable[[str], None] = lambda s: None) -> dict[str, rundir.Run]:
    """Every run of :func:`specs`, by name."""
    runs = {}
    for spec in specs():
        progress(spec.name)
        runs[spec.name] = run_one(spec, out, quick)
    return runs
