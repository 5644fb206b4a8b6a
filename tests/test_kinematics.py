"""Kinematics against closed forms, finite differences and the report's home point."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from ckc_fmu.core import kinematics as K
from ckc_fmu.core.errors import SingularConfigurationError, StrokeLimitError, UnreachableError
from ckc_fmu.core.params import REPORT as P, RobotParams


def test_home_matches_model_md():
    x, y = K.forward(*P.home, P)
    assert x == pytest.approx(0.34432, abs=1e-5)
    assert y == pytest.approx(-0.76399, abs=1e-5)


def test_home_lies_on_the_reports_line():
    x, y = K.forward(*P.home, P)
    # y = -x - 42 cm; distance from the line x + y + 0.42 = 0
    assert abs(x + y + 0.42) / math.sqrt(2.0) < 0.5e-3


def test_jacobian_at_home_matches_model_md():
    j = np.array(K.jacobian(*P.home, P)).reshape(2, 2)
    np.testing.assert_allclose(j, [[1.13704, -1.16554], [-0.58442, -0.52529]], atol=1e-5)


# reachable configurations inside the stroke and away from the singularity
lengths = st.tuples(st.floats(P.l_min, P.l_max), st.floats(P.l_min, P.l_max)).filter(
    lambda l: abs(l[0] - l[1]) < 0.6)


@settings(max_examples=300, deadline=None)
@given(lengths)
def test_forward_then_inverse_is_identity(l):
    x, y = K.forward(l[0], l[1], P)
    l1, l2 = K.inverse(x, y, P, stroke=False)
    assert l1 == pytest.approx(l[0], abs=1e-12)
    assert l2 == pytest.approx(l[1], abs=1e-12)


@settings(max_examples=300, deadline=None)
@given(st.floats(0.15, 0.6), st.floats(-1.0, -0.6))
def test_inverse_then_forward_is_identity(x, y):
    l1, l2 = K.inverse(x, y, P, stroke=False)
    xx, yy = K.forward(l1, l2, P, stroke=False)
    assert xx == pytest.approx(x, abs=1e-12)
    assert yy == pytest.approx(y, abs=1e-12)


@settings(max_examples=100, deadline=None)
@given(lengths)
def test_jacobian_matches_central_differences(l):
    h = 1e-6
    j = np.array(K.jacobian(l[0], l[1], P)).reshape(2, 2)
    col1 = (np.array(K.forward(l[0] + h, l[1], P, False)) - np.array(K.forward(l[0] - h, l[1], P, False))) / (2 * h)
    col2 = (np.array(K.forward(l[0], l[1] + h, P, False)) - np.array(K.forward(l[0], l[1] - h, P, False))) / (2 * h)
    np.testing.assert_allclose(j, np.column_stack([col1, col2]), rtol=1e-7, atol=1e-8)


@settings(max_examples=100, deadline=None)
@given(lengths)
def test_jacobian_inverse_is_the_inverse(l):
    j = np.array(K.jacobian(l[0], l[1], P)).reshape(2, 2)
    ji = np.array(K.jacobian_inverse(l[0], l[1], P)).reshape(2, 2)
    np.testing.assert_allclose(ji @ j, np.eye(2), atol=1e-12)


def test_printed_eq11_second_row_has_the_opposite_sign():
    # The report's eq. (11) second row, (l1 d^2 + l1 l2^2 - l1^3)/(q d) = l1 B1 / (q d), is -J21.
    l1, l2 = P.home
    b2 = l1 ** 2 - l2 ** 2 + P.d ** 2
    q = math.sqrt(4 * P.d ** 2 * l1 ** 2 - b2 ** 2)
    printed_21 = (l1 * P.d ** 2 + l1 * l2 ** 2 - l1 ** 3) / (q * P.d)
    assert K.jacobian(l1, l2, P)[2] == pytest.approx(-printed_21, rel=1e-12)


def test_links_that_cannot_meet_are_unreachable():
    with pytest.raises(UnreachableError, match=r"l1=0\.2.*l2=0\.3.*cannot meet"):
        K.forward(0.2, 0.3, P, stroke=False)


def test_point_above_platform_is_unreachable():
    with pytest.raises(UnreachableError, match="not below the platform"):
        K.inverse(0.3, 0.1, P)


def test_out_of_stroke_is_refused():
    with pytest.raises(StrokeLimitError, match=r"l2 = 1\.3 m is outside the actuator stroke"):
        K.forward(1.0, 1.3, P)


def test_near_singular_configuration_is_refused():
    # gripper 1 cm below the platform line: q -> 0
    l1, l2 = math.hypot(0.3, 0.01), math.hypot(0.437, 0.01)
    with pytest.raises(SingularConfigurationError, match="near-singular"):
        K.jacobian(l1, l2, P, stroke=False)
    with pytest.raises(SingularConfigurationError):
        K.inverse(0.3, -0.01, P, stroke=False)


def test_params_are_immutable_and_validated():
    with pytest.raises(Exception):
        P.d = 1.0  # type: ignore[misc]
    with pytest.raises(ValueError, match="m1 must be positive"):
        RobotParams(m1=-1.0)
    with pytest.raises(ValueError, match="l_min < l_max"):
        RobotParams(l_min=1.2)
