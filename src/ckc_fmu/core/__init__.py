"""The pure core: the report's model, control law and paths as plain Python.

Vendored into every FMU by the build (``ckc_fmu.export.build``), so every module here
imports only the standard library, numpy (lazily) and its siblings, relatively; nothing in
this package may import from the layers above it (cosim, analysis, export, hardware,
commands).

* :mod:`.params`       the robot constants with their sources; the report's gains
* :mod:`.units`        SI inside; cm, inches, degrees converted here, once
* :mod:`.errors`       the exception hierarchy (bad input, configuration, run failure)
* :mod:`.kinematics`   forward kinematics (LVDT lengths -> x, y) and the Jacobian
* :mod:`.dynamics`     the manipulator: forces -> link accelerations (eqs. 4-7)
* :mod:`.integrator`   RK4 with sub-steps no longer than ``max_step``
* :mod:`.control`      cartesian error -> J^-1 -> PD -> forces, sampled (Fig. 2)
* :mod:`.gain_schedule` gains scheduled over the workspace
* :mod:`.paths`        desired position and velocity along line, sinusoid, circle (a
                       subpackage: one module per curve, the spec and its registry, the trajectory)
* :mod:`.interfaces`   one port table per FMU
* :mod:`.fmitypes`     the FMI type vocabulary: table types, FMI 3.0 elements
* :mod:`.roles`        which ports the path, controller and plant roles need
"""
