"""Study: tracking quality against controller sample rate on the line (the report's conclusion (a)).

The line scenario with the report's gains, the controller's ``sample_period`` set to
k x 0.5 ms (k in ``KS``: 2 kHz down to 50 Hz) and the master stepping at 0.5 ms, so that
every sample instant is a communication point. For each rate: max and rms path deviation,
max tracking error, velocity ratio (master runs), and the sampled loop's spectral radius at
home from ``ckc_fmu.analysis.design`` (the linear prediction). The slowest stable rate of the
linearized sampled loop is 93.9 Hz (``ckc-fmu design --rates``); rates below it diverge and
the scenario's guard stops the run (exit status 1), reported as "unstable".

Also runs each rate with gravity feed-forward, to separate the sampling effect from the
gravity sag that dominates the report-gain deviation.

Run: ``python studies/sample_rate.py [--out DIR]`` (20 runs, ~2 min).
"""
from __future__ import annotations

import sys

from _common import SCENARIOS, out_dir, run, write_tables

from ckc_fmu.analysis import design as D
from ckc_fmu.core.params import REPORT as P

STEP = 0.5e-3
KS = (1, 2, 4, 5, 10, 16, 20, 21, 22, 40)


def main(argv: list[str]) -> int:
    out = out_dir("sample_rate", argv, __doc__)
    f_star = D.slowest_stable_rate(D.REPORT_GAINS, *P.home, P)
    f_star_ff = D.slowest_stable_rate(D.REPORT_GAINS, *P.home, P, gravity_feedforward=True)
    rows = []
    for k in KS:
        T = k * STEP
        rate = 1.0 / T
        rho = D.spectral_radius(D.REPORT_GAINS, rate, *P.home, P)
        rho_ff = D.spectral_radius(D.REPORT_GAINS, rate, *P.home, P, gravity_feedforward=True)
        row = [rate, T * 1e3, rho, rho_ff]
        for ff in (False, True):
            info = run(SCENARIOS / "line.toml", out / "runs" / f"k{k}_ff_{str(ff).lower()}",
                       [f"controller.sample_period={T!r}", f"controller.gravity_feedforward={str(ff).lower()}"],
                       ["--step", repr(STEP)])
            if info["returncode"] == 0:
                m = info["metrics"]
                row += [m["max_path_deviation_mm"], m["rms_path_deviation_mm"], m["max_tracking_error_mm"],
                        m["velocity_ratio"]]
                print(f"{rate:8.2f} Hz rho {rho:.5f} ff={ff!s:5s} max {m['max_path_deviation_mm']:.4f} mm "
                      f"rms {m['rms_path_deviation_mm']:.4f} mm", flush=True)
            else:
                last = info["stderr"].splitlines()[-1] if info["stderr"] else "run failed"
                row += ["unstable", "unstable", "unstable", ""]
                print(f"{rate:8.2f} Hz rho {rho:.5f} ff={ff!s:5s} UNSTABLE: {last}", flush=True)
        rows.append(row)
    header = ["rate [Hz]", "period [ms]", "spectral radius (linear)", "spectral radius, gravity FF (linear)",
              "max dev [mm]", "rms dev [mm]", "max tracking err [mm]", "velocity ratio",
              "max dev, gravity FF [mm]", "rms dev, gravity FF [mm]", "max tracking err, gravity FF [mm]",
              "velocity ratio, gravity FF"]
    write_tables(out, "sample_rate", header, rows,
                 f"Line scenario, report gains, master step {STEP * 1e3:g} ms, controller sample period k x "
                 f"{STEP * 1e3:g} ms. Slowest stable rate of the linearized sampled loop: {f_star:.2f} Hz "
                 f"({f_star_ff:.2f} Hz with gravity feed-forward). "
                 f"'unstable': the run diverged and the scenario guard (50 mm) stopped it.")
    plot(out, rows, f_star)
    print((out / "sample_rate.md").read_text())
    return 0


def plot(out, rows, f_star) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    ok = [r for r in rows if not isinstance(r[4], str)]
    okf = [r for r in rows if not isinstance(r[8], str)]
    ax = axes[0]
    ax.loglog([r[0] for r in ok], [r[4] for r in ok], "o-", label="max, no FF (report)")
    ax.loglog([r[0] for r in ok], [r[5] for r in ok], "s--", label="rms, no FF (report)")
    ax.loglog([r[0] for r in okf], [r[8] for r in okf], "o-", label="max, gravity FF")
    ax.loglog([r[0] for r in okf], [r[9] for r in okf], "s--", label="rms, gravity FF")
    ax.axvline(f_star, color="C3", ls=":", lw=1, label=f"slowest stable rate {f_star:.1f} Hz")
    ax.set_xlabel("controller sample rate [Hz]")
    ax.set_ylabel("path deviation on the line [mm]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    ax = axes[1]
    ax.semilogx([r[0] for r in rows], [r[2] for r in rows], "o-", label="no FF")
    ax.semilogx([r[0] for r in rows], [r[3] for r in rows], "s--", label="gravity FF")
    ax.legend(fontsize=7)
    ax.axhline(1.0, color="k", ls="--", lw=0.8)
    ax.axvline(f_star, color="C3", ls=":", lw=1)
    ax.set_xlabel("controller sample rate [Hz]")
    ax.set_ylabel("spectral radius of the sampled loop")
    ax.grid(True, which="both", alpha=0.3)
    fig.suptitle("Line, report gains: tracking against controller sample rate", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "sample_rate.png", dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
