"""Study: with versus without gravity feed-forward (report gains, controller at 1 kHz).

* the three paths: max and rms path deviation with and without ``gravity_feedforward``;
* holding still at home (``studies/hold_home.toml``, zero path speed): the static sag of
  each link at the end of the run, against the prediction P^-1 G(home) (MODEL.md: about
  2.3 mm / 1.8 mm) and the slightly smaller (P + K)^-1 G(home) that includes gravity's
  own stiffness K = dG/dl.

Run: ``python studies/gravity_feedforward.py [--out DIR]`` (8 runs, ~1 min).
"""
from __future__ import annotations

import sys
from pathlib import Path

from _common import SCENARIOS, load, out_dir, read_csv, run, write_tables

import numpy as np

from ckc_fmu.analysis import design as D
from ckc_fmu.analysis.models import column
from ckc_fmu.core.dynamics import gravity
from ckc_fmu.core.params import REPORT as P
from ckc_fmu.core.roles import CONTROLLER, GRIPPER, PLANT
from ckc_fmu.core.units import MM

PATHS = ("line", "sinusoid", "circle")
HOLD = Path(__file__).resolve().parent / "hold_home.toml"


def main(argv: list[str]) -> int:
    out = out_dir("gravity_feedforward", argv, __doc__)
    rows = []
    for path in PATHS:
        res = {}
        for ff in (False, True):
            info = run(SCENARIOS / f"{path}.toml", out / "runs" / f"{path}_ff_{str(ff).lower()}",
                       [f"controller.gravity_feedforward={str(ff).lower()}"])
            if info["returncode"] != 0:
                raise SystemExit(f"{path} ff={ff}: run failed: {info['stderr']}")
            res[ff] = info["metrics"]
            print(f"{path:9s} ff={ff!s:5s} max {res[ff]['max_path_deviation_mm']:.4f} mm  "
                  f"rms {res[ff]['rms_path_deviation_mm']:.4f} mm", flush=True)
        rows.append([path, res[False]["max_path_deviation_mm"], res[True]["max_path_deviation_mm"],
                     res[False]["rms_path_deviation_mm"], res[True]["rms_path_deviation_mm"],
                     res[False]["max_tracking_error_mm"], res[True]["max_tracking_error_mm"]])
    write_tables(out, "gravity_feedforward",
                 ["path", "max dev without FF [mm]", "max dev with FF [mm]", "rms dev without FF [mm]",
                  "rms dev with FF [mm]", "max tracking err without FF [mm]", "max tracking err with FF [mm]"],
                 rows, f"Report gains ({', '.join(f'{g:g}' for g in D.REPORT_GAINS)}), controller at 1 kHz, "
                 "CkcPlant, master step 1 ms.")

    g = np.array(gravity(*P.home, P))
    kp = np.diag(D.REPORT_GAINS[:2])
    k11, k22, k12 = D.stiffness(*P.home, P)
    pred_p = -np.linalg.solve(kp, g)
    pred_pk = -np.linalg.solve(kp + np.array([[k11, k12], [k12, k22]]), g)
    hold = load(HOLD)
    hold_rows, traces = [], {}
    for ff in (False, True):
        row, traces[ff] = hold_still(hold, out / "runs" / f"hold_ff_{str(ff).lower()}", ff)
        hold_rows.append(row)
    hold_rows.append(["prediction P^-1 G(home)", pred_p[0] / MM, pred_p[1] / MM, ""])
    hold_rows.append(["prediction (P + K)^-1 G(home)", pred_pk[0] / MM, pred_pk[1] / MM, ""])
    write_tables(out, "static_sag", ["case", "sag l1 [mm]", "sag l2 [mm]", "gripper offset [mm]"], hold_rows,
                 "Hold still at home for 2 s (set-point home, at rest); sag = final link length - home "
                 "(positive: the link extends under gravity).")
    plot(out, rows, traces)
    for name in ("gravity_feedforward", "static_sag"):
        print((out / f"{name}.md").read_text())
    return 0


def hold_still(hold, d: Path, ff: bool) -> tuple[list, dict]:
    """Run hold_home.toml with or without feed-forward: the table row (sags and gripper offset
    [mm]) and the plant's link lengths over time (port -> values, with "time")."""
    info = run(HOLD, d, [f"controller.gravity_feedforward={str(ff).lower()}"])
    if info["returncode"] != 0:
        raise SystemExit(f"hold ff={ff}: run failed: {info['stderr']}")
    col = read_csv(d / "results.csv")
    plant = {port: np.array(col[column(hold, PLANT, port)]) for port in PLANT.outputs}
    # the controller's measured position at its first sample: where the gripper started
    start = [col[column(hold, CONTROLLER, n)][0] for n in GRIPPER]
    sag = np.array([plant["l1"][-1] - P.home_l1, plant["l2"][-1] - P.home_l2])
    dx = np.hypot(*(plant[n][-1] - s for n, s in zip(GRIPPER, start)))
    row = ["with FF" if ff else "without FF", sag[0] / MM, sag[1] / MM, dx / MM]
    return row, {"time": np.array(col["time"]), **plant}


def plot(out, rows, traces) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    x = np.arange(len(rows))
    ax = axes[0]
    ax.bar(x - 0.2, [r[1] for r in rows], 0.4, label="without gravity FF (report)")
    ax.bar(x + 0.2, [r[2] for r in rows], 0.4, label="with gravity FF")
    ax.set_xticks(x, [r[0] for r in rows])
    ax.set_yscale("log")
    ax.set_ylim(top=200.0)   # room for the legend
    ax.set_ylabel("max path deviation [mm]")
    ax.grid(True, axis="y", which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax = axes[1]
    for ff, trace in traces.items():
        for name, home, ls in (("l1", P.home_l1, "-"), ("l2", P.home_l2, "--")):
            ax.plot(trace["time"], (trace[name] - home) / MM, ls, label=f"{name} {'with' if ff else 'without'} FF")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("link length - home [mm]")
    ax.set_title("holding still at home", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "gravity_feedforward.png", dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
