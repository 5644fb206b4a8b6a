"""``ckc-fmu design``: PD gains by pole placement, closed-loop eigenvalues, sampled-loop stability.

Modes (combinable with ``--rates``):

* ``--poles P1,P2,P3,P4`` or ``--wn W1,W2 --zeta Z1,Z2``: design diagonal P and D gains at
  ``--at`` (default home) and print the poles achieved;
* ``--gains KP1,KP2,KD1,KD2`` (default the report's 2400,2600,20,20): analyse given gains.

Either way the closed-loop eigenvalues, natural frequencies and damping ratios are printed
at the configuration and as min/max over the three paths; ``--rates`` adds the sampled
loop's spectral radius against sample rate, the slowest stable rate and a PNG plot.
"""
from __future__ import annotations

import argparse
import json
import math

from ..core import bounds
from ..core.errors import CkcError, InputError
from ..core.params import REPORT_GAINS
from .common import parse_floats

#: the report's gains as the help text spells them ("2400,2600,20,20")
_REPORT = ",".join(f"{g:g}" for g in REPORT_GAINS)

#: rates [Hz] tabulated by ``--rates`` without a list
DEFAULT_RATES = (3.0, 10.0, 30.0, 50.0, 100.0, 200.0, 500.0, 1000.0, 2000.0)
#: where --rates draws its plot without --plot (never into the current folder itself)
DEFAULT_PLOT = "results/design/spectral_radius.png"


def register(sub: argparse._SubParsersAction) -> None:
    ap = sub.add_parser(
        "design", help="gain design by pole placement, closed-loop eigenvalues, sampled-loop stability",
        description="Design the diagonal PD gains of eq. (18) by pole placement (exact solution of the "
                    "characteristic-polynomial equations, least squares when no exact non-negative gains "
                    "exist), or analyse given gains: closed-loop eigenvalues, natural frequencies and "
                    "damping at a configuration and over the three paths, and the sampled loop's "
                    "spectral radius against sample rate (zero-order hold, backward-difference velocity).")
    ap.add_argument("--poles", metavar="P1,P2,P3,P4",
                    help="four closed-loop poles [1/s], complex as a+bj, conjugate pairs, e.g. "
                         "-16.95+61.83j,-16.95-61.83j,-16.95+64.58j,-16.95-64.58j (first pair -> axis 1)")
    ap.add_argument("--wn", metavar="W1,W2", help="per-axis natural frequencies [rad/s] (with --zeta)")
    ap.add_argument("--zeta", metavar="Z1,Z2", help="per-axis damping ratios [1] (with --wn)")
    ap.add_argument("--gains", metavar="KP1,KP2,KD1,KD2",
                    help=f"analyse these gains [N/m, N/m, N s/m, N s/m] (default the report's {_REPORT})")
    ap.add_argument("--at", metavar="L1,L2", help="configuration, link lengths in metres (default home, 0.838,0.859)")
    ap.add_argument("--rates", nargs="?", const="", default=None, metavar="F1,F2,...",
                    help="sampled-loop spectral radius at these rates [Hz] (default 3,10,30,50,100,200,500,1000,2000), "
                         "the slowest stable rate and a plot")
    ap.add_argument("--gravity-feedforward", action="store_true",
                    help="--rates: the loop with gravity feed-forward G(l_k) added at each sample (P -> P - K)")
    ap.add_argument("--plot", metavar="FILE.png",
                    help=f"where --rates writes its plot (default {DEFAULT_PLOT}; with --json only when given)")
    ap.add_argument("--path-points", default="60", metavar="N",
                    help="configurations sampled along each path for the workspace min/max (default 60, "
                         f"{bounds.PATH_POINTS[0]} to {bounds.PATH_POINTS[1]:,})")
    ap.add_argument("--json", action="store_true", help="print everything as one JSON object")
    ap.set_defaults(func=run)


def parse_poles(text: str) -> list[complex]:
    """'a+bj,c-dj,...' -> complex poles [1/s], each of magnitude in core.bounds.POLE_RANGE;
    InputError naming --poles otherwise."""
    out = []
    parts = text.split(",")
    if len(parts) > bounds.MAX_LIST:
        raise InputError(f"--poles: {len(parts)} poles; expected 4")
    for part in parts:
        s = part.strip().replace(" ", "").replace("i", "j")
        try:
            v = complex(s)
        except ValueError:
            raise InputError(f"--poles {text!r}: {part.strip()!r} is not a number (expected comma-separated "
                             f"poles like -16.95+61.83j)") from None
        if not (math.isfinite(v.real) and math.isfinite(v.imag)):
            raise InputError(f"--poles {text!r}: pole {part.strip()!r} is not finite")
        bounds.finite(f"--poles {text!r}: pole {part.strip()}", abs(v), *bounds.POLE_RANGE, unit="1/s",
                      what="a pole of magnitude")
        out.append(v)
    return out


def _c(v: complex) -> list[float]:
    return [float(v.real), float(v.imag)]


def _fmt(v: complex) -> str:
    return f"{v.real:9.3f} {'+' if v.imag >= 0 else '-'} {abs(v.imag):8.3f}j"


def run(args: argparse.Namespace) -> int:
    from ..core.params import REPORT

    p = REPORT
    l1, l2, x, y = _configuration(args, p)
    design, gains = _gains(args, l1, l2, p)
    out = _analysis(gains, (l1, l2), (x, y), p, args.path_points)
    if design is not None:
        out["design"] = {"method": design.method, "exact": design.exact,
                         "requested": [_c(v) for v in design.requested],
                         "achieved": [_c(v) for v in design.achieved],
                         "max_relative_pole_error": design.max_pole_error}
    if args.rates is not None:
        out["sampled"] = _sampled(args, gains, l1, l2, p)
    if args.json:
        print(json.dumps(out))
    else:
        _print(out, design)
    return 0


def _configuration(args: argparse.Namespace, p) -> tuple[float, float, float, float]:
    """(l1, l2) [m] of --at (default home) and the gripper (x, y) [m] there; checks --path-points."""
    from ..core.kinematics import check_lengths, forward

    l1, l2 = parse_floats(args.at, 2, "--at", "L1,L2 in metres") if args.at else p.home
    try:
        check_lengths(l1, l2, p)
        x, y = forward(l1, l2, p)
    except ValueError as exc:
        raise InputError(f"--at {l1:g},{l2:g}: {exc}") from None
    args.path_points = bounds.parse_count("--path-points", args.path_points, *bounds.PATH_POINTS,
                                          what="a number of configurations per path")
    return l1, l2, x, y


def _gains(args: argparse.Namespace, l1: float, l2: float, p) -> tuple:
    """(the pole-placement Design or None, the gains to analyse): --poles/--wn/--zeta, --gains or the report's."""
    from ..analysis import design as D

    if args.poles is None and args.wn is None and args.zeta is None:
        if args.gains is None:
            return None, REPORT_GAINS
        gains = tuple(parse_floats(args.gains, 4, "--gains", "KP1,KP2,KD1,KD2 in N/m and N s/m"))
        if min(gains) < 0.0:
            raise InputError(f"--gains {args.gains!r}: gains must be non-negative")
        for g in gains:
            bounds.finite(f"--gains {args.gains!r}", g, 0.0, bounds.GAIN_MAX, what="a gain (N/m or N s/m)")
        return None, gains
    if args.gains is not None:
        raise InputError("--gains analyses given gains; it cannot be combined with --poles/--wn/--zeta")
    poles, what = _poles(args)
    try:
        design = D.place(poles, l1, l2, p)
    except CkcError as exc:
        raise InputError(f"{what}: {exc}") from None
    except (ValueError, ArithmeticError) as exc:  # e.g. poles so far out that the fit overflows
        raise InputError(f"{what}: cannot place these poles (numerical failure: {exc})") from None
    return design, design.gains


def _poles(args: argparse.Namespace) -> tuple[list[complex], str]:
    """The requested poles [1/s] of --poles or --wn/--zeta, and the flag that gave them."""
    from ..analysis import design as D

    if args.poles is not None:
        if args.wn is not None or args.zeta is not None:
            raise InputError("give either --poles or --wn/--zeta, not both")
        return parse_poles(args.poles), "--poles"
    if args.wn is None or args.zeta is None:
        raise InputError("--wn and --zeta go together (per-axis natural frequency and damping ratio)")
    wn = parse_floats(args.wn, 2, "--wn", "W1,W2 in rad/s")
    ze = parse_floats(args.zeta, 2, "--zeta", "Z1,Z2")
    try:
        D.axis_poles(wn, ze)  # its own messages first (a damping ratio <= 0: not in the left half-plane)
    except CkcError as exc:
        raise InputError(f"--wn {args.wn} --zeta {args.zeta}: {exc}") from None
    for v in wn:
        bounds.finite(f"--wn {args.wn}", v, *bounds.WN_RANGE, unit="rad/s", what="a natural frequency")
    for v in ze:
        bounds.finite(f"--zeta {args.zeta}", v, *bounds.ZETA_RANGE, what="a damping ratio")
    try:
        return D.axis_poles(wn, ze), "--wn/--zeta"
    except CkcError as exc:
        raise InputError(f"--wn {args.wn} --zeta {args.zeta}: {exc}") from None


def _analysis(gains, at: tuple[float, float], gripper: tuple[float, float], p, path_points: int) -> dict:
    """Eigenvalues, modes and stability at the configuration and over the three paths."""
    from ..analysis import design as D

    ev = D.eigenvalues(gains, *at, p)
    return {"at": list(at), "gripper": list(gripper),
            "gains": dict(zip(("kp1", "kp2", "kd1", "kd2"), map(float, gains))),
            "eigenvalues": [_c(v) for v in ev],
            "modes": [{"wn": m["wn"], "zeta": m["zeta"]} for m in D.modes(ev)],
            "stable": bool(max(v.real for v in ev) < 0.0),
            "workspace": D.workspace_modes(gains, p, path_points)}


def _sampled(args: argparse.Namespace, gains, l1: float, l2: float, p) -> dict:
    """--rates: the sampled loop's spectral radius at the rates, the slowest stable rate, the plot."""
    import numpy as np

    from ..analysis import design as D

    rates = list(DEFAULT_RATES) if args.rates == "" else parse_floats(args.rates, None, "--rates", "rates in Hz")
    if any(f <= 0.0 for f in rates):
        raise InputError(f"--rates {args.rates!r}: sample rates must be positive (Hz)")
    for f in rates:
        bounds.finite(f"--rates {bounds.show(args.rates)}", f, *bounds.RATE_RANGE, unit="Hz", what="a sample rate")
    ff = bool(args.gravity_feedforward)
    rho = [D.spectral_radius(gains, f, l1, l2, p, ff) for f in rates]
    f_star = D.slowest_stable_rate(gains, l1, l2, p, gravity_feedforward=ff)
    curve_f = np.geomspace(1.0, 5000.0, 300)
    curve_rho = [D.spectral_radius(gains, f, l1, l2, p, ff) for f in curve_f]
    plot = args.plot or (None if args.json else DEFAULT_PLOT)
    if plot is None:
        return {"rates": rates, "spectral_radius": rho, "slowest_stable_rate": f_star,
                "gravity_feedforward": ff, "plot": None}
    from .common import output_file

    output_file(plot, "--plot")
    try:
        D.plot_spectral_radius(curve_f, curve_rho, plot, f_star,
                               f"sampled PD loop at l = ({l1:.4f}, {l2:.4f}) m, gains "
                               f"{', '.join(f'{g:.4g}' for g in gains)}"
                               + (", gravity feed-forward" if ff else ""))
    except OSError as exc:
        raise InputError(f"--plot {plot!r}: cannot write the plot: {exc}") from None
    return {"rates": rates, "spectral_radius": rho, "slowest_stable_rate": f_star,
            "gravity_feedforward": ff, "plot": str(plot)}


def _print(out: dict, design) -> None:
    """The analysis as text."""
    (l1, l2), (x, y) = out["at"], out["gripper"]
    print(f"Configuration l1 = {l1:.4f} m, l2 = {l2:.4f} m (gripper x = {x:.5f} m, y = {y:.5f} m)")
    if design is not None:
        print(f"Pole placement ({design.method}):")
        print("  requested poles [1/s]: " + ", ".join(_fmt(v) for v in design.requested))
        print("  achieved  poles [1/s]: " + ", ".join(_fmt(v) for v in design.achieved))
        print(f"  {'exact' if design.exact else 'NOT exact (best non-negative fit)'}: "
              f"largest relative pole error {design.max_pole_error:.3g}")
    print("Gains: kp1 = {:.6g} N/m, kp2 = {:.6g} N/m, kd1 = {:.6g} N s/m, kd2 = {:.6g} N s/m".format(
        *out["gains"].values()))
    ev = [complex(*v) for v in out["eigenvalues"]]
    print("Closed-loop eigenvalues [1/s]: " + ", ".join(_fmt(v) for v in ev) + ("" if out["stable"] else "  (UNSTABLE)"))
    for i, m in enumerate(out["modes"], 1):
        print(f"  mode {i}: wn = {m['wn']:.4f} rad/s, zeta = {m['zeta']:.4f}")
    _print_workspace(out["workspace"])
    if "sampled" in out:
        _print_sampled(out["sampled"])


def _print_workspace(ws: dict) -> None:
    print(f"Over the three paths ({ws['configurations']} configurations, l1 {ws['l1_range'][0]:.3f}-"
          f"{ws['l1_range'][1]:.3f} m, l2 {ws['l2_range'][0]:.3f}-{ws['l2_range'][1]:.3f} m):")
    for i, m in enumerate(ws["modes"], 1):
        print(f"  mode {i}: wn {m['wn_min']:.4f} .. {m['wn_max']:.4f} rad/s, zeta {m['zeta_min']:.4f} .. "
              f"{m['zeta_max']:.4f}")
    print(f"  largest real part {ws['max_real_part']:.4f} 1/s")


def _print_sampled(s: dict) -> None:
    print("Sampled loop (zero-order-hold force, backward-difference velocity over one sample"
          + (", gravity feed-forward" if s["gravity_feedforward"] else "") + "):")
    for f, r in zip(s["rates"], s["spectral_radius"]):
        print(f"  {f:9.4g} Hz: spectral radius {r:.6g}{'' if r < 1.0 else '  UNSTABLE'}")
    fs = s["slowest_stable_rate"]
    print(f"  slowest stable rate: {fs:.4f} Hz" if fs is not None else "  unstable at every rate scanned")
    print(f"  plot: {s['plot']}")
