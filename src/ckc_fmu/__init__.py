"""ckc-fmu: FMI co-simulation of a two-DOF closed-kinematic-chain manipulator.

The pure core (no pythonfmu or fmpy import), laid out as the report's Fig. 2 block diagram:

* :mod:`ckc_fmu.paths`       trajectory generator: desired position and velocity
* :mod:`ckc_fmu.control`     cartesian errors -> J^-1 -> PD -> forces, sampled
* :mod:`ckc_fmu.dynamics`    the manipulator: forces -> link accelerations
* :mod:`ckc_fmu.kinematics`  forward kinematics (LVDT lengths -> x, y) and the Jacobian

with :mod:`ckc_fmu.params` (the robot constants), :mod:`ckc_fmu.integrator` and
:mod:`ckc_fmu.linearize` (eqs. 12-18) beside them.
"""
__version__ = "0.1.0"
