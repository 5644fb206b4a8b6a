"""The sampled Fig. 2 law against an independent numpy evaluation and its timing rules."""
import numpy as np
import pytest

from ckc_fmu.core import dynamics as D, kinematics as K
from ckc_fmu.core.control import CartesianPD, PDGains, pd_force
from ckc_fmu.core.errors import NonFiniteError, ParameterError, SingularConfigurationError
from ckc_fmu.core.params import REPORT as P


def reference_force(gains, pd_, vd, p_meas, v_meas, l, gff=False):
    """J from central differences of forward kinematics, joint errors by numpy.linalg.solve."""
    h = 1e-7
    j = np.column_stack([(np.array(K.forward(l[0] + h, l[1], P, False)) - np.array(K.forward(l[0] - h, l[1], P, False))) / (2 * h),
                         (np.array(K.forward(l[0], l[1] + h, P, False)) - np.array(K.forward(l[0], l[1] - h, P, False))) / (2 * h)])
    e = np.linalg.solve(j, np.subtract(pd_, p_meas))
    ed = np.linalg.solve(j, np.subtract(vd, v_meas))
    f = np.diag(gains[:2]) @ e + np.diag(gains[2:]) @ ed
    return f + (np.array(D.gravity(*l, P)) if gff else 0.0)


@pytest.mark.parametrize("l, pd_, vd, v", [
    (P.home, (0.35, -0.77), (0.012, -0.012), (0.0, 0.0)),
    ((0.9, 0.88), (0.33, -0.80), (-0.01, 0.005), (0.002, -0.001)),
    ((1.0, 0.95), (0.40, -0.85), (0.0, 0.017), (0.01, 0.0)),
])
@pytest.mark.parametrize("gff", [False, True])
def test_pd_force_matches_numpy_reference(l, pd_, vd, v, gff):
    g = (2400.0, 2600.0, 20.0, 20.0)
    x, y = K.forward(*l, P)
    f = pd_force(P, g, *pd_, *vd, x, y, *v, *l, gravity_feedforward=gff)
    np.testing.assert_allclose(f, reference_force(g, pd_, vd, (x, y), v, l, gff), rtol=1e-6, atol=1e-6)


def test_sampled_law_holds_between_samples_and_differentiates():
    T = 0.01
    c = CartesianPD(P, PDGains(), sample_period=T)
    setp = (0.35, -0.77, 0.0, 0.0)
    l_a, l_b = P.home, (0.8385, 0.8588)
    f0 = c.output(0.0, *setp, *l_a)
    assert c.vx == 0.0 and c.vy == 0.0  # no previous sample: zero velocity
    # between samples: the held force, whatever the inputs do
    assert c.output(0.004, *setp, *l_b) == f0
    assert c.output(0.0099999, *setp, *l_b) == f0
    f1 = c.output(0.01, *setp, *l_b)
    xa, ya = K.forward(*l_a, P)
    xb, yb = K.forward(*l_b, P)
    assert (c.vx, c.vy) == pytest.approx(((xb - xa) / T, (yb - ya) / T), rel=1e-12)
    np.testing.assert_allclose(f1, reference_force((2400, 2600, 20, 20), setp[:2], setp[2:], (xb, yb),
                                                   ((xb - xa) / T, (yb - ya) / T), l_b), rtol=1e-6)


def test_long_communication_steps_count_missed_samples():
    c = CartesianPD(P, sample_period=1e-3)
    c.output(0.0, 0.35, -0.77, 0, 0, *P.home)
    c.output(0.01, 0.35, -0.77, 0, 0, *P.home)
    assert c.samples == 2 and c.missed_samples == 9


def test_force_limit_and_state_roundtrip():
    c = CartesianPD(P, sample_period=1e-3, force_limit=5.0)
    f = c.output(0.0, 0.40, -0.70, 0, 0, *P.home)
    assert max(abs(v) for v in f) == pytest.approx(5.0)
    s = c.get_state()
    a = c.output(0.001, 0.40, -0.70, 0, 0, 0.839, 0.858)
    c.set_state(s)
    assert c.output(0.001, 0.40, -0.70, 0, 0, 0.839, 0.858) == a


def test_errors():
    with pytest.raises(ParameterError, match="sample_period"):
        CartesianPD(P, sample_period=0.0)
    with pytest.raises(ParameterError, match="kp1"):
        PDGains(kp1=float("nan"))
    c = CartesianPD(P)
    with pytest.raises(NonFiniteError, match="not finite"):
        c.output(0.0, float("inf"), -0.7, 0, 0, *P.home)
    with pytest.raises(SingularConfigurationError):
        c.output(0.001, 0.3, -0.7, 0, 0, 0.30017, 0.43711)
