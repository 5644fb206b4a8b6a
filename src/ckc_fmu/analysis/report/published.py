"""Every number the report publishes, as printed, with the reason we differ and where it is argued.

Results only: the report's inputs (home configuration, masses, d, the path equations and
speed, the gains as used) enter the code as given and are not rows. Where the report's
number admits several readings (the velocity ratios, the circle's shift) each reading we
implemented is a row of its own, marked "fitted" when it needs a parameter chosen to match.

Sources: the report's "Numerical Values" (a)-(b) and section 4's text (the seed's lines on
tracking a straight line, a sinusoid, a circle, and "Evaluations and discussions"). The
report prints no eigenvalues: their row compares with MODEL.md's, which the report's gains
give. Links are relative to the repository root; ``tests/test_reproduce.py`` checks that
each anchor exists.
"""
from __future__ import annotations

from .table import Published

_MODEL = "README.md#the-model"
_PLACE = "docs/design.md#pole-placement-method"
_MODES = "docs/design.md#ckc-fmu-design"
_DEV = "docs/design.md#deviations-in-simulation"
_VEL = "docs/design.md#velocity-readings"
_RATE = "docs/design.md#stability-at-the-reports-sample-rate"
_EXP = "docs/hardware.md#the-reports-experiment-emulated"
_EVEL = "docs/hardware.md#the-experiments-velocity"
_SHIFT = "docs/hardware.md#the-circles-left-shift"

_LM = "lm = 0.2794 m is derived from these entries; the rest is rounding"
_DESIGN = [
    Published("A31", "design", "A(3,1) [1/s²]", "−45.66", -45.66, "", _LM, _MODEL),
    Published("A32", "design", "A(3,2) [1/s²]", "17.97", 17.97, "",
              "printed value is a typo: gravity's stiffness is symmetric, so A(3,2) = A(4,1)", _MODEL),
    Published("A41", "design", "A(4,1) [1/s²]", "33.53", 33.53, "", _LM, _MODEL),
    Published("A42", "design", "A(4,2) [1/s²]", "−48.34", -48.34, "", _LM, _MODEL),
    Published("B31", "design", "B(3,1) [1/kg]", "1.7", 1.7, "", "B = 1/m1 = 1/0.59 kg, printed to two digits", _MODEL),
    Published("B42", "design", "B(4,2) [1/kg]", "1.7", 1.7, "", "B = 1/m1 = 1/0.59 kg, printed to two digits", _MODEL),
    *[Published(f"gain_{n}", "design", f"{n} designed for the poles of MODEL.md [{u}]", t, v, u,
                "exact pole placement for the report gains' own poles (rounded to 0.01 s⁻¹); "
                "the report prints no design poles", _PLACE)
      for n, u, t, v in (("kp1", "N/m", "2400", 2400.0), ("kp2", "N/m", "2600", 2600.0),
                         ("kd1", "N s/m", "20", 20.0), ("kd2", "N s/m", "20", 20.0))],
    Published("eig_1", "design", "closed-loop eigenvalues at home, slower pair [1/s]",
              "not printed (\"stable\", \"small overshoots\"); MODEL.md −16.95 ± 61.83j", None, "",
              "eq. (18) with the report's gains; ζ ≈ 0.26 is the \"small overshoots\"", _MODES),
    Published("eig_2", "design", "closed-loop eigenvalues at home, faster pair [1/s]",
              "not printed; MODEL.md −16.95 ± 64.58j", None, "",
              "eq. (18) with the report's gains", _MODES),
    Published("rho_3sps", "design", "sampled loop at 3 samples/s (bare model), spectral radius",
              "stable (the experiment ran at 3 samples/s)", None, "",
              "the report's model has no drive dynamics; at 3 samples/s its loop cannot be stable", _RATE),
]

_SIMULATION = [
    Published("sim_line_dev", "simulation", "line: max deviation", "4 mm", 4.0, "mm",
              "gravity sag of a PD loop without gravity compensation (P⁻¹G = 2.3 / 1.8 mm)", _DEV),
    Published("sim_line_v_speed", "simulation", "line velocity: mean speed of J(l) l̇", "76 %", 76.0, "%",
              "a stable PD loop tracking a ramp moves at the set-point's speed", _VEL),
    Published("sim_line_v_sampled", "simulation", "line velocity: backward difference per 1 ms sample / T",
              "76 %", 76.0, "%", "the controller's own reading; same as the speed", _VEL),
    Published("sim_line_v_x", "simulation", "line velocity: x component against the path speed", "76 %", 76.0, "%",
              "one component of a 45° line is 1/√2 = 71 % of the speed, not 76 %", _VEL),
    Published("sim_line_v_y", "simulation", "line velocity: y component against the path speed", "76 %", 76.0, "%",
              "one component of a 45° line is 1/√2 = 71 % of the speed, not 76 %", _VEL),
    Published("sim_line_v_l1", "simulation", "line velocity: LVDT rate l̇1 against the path speed", "76 %", 76.0,
              "%", "the joint rate J⁻¹v: 94 % for link 1", _VEL),
    Published("sim_line_v_100hz", "simulation", "line velocity: controller sampled and held at 100 Hz, "
              "difference per sample / T", "76 %", 76.0, "%",
              "sample-and-hold near the slowest stable rate (93.9 Hz) delays, does not scale, the velocity", _VEL),
    Published("sim_line_v_eq8", "simulation", "line velocity: y component via eq. (8) as printed (SI)", "76 %", 76.0,
              "%", "nearest found, but a fished reading: needs eq. (8)'s typo in the code; x stays near 70 %", _VEL),
    Published("sim_sin_dev_max", "simulation", "sinusoid: deviation (max)", "constant 3 mm", 3.0, "mm",
              "gravity sag plus the crests' curvature; a constant 3 mm is not reproduced", _DEV),
    Published("sim_sin_dev_rms", "simulation", "sinusoid: deviation (rms)", "constant 3 mm", 3.0, "mm",
              "the sag is across the path only where the sinusoid is steep", _DEV),
    Published("sim_circle_shift_x", "simulation", "circle: centre shift x", "insignificant", 0.0, "mm",
              "sag mapped to x; under a millimetre, insignificant at the figure's scale", _DEV),
    Published("sim_circle_shift_y", "simulation", "circle: centre shift y", "insignificant", 0.0, "mm",
              "gravity sag (2 mm down): visible only in a millimetre zoom", _DEV),
]

_EXPERIMENT = [
    Published("exp_stable", "experiment", "line at 3 samples/s runs stably", "yes", None, "",
              "the lab drive's back-EMF damping (≈ 1300 N s/m) makes the slow loop stable", _EXP),
    Published("exp_line_dev", "experiment", "line: steady-state max deviation", "3 mm", 3.0, "mm",
              "mostly the actuators' 7 % force mismatch acting on the lag", _EXP),
    Published("exp_line_v_speed", "experiment", "line velocity: mean speed (LVDT rates)", "31 %", 31.0, "%",
              "a stable loop without saturation moves at the set-point's speed", _EVEL),
    Published("exp_line_v_sampled", "experiment", "line velocity: difference per 1/3 s sample / T", "31 %", 31.0,
              "%", "the controller's own reading; same as the speed", _EVEL),
    Published("exp_line_v_per_sample", "experiment", "line velocity: cm per sample, not divided by T", "31 %",
              31.0, "%", "most plausible reading: 1/3 of the speed at 3 samples/s, no fitted parameter", _EVEL),
    Published("exp_line_v_l2", "experiment", "line velocity: LVDT rate l̇2 against the path speed", "31 %",
              31.0, "%", "J⁻¹ at home gives 31 %, but the mean over the line is higher; not a velocity", _EVEL),
    Published("exp_line_v_limit", "experiment", "line velocity: drive limited to 11 N (fitted)", "31 %", 31.0, "%",
              "a fitted limit; the lag behind the set-point then grows without bound (71 mm by the end)", _EVEL),
    Published("exp_circle_shift_x", "experiment", "circle: centre shift x (lab emulator)", "−5 mm (left)", -5.0, "mm",
              "no emulated effect (friction, mismatch, backlash, noise) shifts the circle sideways", _SHIFT),
    Published("exp_circle_shift_rec_both", "experiment", "circle: centre shift x in the LVDT record, with LVDT offsets",
              "−5 mm (left)", -5.0, "mm", "the loop puts the measured point on the path: an offset never shows in "
              "LVDT data", _SHIFT),
    Published("exp_circle_shift_x_l1", "experiment", "circle: real centre shift x, LVDT offset on l1 only (fitted)",
              "−5 mm (left)", -5.0, "mm", "an l1 offset of 4.1 mm moves the real gripper left", _SHIFT),
    Published("exp_circle_shift_y_l1", "experiment", "circle: real centre shift y, LVDT offset on l1 only (fitted)",
              "0 (not reported)", 0.0, "mm", "an l1-only offset also moves the circle up", _SHIFT),
    Published("exp_circle_shift_x_both", "experiment", "circle: real centre shift x, offsets J⁻¹(5 mm, 0) (fitted)",
              "−5 mm (left)", -5.0, "mm", "offsets on both LVDTs: a horizontal shift, its size fitted", _SHIFT),
    Published("exp_circle_shift_y_both", "experiment", "circle: real centre shift y, offsets J⁻¹(5 mm, 0) (fitted)",
              "0 (not reported)", 0.0, "mm", "the lab emulator's own sag and lag, as without offsets", _SHIFT),
    Published("exp_line_dev_offset", "experiment", "line: real max deviation with the same offsets", "3 mm", 3.0, "mm",
              "5 mm left is 3.5 mm across the 45° line, here on the side opposite the lab's own offset", _SHIFT),
    Published("exp_line_dev_force_offset", "experiment", "line: deviation from drive force offsets that shift "
              "the circle 5 mm left (fitted, closed form)", "3 mm", 3.0, "mm",
              "the one candidate visible in LVDT data: a 5 mm left shift is 3.3 mm across the line", _SHIFT),
    Published("exp_circle_height", "experiment", "circle: vertical compression (height error)", "−3 mm", -3.0, "mm",
              "Coulomb friction: a link sticks where it reverses, at the top and bottom", _EXP),
]

#: every published number, in table order
PUBLISHED: tuple[Published, ...] = tuple(_DESIGN + _SIMULATION + _EXPERIMENT)
