"""CkcPlant FMU through fmpy: against the core integrator, a tight solve_ivp, FMU-state rollback, errors.

References: the core integrator (``ckc_fmu.core.integrator.advance``, same arithmetic: agreement
to 1e-12 m, here exact) and scipy's DOP853 at rtol 1e-10 on the core's state derivative
(an independent integration method: agreement to 1e-7 m over 5 s), for three
communication steps.
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ckc_fmu.core import dynamics, integrator
from ckc_fmu.core.kinematics import forward
from ckc_fmu.core.params import REPORT as P
from fmu_driver import FmuFailure, Instance

G_HOME = dynamics.gravity(P.home_l1, P.home_l2, P)
FORCE = (G_HOME[0] + 0.2, G_HOME[1] + 0.1)   # holds home plus an offset: a 5 s nonlinear swing
T_END = 5.0


@pytest.fixture(scope="module")
def reference_ivp():
    rhs = dynamics.make_rhs(P, coriolis=True)
    sol = solve_ivp(lambda t, z: rhs(*z, *FORCE), (0.0, T_END), [*P.home, 0.0, 0.0], method="DOP853",
                    rtol=1e-10, atol=1e-12, dense_output=True)
    assert sol.success
    return sol


def run_plant(fmu, h, n_steps, max_step=1e-3, **params):
    rows = []
    with Instance(fmu, max_step=max_step, **params) as p:
        p.set(F1=FORCE[0], F2=FORCE[1])
        for k in range(n_steps):
            p.step(h, t=k * h)
            rows.append(p.get("l1", "l2", "l1_dot", "l2_dot", "x", "y"))
        assert not p.errors()
    return np.array(rows)


@pytest.mark.parametrize("h", [1e-3, 1e-2, 0.1])
def test_constant_force_matches_core_integrator_and_solve_ivp(built_fmus, reference_ivp, h):
    n = int(round(T_END / h))
    fmu = run_plant(built_fmus["CkcPlant"], h, n)
    # the core integrator with the same communication steps
    rhs = dynamics.make_rhs(P, coriolis=True)
    z = (*P.home, 0.0, 0.0)
    core = []
    for _ in range(n):
        z = integrator.advance(rhs, z, *FORCE, h, 1e-3)
        core.append(z)
    core = np.array(core)
    np.testing.assert_allclose(fmu[:, :2], core[:, :2], rtol=0, atol=1e-12)
    np.testing.assert_allclose(fmu[:, 2:4], core[:, 2:4], rtol=0, atol=1e-11)
    # an independent integrator
    t = h * np.arange(1, n + 1)
    ref = reference_ivp.sol(t).T
    assert np.max(np.abs(fmu[:, :2] - ref[:, :2])) < 1e-7
    assert np.max(np.abs(fmu[:, 2:4] - ref[:, 2:4])) < 1e-6
    # the swing is real (not a test of a plant at rest): centimetres of motion
    assert np.ptp(fmu[:, 0]) > 0.01
    # x, y are the forward kinematics of the lengths
    xy = np.array([forward(l1, l2, P, stroke=False) for l1, l2 in fmu[:, :2]])
    np.testing.assert_allclose(fmu[:, 4:], xy, rtol=0, atol=1e-15)


def test_max_step_bounds_the_internal_step(built_fmus):
    """With max_step = 0.05 s a 0.1 s step is two RK4 sub-steps: the core's result for n = 2."""
    out = run_plant(built_fmus["CkcPlant"], 0.1, 10, max_step=0.05)
    rhs = dynamics.make_rhs(P, coriolis=True)
    z = (*P.home, 0.0, 0.0)
    for _ in range(10):
        z = integrator.rk4(rhs, z, *FORCE, 0.1, 2)
    assert tuple(out[-1, :4]) == z
    fine = run_plant(built_fmus["CkcPlant"], 0.1, 10, max_step=1e-3)
    assert abs(fine[-1, 0] - z[0]) > 1e-9   # the parameter changes the result


def test_initial_state_and_coriolis_switch(built_fmus):
    with Instance(built_fmus["CkcPlant"], l1_0=0.9, l2_0=0.88, l1_dot_0=0.01, l2_dot_0=-0.02,
                  coriolis=False) as p:
        assert p.get("l1", "l2", "l1_dot", "l2_dot") == [0.9, 0.88, 0.01, -0.02]
        assert p.get("x", "y") == list(forward(0.9, 0.88, P))
        p.set(F1=1.0, F2=-1.0)
        p.step(0.01)
        want = integrator.advance(dynamics.make_rhs(P, coriolis=False), (0.9, 0.88, 0.01, -0.02), 1.0, -1.0,
                                  0.01, 1e-3)
        assert tuple(p.get("l1", "l2", "l1_dot", "l2_dot")) == want


def test_state_save_restore_is_bit_identical(built_fmus):
    with Instance(built_fmus["CkcPlant"]) as p:
        p.set(F1=FORCE[0], F2=FORCE[1])
        for k in range(20):
            p.step(0.01, t=k * 0.01)
        state = p.call("getFMUstate")
        blob = p.call("serializeFMUstate", state)
        p.step(0.05, t=0.2)
        first = p.get("l1", "l2", "l1_dot", "l2_dot", "x", "y")
        p.set(F1=0.0)                      # disturb: a different step
        p.step(0.05, t=0.25)
        assert p.get("l1")[0] != first[0]
        p.call("setFMUstate", state)       # roll back (restores the input F1 too)
        p.step(0.05, t=0.2)
        assert p.get("l1", "l2", "l1_dot", "l2_dot", "x", "y") == first
        p.step(0.05, t=0.25)
        restored = p.call("deSerializeFMUstate", blob)
        p.call("setFMUstate", restored)
        p.step(0.05, t=0.2)
        assert p.get("l1", "l2", "l1_dot", "l2_dot", "x", "y") == first
        p.call("freeFMUstate", state)
        p.call("freeFMUstate", restored)


def test_non_finite_force_is_an_fmi_error(built_fmus):
    with Instance(built_fmus["CkcPlant"]) as p:
        p.set(F1=math.nan)
        with pytest.raises(FmuFailure) as e:
            p.step(0.01)
        assert e.value.function == "fmi2DoStep" and e.value.status == 3  # fmi2Error
        assert any("force must be finite" in m for m in e.value.messages)
        assert math.isnan(p.get("l1")[0])
        with pytest.raises(FmuFailure) as e2:     # the instance stays stopped
            p.step(0.01)
        assert any("force must be finite" in m for m in e2.value.messages)


def test_singular_configuration_during_a_step_is_an_fmi_error(built_fmus):
    """Pulling both links in hard lifts the gripper onto the platform line (q -> 0)."""
    with Instance(built_fmus["CkcPlant"]) as p:
        p.set(F1=-300.0, F2=-300.0)
        with pytest.raises(FmuFailure) as e:
            for _ in range(200):
                p.step(0.01)
        msg = " ".join(e.value.messages)
        assert "SingularConfigurationError" in msg or "UnreachableError" in msg, msg
        assert "step from t=" in msg


@pytest.mark.parametrize("params, text", [
    ({"m1": -0.59}, "m1 must be positive"),
    ({"m": 0.0}, "m must be positive"),
    ({"max_step": 0.0}, "max_step must be a positive"),
    ({"l1_0": 0.3}, "l1_0"),
])
def test_invalid_parameters_are_fmi_errors(built_fmus, params, text):
    with Instance(built_fmus["CkcPlant"], initialize=False, **params) as p:
        with pytest.raises(FmuFailure) as init:
            p.call("exitInitializationMode")
        assert init.value.status == 3  # fmi2Error
        assert any("invalid parameter" in m for m in p.errors())
        with pytest.raises(FmuFailure) as e:
            p.step(0.01)
        assert e.value.status == 3
        msg = " ".join(e.value.messages)
        assert "invalid parameter" in msg and text in msg, msg


def test_outputs_readable_in_initialization_mode(built_fmus):
    """FMI 2.0 lets a master read calculated outputs in Initialization Mode (libcosim does)."""
    with Instance(built_fmus["CkcPlant"], initialize=False, l1_0=0.9, l2_0=0.88) as p:
        assert p.get("l1", "l2", "x", "y") == [0.9, 0.88, *forward(0.9, 0.88, P)]
        p.set(l1_0=0.91)
        assert p.get("l1") == [0.91]
        p.call("exitInitializationMode")
        assert p.get("l1", "l2") == [0.91, 0.88]
