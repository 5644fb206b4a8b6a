"""Our values of the rows computed without a run (linearization, pole placement, eigenvalues,
the sampled loop's spectral radius at 3 samples/s, the static effect of a drive force offset).
key -> (value, text, source)."""
from __future__ import annotations

import numpy as np

from ...core.kinematics import jacobian, jacobian_inverse
from ...core.params import REPORT, REPORT_GAINS
from ...core.units import MM
from ..design import eigenvalues, place, spectral_radius
from ..linearize import gravity_jacobian, linearize
from .runs import LEFT_SHIFT_MM, centre_lengths

#: the closed-loop poles of MODEL.md (the report gains' own, rounded) [1/s]
MODEL_POLES = (complex(-16.95, 61.83), complex(-16.95, -61.83), complex(-16.95, 64.58), complex(-16.95, -64.58))
#: the report's data-acquisition rate [Hz]
REPORT_RATE = 3.0


def design_values(p=REPORT) -> dict:
    """key -> (value, text, source) for every design row."""
    l1, l2 = p.home
    a, b, _ = linearize(l1, l2, p)
    lin = "analysis.linearize.linearize at home"
    out = {k: (float(a[i, j]), f"{a[i, j]:.2f}", lin) for k, (i, j) in
           {"A31": (2, 0), "A32": (2, 1), "A41": (3, 0), "A42": (3, 1)}.items()}
    out.update({k: (float(b[i, j]), f"{b[i, j]:.3f}", lin) for k, (i, j) in {"B31": (2, 0), "B42": (3, 1)}.items()})
    design = place(MODEL_POLES, l1, l2, p)
    for name, g in zip(("kp1", "kp2", "kd1", "kd2"), design.gains):
        out[f"gain_{name}"] = (float(g), f"{g:.2f}" if g > 100 else f"{g:.3f}", "analysis.design.place(MODEL.md poles)")
    ev = eigenvalues(REPORT_GAINS, l1, l2, p)
    upper = sorted((v for v in ev if v.imag > 0), key=abs)
    for k, v in zip(("eig_1", "eig_2"), upper):
        out[k] = (None, f"{v.real:.2f} ± {v.imag:.2f}j", "analysis.design.eigenvalues(report gains)")
    rho = spectral_radius(REPORT_GAINS, REPORT_RATE, l1, l2, p)
    out["rho_3sps"] = (rho, f"unstable: {rho:.1f} (growth per sample)", "analysis.design.spectral_radius(3 Hz)")
    return out


def force_offset(shift_mm: float = LEFT_SHIFT_MM, p=REPORT) -> np.ndarray:
    """Constant drive force offsets dF [N] that hold the gripper ``shift_mm`` left of the set-point at
    the circle's centre, statically: dF = (P + K) J^-1 (-shift, 0) (P the report's kp, K gravity's stiffness)."""
    lc = centre_lengths()
    ji = np.array(jacobian_inverse(*lc, p)).reshape(2, 2)
    return (np.diag(REPORT_GAINS[:2]) + gravity_jacobian(*lc, p)) @ ji @ np.array([-shift_mm * MM, 0.0])


def force_offset_values(p=REPORT) -> dict:
    """key -> (value, text, source): the line's deviation under the force offsets of :func:`force_offset`
    at home, statically: the distance of J (P + K)^-1 dF from the 45-degree line [mm]."""
    df, home = force_offset(p=p), p.home
    j = np.array(jacobian(*home, p)).reshape(2, 2)
    dp = j @ np.linalg.solve(np.diag(REPORT_GAINS[:2]) + gravity_jacobian(*home, p), df)
    dev = abs(dp[0] + dp[1]) / np.sqrt(2.0) / MM
    return {"exp_line_dev_force_offset": (float(dev), f"{dev:.2f} mm (dF = {df[0]:+.1f}, {df[1]:+.1f} N)",
                                          "analysis.report.analytic.force_offset, static, at home")}
