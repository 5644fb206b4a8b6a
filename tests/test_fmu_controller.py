"""CartesianPD FMU through fmpy: the sampled Fig. 2 law, its hold, differentiation, timing, errors.

References: the core law driven with the same inputs (the law itself is tested against
numpy in test_control.py), and for the velocity estimate the backward difference of the
forward kinematics computed here.
"""
import math

import numpy as np
import pytest

from ckc_fmu.core.control import CartesianPD, PDGains, pd_force
from ckc_fmu.core.kinematics import forward
from ckc_fmu.core.params import REPORT as P
from fmu_driver import FmuFailure, Instance

GAINS = (2400.0, 2600.0, 20.0, 20.0)
INPUTS = ("x_d", "y_d", "vx_d", "vy_d", "l1", "l2")

# (x_d, y_d, vx_d, vy_d, l1, l2): a table of set-points and measured configurations
TABLE = [
    (0.35, -0.77, 0.012, -0.012, 0.838, 0.859),
    (0.33, -0.80, -0.01, 0.005, 0.9, 0.88),
    (0.40, -0.85, 0.0, 0.017, 1.0, 0.95),
    (0.3429, -0.7432, 0.017, 0.0, 0.81, 0.83),
    (0.30, -0.90, -0.005, -0.005, 0.95, 1.05),
]


def test_matches_core_law_for_a_table_of_inputs(built_fmus):
    """Sample period = communication step: one sample per point, the table row of that point."""
    T = 1e-3
    core = CartesianPD(P, PDGains(*GAINS), sample_period=T)
    with Instance(built_fmus["CartesianPD"], sample_period=T) as c:
        for k, row in enumerate(TABLE):
            c.set(**dict(zip(INPUTS, row)))
            got = c.get("F1", "F2", "x", "y")
            want = core.output(k * T, *row)
            assert got[:2] == list(want)
            assert got[2:] == list(forward(row[4], row[5], P))
            c.step(T, t=k * T)
        assert not c.errors()


def test_force_limit_and_gravity_feedforward(built_fmus):
    row = TABLE[2]
    x, y = forward(row[4], row[5], P)
    with Instance(built_fmus["CartesianPD"], gravity_feedforward=True) as c:
        c.set(**dict(zip(INPUTS, row)))
        f = c.get("F1", "F2")
        assert f == list(pd_force(P, GAINS, *row[:4], x, y, 0.0, 0.0, row[4], row[5], gravity_feedforward=True))
    free = pd_force(P, GAINS, *row[:4], x, y, 0.0, 0.0, row[4], row[5])
    lim = 0.5 * min(abs(free[0]), abs(free[1]))
    with Instance(built_fmus["CartesianPD"], force_limit=lim) as c:
        c.set(**dict(zip(INPUTS, row)))
        assert c.get("F1", "F2") == [math.copysign(lim, free[0]), math.copysign(lim, free[1])]


def test_holds_between_samples_and_differentiates_as_documented(built_fmus):
    """T = 10 ms, communication step 1 ms: the output changes only at t = k T; the velocity is
    the backward difference of the measured positions of the two latest samples."""
    T, h = 0.01, 1e-3
    setp = (0.35, -0.77, 0.0, 0.0)
    lengths = [(0.838 + 2e-4 * k, 0.859 - 1e-4 * k) for k in range(31)]   # a new measurement every ms
    with Instance(built_fmus["CartesianPD"], sample_period=T) as c:
        c.set(**dict(zip(INPUTS[:4], setp)))
        outs = []
        for k, (l1, l2) in enumerate(lengths):
            c.set(l1=l1, l2=l2)
            outs.append(c.get("F1", "F2", "x", "y"))
            c.step(h, t=k * h)
    outs = np.array(outs)
    for k in range(31):
        s = (k // 10) * 10                      # the latest sample instant index (in ms)
        assert list(outs[k]) == list(outs[s]), k
    for s in (10, 20, 30):
        pa, pb = forward(*lengths[s - 10], P), forward(*lengths[s], P)
        v = ((pb[0] - pa[0]) / T, (pb[1] - pa[1]) / T)
        want = pd_force(P, GAINS, *setp, *pb, *v, *lengths[s])
        np.testing.assert_allclose(outs[s, :2], want, rtol=1e-9, atol=0)
        assert list(outs[s, 2:]) == list(pb)
    # the first sample has no previous one: zero velocity estimate
    p0 = forward(*lengths[0], P)
    np.testing.assert_allclose(outs[0, :2], pd_force(P, GAINS, *setp, *p0, 0.0, 0.0, *lengths[0]), rtol=1e-12)


def test_zero_delay_inputs_set_before_reading_are_used(built_fmus):
    """The force read at t uses the measurement set at t (not the previous one)."""
    with Instance(built_fmus["CartesianPD"]) as c:
        c.set(**dict(zip(INPUTS, TABLE[0])))
        c.get("F1")
        c.step(1e-3, t=0.0)
        c.set(**dict(zip(INPUTS, TABLE[1])))
        got = c.get("F1", "F2", "x", "y")
    p0, p1 = forward(TABLE[0][4], TABLE[0][5], P), forward(TABLE[1][4], TABLE[1][5], P)
    assert got[2:] == list(p1)
    # the sample at t = 1 ms: measurement and set-point of t = 1 ms, velocity over the last 1 ms
    v = ((p1[0] - p0[0]) / 1e-3, (p1[1] - p0[1]) / 1e-3)
    np.testing.assert_allclose(got[:2], pd_force(P, GAINS, *TABLE[1][:4], *p1, *v, *TABLE[1][4:]), rtol=1e-9)


def test_sample_taken_in_do_step_when_outputs_are_not_read(built_fmus):
    """A master that reads the outputs only every 5th point still gets 1 ms differentiation."""
    T = 1e-3
    ls = [(0.838 + 1e-4 * k, 0.859) for k in range(6)]
    with Instance(built_fmus["CartesianPD"], sample_period=T) as c:
        for k, (l1, l2) in enumerate(ls):
            c.set(l1=l1, l2=l2)
            if k == 5:
                f = c.get("F1", "F2")
            else:
                c.step(T, t=k * T)
    pa, pb = forward(*ls[4], P), forward(*ls[5], P)
    v = ((pb[0] - pa[0]) / T, (pb[1] - pa[1]) / T)
    x_d, y_d = forward(*P.home, P)
    np.testing.assert_allclose(f, pd_force(P, GAINS, x_d, y_d, 0, 0, *pb, *v, *ls[5]), rtol=1e-9)


def test_communication_step_longer_than_sample_period(built_fmus):
    """h = 10 T: one sample per communication point, velocity over the real 10 ms, a warning."""
    T, h = 1e-3, 1e-2
    ls = [(0.838, 0.859), (0.8385, 0.8588)]
    with Instance(built_fmus["CartesianPD"], sample_period=T) as c:
        c.set(l1=ls[0][0], l2=ls[0][1])
        c.get("F1")
        c.step(h, t=0.0)
        c.set(l1=ls[1][0], l2=ls[1][1])
        f = c.get("F1", "F2")
        assert any("samples only at communication points" in w for w in c.warnings())
    pa, pb = forward(*ls[0], P), forward(*ls[1], P)
    v = ((pb[0] - pa[0]) / h, (pb[1] - pa[1]) / h)
    x_d, y_d = forward(*P.home, P)
    np.testing.assert_allclose(f, pd_force(P, GAINS, x_d, y_d, 0, 0, *pb, *v, *ls[1]), rtol=1e-9)


def test_state_save_restore(built_fmus):
    with Instance(built_fmus["CartesianPD"]) as c:
        for k in range(3):
            c.set(**dict(zip(INPUTS, TABLE[k])))
            c.get("F1")
            c.step(1e-3, t=k * 1e-3)
        s = c.call("getFMUstate")
        c.set(**dict(zip(INPUTS, TABLE[3])))
        first = c.get("F1", "F2", "x", "y")
        c.step(1e-3, t=3e-3)
        c.call("setFMUstate", s)
        c.set(**dict(zip(INPUTS, TABLE[3])))
        assert c.get("F1", "F2", "x", "y") == first
        c.call("freeFMUstate", s)


def test_unreachable_measurement_is_an_fmi_error(built_fmus):
    with Instance(built_fmus["CartesianPD"]) as c:
        c.set(l1=0.3, l2=1.1)          # the links cannot meet across d = 0.737 m
        with pytest.raises(FmuFailure) as e:   # the output cannot be computed: fmi2Error
            c.get("F1")
        assert e.value.status == 3 and any("UnreachableError" in m for m in e.value.messages)
        assert math.isnan(c.get("F1")[0])      # read again in the error state: fmi2OK, NaN
        with pytest.raises(FmuFailure) as e:
            c.step(1e-3)
        assert e.value.status == 3 and any("UnreachableError" in m for m in e.value.messages)


def test_singular_measurement_is_an_fmi_error(built_fmus):
    with Instance(built_fmus["CartesianPD"]) as c:
        c.set(l1=0.4, l2=0.337 + 1e-6)  # collinear with the platform: depth ~ 0
        with pytest.raises(FmuFailure) as e:
            c.step(1e-3)
        assert any("SingularConfigurationError" in m or "UnreachableError" in m for m in e.value.messages)


def test_non_finite_force_is_an_fmi_error(built_fmus):
    with Instance(built_fmus["CartesianPD"]) as c:
        c.set(x_d=math.inf)
        with pytest.raises(FmuFailure) as e:
            c.step(1e-3)
        assert any("not finite" in m and "NonFiniteError" in m for m in e.value.messages)


@pytest.mark.parametrize("params, text", [
    ({"sample_period": 0.0}, "sample_period must be a positive"),
    ({"sample_period": -1e-3}, "sample_period must be a positive"),
    ({"kp1": -1.0}, "gain kp1"),
    ({"m1": -0.59}, "m1 must be positive"),
    ({"force_limit": -1.0}, "force_limit"),
])
def test_invalid_parameters_are_fmi_errors(built_fmus, params, text):
    with Instance(built_fmus["CartesianPD"], initialize=False, **params) as c:
        with pytest.raises(FmuFailure) as init:
            c.call("exitInitializationMode")
        with pytest.raises(FmuFailure) as e:
            c.step(1e-3)
        assert init.value.status == e.value.status == 3  # fmi2Error
        msg = " ".join(init.value.messages + e.value.messages)
        assert "invalid parameter" in msg and text in msg, msg
