"""Dynamics against the gravity potential, the report's G(home) and scipy."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.integrate import solve_ivp

from ckc_fmu.core import dynamics as D
from ckc_fmu.core.errors import NonFiniteError, ParameterError
from ckc_fmu.core.integrator import advance, stepper, substeps
from ckc_fmu.core.params import REPORT as P

lengths = st.tuples(st.floats(P.l_min, P.l_max), st.floats(P.l_min, P.l_max)).filter(
    lambda l: abs(l[0] - l[1]) < 0.6)


def test_gravity_at_home_matches_model_md():
    g1, g2 = D.gravity(*P.home, P)
    assert g1 == pytest.approx(-5.567, abs=1e-3)
    assert g2 == pytest.approx(-4.570, abs=1e-3)


def model_md_potential(l1, l2):
    """MODEL.md's V = g y sum_i [(m + m1) lm / 2 + m1 li / 2] / li [J], y from the closed form
    y = -sqrt(4 d^2 l1^2 - B2^2) / (2 d), evaluated here (not with ckc_fmu's code)."""
    b2 = l1 ** 2 - l2 ** 2 + P.d ** 2
    y = -np.sqrt(4 * P.d ** 2 * l1 ** 2 - b2 ** 2) / (2 * P.d)
    a = 0.5 * (P.m + P.m1) * P.lm
    return P.g * y * ((a + 0.5 * P.m1 * l1) / l1 + (a + 0.5 * P.m1 * l2) / l2)


@settings(max_examples=100, deadline=None)
@given(lengths)
def test_gravity_is_the_gradient_of_the_potential(l):
    h = 1e-6
    V = model_md_potential
    fd = [(V(l[0] + h, l[1]) - V(l[0] - h, l[1])) / (2 * h),
          (V(l[0], l[1] + h) - V(l[0], l[1] - h)) / (2 * h)]
    np.testing.assert_allclose(D.gravity(l[0], l[1], P), fd, rtol=1e-6, atol=1e-7)
    assert D.potential(l[0], l[1], P) == pytest.approx(V(l[0], l[1]), rel=1e-12)


def test_gravity_compensation_holds_the_arm_still():
    z = (*P.home, 0.0, 0.0)
    zd = D.derivative(z, D.gravity(*P.home, P), P)
    assert max(abs(v) for v in zd) < 1e-12


def test_coriolis_reading_and_switch():
    l1, l2, v1, v2 = 0.84, 0.90, 0.3, -0.2
    h1, h2 = D.coriolis(l1, l2, v1, v2, P)
    b2 = l1 ** 2 - l2 ** 2 + P.d ** 2
    q = np.sqrt(4 * P.d ** 2 * l1 ** 2 - b2 ** 2)
    c = P.m1 * P.lm * (l2 - l1) / (3 * q)
    assert (h1, h2) == pytest.approx((c * v2 ** 2, -c * v1 ** 2), rel=1e-14)
    f = (1.0, 2.0)
    with_h = D.derivative((l1, l2, v1, v2), f, P, coriolis=True)
    without = D.derivative((l1, l2, v1, v2), f, P, coriolis=False)
    assert with_h[2] == pytest.approx(without[2] - h1 / P.m1, rel=1e-12)
    assert with_h[3] == pytest.approx(without[3] - h2 / P.m1, rel=1e-12)


def test_mass_matrix_is_m1_identity():
    assert D.mass_matrix(P) == (P.m1, 0.0, 0.0, P.m1)


def forced(t):
    """A representative forced motion: gravity compensation plus two sinusoidal pushes."""
    g1, g2 = D.gravity(*P.home, P)
    return g1 + 0.8 * np.sin(3.0 * t), g2 - 0.6 * np.sin(2.0 * t + 0.5)


def test_rk4_matches_solve_ivp_over_5_s_with_1_ms_steps():
    rhs = D.make_rhs(P)
    h, n = 1e-3, 5000
    z = (*P.home, 0.0, 0.0)
    traj = [z]
    for k in range(n):
        # the force is held over each step (zero-order hold), so the reference uses the same
        f1, f2 = forced(k * h)
        z = advance(rhs, z, f1, f2, h, max_step=1e-3)
        traj.append(z)
    traj = np.array(traj)

    def f(t, zz):
        k = min(int(t / h + 1e-9), n - 1)
        return D.derivative(tuple(zz), forced(k * h), P)

    ref = [np.array([*P.home, 0.0, 0.0])]
    zz = ref[0]
    for k in range(n):  # integrate step by step so the discontinuous force is resolved exactly
        sol = solve_ivp(f, (k * h, (k + 1) * h), zz, method="DOP853", rtol=1e-10, atol=1e-13)
        zz = sol.y[:, -1]
        ref.append(zz)
    ref = np.array(ref)
    assert np.ptp(traj[:, 0]) > 1e-3, "the forced motion should actually move the links"
    assert np.max(np.abs(traj[:, :2] - ref[:, :2])) < 1e-7


def test_substeps_bound_the_internal_step():
    assert substeps(1e-3, 1e-3) == 1
    assert substeps(0.1, 1e-3) == 100
    assert substeps(0.0105, 1e-3) == 11


@settings(max_examples=300, deadline=None)
@given(lengths, st.floats(-0.3, 0.3), st.floats(-0.3, 0.3), st.floats(-30, 30), st.floats(-30, 30))
def test_the_rhs_is_newton_with_gravity_and_coriolis_as_written_apart(l, v1, v2, f1, f2):
    """The integrator's closure (constants bound once, shared products) against M l'' = F - H - G
    assembled from the separately written gravity() and coriolis()."""
    g1, g2 = D.gravity(*l, P)
    h1, h2 = D.coriolis(*l, v1, v2, P)
    got = D.make_rhs(P)(*l, v1, v2, f1, f2)
    assert got[:2] == (v1, v2)
    for a, want in zip(got[2:], ((f1 - h1 - g1) / P.m1, (f2 - h2 - g2) / P.m1)):
        assert a == pytest.approx(want, rel=1e-12, abs=1e-12)


def test_stepper_is_advance_bit_for_bit_and_checks_like_it():
    rhs = D.make_rhs(P)
    step = stepper(rhs, 2.5e-4)
    z_a = z_s = (*P.home, 0.0, 0.0)
    for k, h in enumerate([1e-3] * 50 + [3e-3, 1e-3, 2.5e-4, 7e-4] * 10 + [1e-3] * 50):
        f1, f2 = forced(k * 1e-3)
        z_a = advance(rhs, z_a, f1, f2, h, 2.5e-4)
        z_s = step(z_s, f1, f2, h)
        assert z_s == z_a   # the same floats, not merely close
    assert z_s[0] != P.home[0]
    with pytest.raises(NonFiniteError, match="force must be finite"):
        step(z_s, float("nan"), 0.0, 1e-3)
    with pytest.raises(ParameterError, match="step size"):
        step(z_s, 0.0, 0.0, -1e-3)
    with pytest.raises(ParameterError, match="max_step"):
        stepper(rhs, 0.0)
