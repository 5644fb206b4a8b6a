"""The report's experiment, emulated: the unchanged controller at 3 samples/s against the
``lab`` emulator on the three paths, beside the report's experimental figures.

    python studies/hardware_experiment.py [--out DIR] [--paths line circle sinusoid] [--variants]

Each run is ``ckc-fmu run scenarios/<path>_hardware.toml --with-server lab --set
controller.sample_period=1/3`` (the scenario's controller, gains and path unchanged), so this
is exactly what a user runs. ``--variants`` repeats the runs with one emulator assumption
switched off at a time (Coulomb friction, backlash, sensor noise and quantization, the
actuator mismatch, the back-EMF damping; and the bare ``ideal`` model), which shows which
assumption drives which figure. Prints a markdown table; writes ``experiment.json``.

Besides the master's metrics it reports ``length_ratio``: the actual over the desired path
length travelled in the tracking window, both from positions decimated to 10 Hz (mean path
speed ratio). The master's ``velocity_ratio`` averages the speed magnitude of the plant's
measured rates, which sensor noise biases upwards; the length ratio has almost no such bias
(but a path that cuts the sinusoid's wiggles is shorter).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from _common import SCENARIOS, load, read_csv, run

import numpy as np

from ckc_fmu.analysis.models import column, instance
from ckc_fmu.core.roles import CONTROLLER, GRIPPER, PATH, PLANT, SETPOINT

SAMPLE_PERIOD = "0.3333333333333333"    # the report's 3 samples/s

#: the variant with every emulator assumption on (the one whose plots are drawn)
LAB = "lab (all assumptions)"
#: variant name -> (emulator profile, robot-server --param overrides)
VARIANTS: dict[str, tuple[str, tuple[str, ...]]] = {
    LAB: ("lab", ()),
    "no Coulomb friction": ("lab", ("coulomb=0",)),
    "no backlash": ("lab", ("backlash=0",)),
    "exact sensors": ("lab", ("lvdt_noise=0", "adc_bits=30")),
    "identical actuators": ("lab", ("torque_constant=0.043", "coulomb=0.008", "backlash=0.0001")),
    "no back-EMF damping": ("lab", ("resistance=2000", "inductance=2.0")),
    "ideal (bare model)": ("ideal", ()),
}

#: the report's experiment at 3 samples/s (section 4)
REPORT = {
    "line": "steady-state max deviation 3 mm; velocity 31 % of desired",
    "sinusoid": "good tracking, disturbances in the transient",
    "circle": "shifted left 5 mm, compressed vertically 3 mm",
}


def run_one(path: str, variant: str, out: Path) -> dict:
    """One run of scenarios/<path>_hardware.toml against the variant's emulator: a table row."""
    profile, params = VARIANTS[variant]
    file = SCENARIOS / f"{path}_hardware.toml"
    scenario = load(file)
    sets = [f"{instance(scenario, CONTROLLER)}.sample_period={SAMPLE_PERIOD}"]
    extra = ["--with-server", profile, *[f"--server-arg=--param={p}" for p in params]]
    info = run(file, out, sets, extra, plots=variant == LAB)
    row = {"path": path, "variant": variant, "exit": info["returncode"], "completed": bool(info.get("completed"))}
    if info["returncode"] != 0:
        err = info.get("error")
        row["error"] = err if isinstance(err, str) and err else (info["stderr"].splitlines() or ["?"])[-1]
        return row
    m = info["metrics"]
    row.update({k: m[k] for k in ("max_path_deviation_mm", "rms_path_deviation_mm", "max_tracking_error_mm",
                                  "velocity_ratio")})
    if m.get("circle_fit"):
        row.update({k: m["circle_fit"][k] for k in ("centre_shift_x_mm", "centre_shift_y_mm",
                                                   "size_error_x_mm", "size_error_y_mm")})
    row["length_ratio"] = length_ratio(out / "results.csv", scenario, *m["window"])
    return row


def length_ratio(csv: Path, scenario, t0: float, t1: float) -> float:
    """Actual over desired path length in [t0, t1] from positions decimated to 10 Hz [1]:
    the plant's gripper against the path's set-point (the scenario's [metrics] instances)."""
    col = read_csv(csv)
    t = np.array(col["time"])
    idx = np.searchsorted(t, np.arange(t0, t1, 0.1))
    idx = idx[idx < len(t)]

    def length(role, ports) -> float:
        x, y = (np.array(col[column(scenario, role, n)])[idx] for n in ports)
        return float(np.sum(np.hypot(np.diff(x), np.diff(y))))
    return length(PLANT, GRIPPER) / length(PATH, SETPOINT)


def table(rows: list[dict]) -> str:
    out = ["| path | emulator | max dev. [mm] | rms dev. [mm] | max track. err. [mm] | velocity ratio "
           "(master / path length) | circle centre shift x, y [mm] | circle size error w, h [mm] |",
           "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["exit"] != 0:
            out.append(f"| {r['path']} | {r['variant']} | run failed: {r.get('error', '')[:90]} | | | | | |")
            continue
        circ = ("", "")
        if "centre_shift_x_mm" in r:
            circ = (f"{r['centre_shift_x_mm']:+.1f}, {r['centre_shift_y_mm']:+.1f}",
                    f"{r['size_error_x_mm']:+.1f}, {r['size_error_y_mm']:+.1f}")
        out.append(f"| {r['path']} | {r['variant']} | {r['max_path_deviation_mm']:.2f} | "
                   f"{r['rms_path_deviation_mm']:.2f} | {r['max_tracking_error_mm']:.1f} | "
                   f"{100 * r['velocity_ratio']:.0f} % / {100 * r['length_ratio']:.0f} % | {circ[0]} | {circ[1]} |")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python studies/hardware_experiment.py",
                                 description=" ".join(__doc__.split("\n\n")[0].split()))
    ap.add_argument("--out", default="results/experiment", metavar="DIR",
                    help="output folder (default results/experiment)")
    ap.add_argument("--paths", nargs="+", default=["line", "sinusoid", "circle"],
                    choices=("line", "sinusoid", "circle"), metavar="PATH",
                    help="the paths to run: line, sinusoid, circle (default all three)")
    ap.add_argument("--variants", action="store_true", help="also run the one-assumption-off variants")
    a = ap.parse_args(argv)
    out = Path(a.out).resolve()   # the runs start in the repository's root
    names = list(VARIANTS) if a.variants else [LAB]
    rows = []
    for path in a.paths:
        for v in names:
            slug = v.split(" (")[0].replace(" ", "_").replace("-", "")
            rows.append(run_one(path, v, out / path / slug))
            print(table(rows[-1:]).splitlines()[-1], flush=True)
    out.mkdir(parents=True, exist_ok=True)
    (out / "experiment.json").write_text(json.dumps(rows, indent=1) + "\n")
    print()
    print("report's experiment (3 samples/s): " + "; ".join(f"{k}: {v}" for k, v in REPORT.items()))
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
