"""Linearization against the report's published A, B and closed-loop numbers."""
import numpy as np
import pytest

from ckc_fmu.core import dynamics as D
from ckc_fmu.analysis.linearize import closed_loop_eigenvalues, gravity_jacobian, linearize
from ckc_fmu.core.params import REPORT as P


def test_a_at_home_matches_the_report():
    a, b, c = linearize(*P.home, P)
    assert a[2, 0] == pytest.approx(-45.66, rel=5e-3)
    assert a[3, 0] == pytest.approx(33.53, rel=5e-3)
    assert a[3, 1] == pytest.approx(-48.34, rel=5e-3)
    # The report prints A(3,2) = 17.97. Gravity is conservative, so dG/dl is a Hessian and the
    # block must be symmetric: the printed value is a typo for A(4,1) = 33.5 (see README).
    assert a[2, 1] == pytest.approx(a[3, 0], rel=1e-12)
    assert a[2, 1] != pytest.approx(17.97, rel=0.1)
    np.testing.assert_array_equal(a[:2], [[0, 0, 1, 0], [0, 0, 0, 1]])
    np.testing.assert_array_equal(a[2:, 2:], 0.0)


def test_b_and_c_at_home():
    a, b, c = linearize(*P.home, P)
    assert b[2, 0] == pytest.approx(1.7, rel=5e-3)  # printed 1.7, exactly 1/m1 = 1.695
    assert b[2, 0] == pytest.approx(1 / P.m1, rel=1e-14)
    np.testing.assert_array_equal(b[:2], 0.0)
    assert b[2, 1] == b[3, 0] == 0.0
    np.testing.assert_array_equal(c, [[1, 0, 0, 0], [0, 1, 0, 0]])


@pytest.mark.parametrize("l", [P.home, (0.80, 0.95), (1.0, 0.9), (0.95, 1.05)])
def test_analytic_gravity_jacobian_matches_finite_differences(l):
    h = 1e-6
    cols = []
    for i in range(2):
        lp, lm_ = list(l), list(l)
        lp[i] += h
        lm_[i] -= h
        cols.append((np.array(D.gravity(*lp, P)) - np.array(D.gravity(*lm_, P))) / (2 * h))
    np.testing.assert_allclose(gravity_jacobian(*l, P), np.column_stack(cols), rtol=1e-6, atol=1e-6)


def test_linearization_matches_finite_differences_of_the_state_derivative():
    l0 = (0.9, 0.88)
    f0 = D.gravity(*l0, P)
    a, b, _ = linearize(*l0, P)
    z0 = np.array([*l0, 0.0, 0.0])
    h = 1e-6
    a_fd = np.column_stack([(np.array(D.derivative(tuple(z0 + h * e), f0, P)) -
                             np.array(D.derivative(tuple(z0 - h * e), f0, P))) / (2 * h) for e in np.eye(4)])
    b_fd = np.column_stack([(np.array(D.derivative(tuple(z0), tuple(np.array(f0) + h * e), P)) -
                             np.array(D.derivative(tuple(z0), tuple(np.array(f0) - h * e), P))) / (2 * h)
                            for e in np.eye(2)])
    np.testing.assert_allclose(a, a_fd, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(b, b_fd, rtol=1e-6, atol=1e-8)


def test_closed_loop_eigenvalues_with_the_reports_gains():
    ev = closed_loop_eigenvalues(*P.home, P, (2400.0, 2600.0), (20.0, 20.0))
    expected = np.array([-16.95 - 64.58j, -16.95 - 61.83j, -16.95 + 61.83j, -16.95 + 64.58j])
    np.testing.assert_allclose(ev.real, expected.real, atol=1e-2)
    np.testing.assert_allclose(ev.imag, expected.imag, atol=1e-2)
