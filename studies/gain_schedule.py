"""Study: fixed versus scheduled gains on the three paths (max and rms path deviation).

Two designs, each run with fixed gains and with the CartesianPD FMU's ``gain_schedule``:

* **report**: the report's gains (2400, 2600, 20, 20); the schedule keeps the poles these
  gains have at home (-16.95 +- 61.83j, -16.95 +- 64.58j);
* **soft**: both axes at wn = 20 rad/s, zeta = 0.7, designed at home by ``ckc-fmu design``
  (gains ~ 190-230 N/m, ~15-18 N s/m), with gravity feed-forward (without it the sag would
  be ~2.5 cm). Here the gravity stiffness K (25-33 N/m on the paths) is no longer small
  against P, so the fixed gains' poles drift by several per cent along the paths.

Also tabulates, from the linearization, how far the fixed gains' poles drift over the paths
(``ckc_fmu.analysis.design.workspace_modes``): the reason the schedule can or cannot help.

Run: ``python studies/gain_schedule.py [--out DIR]`` (about 12 runs, ~1 min).
"""
from __future__ import annotations

import sys

from _common import SCENARIOS, out_dir, run, write_tables

from ckc_fmu.analysis import design as D
from ckc_fmu.core.params import REPORT as P

PATHS = ("line", "sinusoid", "circle")


def designs() -> dict[str, dict]:
    soft = D.place(D.axis_poles([20.0, 20.0], [0.7, 0.7]), *P.home, P)
    assert soft.exact
    return {
        "report": {"gains": D.REPORT_GAINS, "sets": [], "sched": []},
        "soft": {"gains": soft.gains, "sets": ["controller.gravity_feedforward=true"],
                 "sched": ["controller.schedule_wn1=20.0", "controller.schedule_wn2=20.0",
                           "controller.schedule_zeta1=0.7", "controller.schedule_zeta2=0.7"]},
    }


def main(argv: list[str]) -> int:
    out = out_dir("gain_schedule", argv, __doc__)
    rows = []
    drift_rows = []
    for dname, d in designs().items():
        g = d["gains"]
        gsets = [f"controller.kp1={g[0]!r}", f"controller.kp2={g[1]!r}", f"controller.kd1={g[2]!r}",
                 f"controller.kd2={g[3]!r}"]
        ws = D.workspace_modes(g, P, 60)
        home = D.modes(D.eigenvalues(g, *P.home, P))
        for i, m in enumerate(ws["modes"]):
            drift_rows.append([dname, i + 1, home[i]["wn"], m["wn_min"], m["wn_max"], home[i]["zeta"],
                               m["zeta_min"], m["zeta_max"]])
        for path in PATHS:
            res = {}
            for mode in ("fixed", "scheduled"):
                sets = gsets + d["sets"] + (["controller.gain_schedule=true"] + d["sched"] if mode == "scheduled" else [])
                info = run(SCENARIOS / f"{path}.toml", out / "runs" / f"{dname}_{path}_{mode}", sets)
                if info["returncode"] != 0:
                    raise SystemExit(f"{dname}/{path}/{mode}: run failed: {info['stderr']}")
                res[mode] = info["metrics"]
                print(f"{dname:7s} {path:9s} {mode:9s} max {res[mode]['max_path_deviation_mm']:.4f} mm  "
                      f"rms {res[mode]['rms_path_deviation_mm']:.4f} mm", flush=True)
            f, s = res["fixed"], res["scheduled"]
            rows.append([dname, path, f["max_path_deviation_mm"], s["max_path_deviation_mm"],
                         s["max_path_deviation_mm"] - f["max_path_deviation_mm"],
                         f["rms_path_deviation_mm"], s["rms_path_deviation_mm"],
                         s["rms_path_deviation_mm"] - f["rms_path_deviation_mm"]])
    header = ["design", "path", "max dev fixed [mm]", "max dev scheduled [mm]", "max: sched - fixed [mm]",
              "rms dev fixed [mm]", "rms dev scheduled [mm]", "rms: sched - fixed [mm]"]
    write_tables(out, "gain_schedule", header, rows,
                 "Path deviation = geometric distance from the gripper to the desired curve over the tracking "
                 "window (ckc_fmu.analysis.metrics). Controller at 1 kHz, CkcPlant, master step 1 ms.")
    write_tables(out, "pole_drift", ["design", "mode", "wn home [rad/s]", "wn min", "wn max", "zeta home",
                                     "zeta min", "zeta max"], drift_rows,
                 "Closed-loop modes of the FIXED gains over 180 configurations on the three paths "
                 "(linearized); the schedule holds them at the home values.")
    plot(out, rows)
    print((out / "gain_schedule.md").read_text())
    print((out / "pole_drift.md").read_text())
    return 0


def plot(out, rows) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    labels = [f"{r[0]}\n{r[1]}" for r in rows]
    x = np.arange(len(rows))
    for ax, (i_f, i_s, what) in zip(axes, ((2, 3, "max"), (5, 6, "rms"))):
        ax.bar(x - 0.2, [r[i_f] for r in rows], 0.4, label="fixed gains")
        ax.bar(x + 0.2, [r[i_s] for r in rows], 0.4, label="scheduled gains")
        ax.set_xticks(x, labels, fontsize=8)
        ax.set_ylabel(f"{what} path deviation [mm]")
        ax.grid(True, axis="y", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Fixed vs scheduled gains (report gains; soft design wn = 20 rad/s, zeta = 0.7 with gravity FF)",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "gain_schedule.png", dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
