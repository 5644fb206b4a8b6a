"""The CartesianPD FMU's gain_schedule parameters, through fmpy, against the core law.

References: the core :class:`ckc_fmu.core.control.CartesianPD` with the core schedule (itself
tested against independent eigenvalues in test_design.py), and the fixed-gain law.
"""
import math

import pytest

from ckc_fmu.core.control import CartesianPD, PDGains
from ckc_fmu.core.errors import INVALID_PARAMETER
from ckc_fmu.core.gain_schedule import GainSchedule, axis_poles
from ckc_fmu.core.params import REPORT as P
from fmu_driver import FmuFailure, Instance

INPUTS = ("x_d", "y_d", "vx_d", "vy_d", "l1", "l2")
ROWS = [  # (x_d, y_d, vx_d, vy_d, l1, l2): home and configurations away from it
    (0.3443, -0.7640, 0.0, 0.0, 0.838, 0.859),
    (0.33, -0.80, -0.01, 0.005, 0.95, 0.90),
    (0.40, -0.85, 0.0, 0.017, 1.0, 1.02),
]


@pytest.fixture(scope="module")
def pd_fmu(tmp_path_factory):
    from ckc_fmu.export.build.v2 import BUILDER
    from ckc_fmu.core.interfaces import CARTESIAN_PD

    path, _ = BUILDER.build_one(CARTESIAN_PD, tmp_path_factory.mktemp("fmu_schedule"))
    return path


def run_rows(fmu, **params):
    out = []
    with Instance(fmu, sample_period=1e-3, **params) as c:
        for k, row in enumerate(ROWS):
            c.set(**dict(zip(INPUTS, row)))
            out.append(c.get("F1", "F2"))
            c.step(1e-3, t=k * 1e-3)
        assert not c.errors()
    return out


def run_core(schedule):
    core = CartesianPD(P, PDGains(), sample_period=1e-3, schedule=schedule)
    return [list(core.output(k * 1e-3, *row)) for k, row in enumerate(ROWS)]


def test_schedule_off_by_default_and_declared(pd_fmu):
    from fmpy import read_model_description

    md = {v.name: v for v in read_model_description(str(pd_fmu)).modelVariables}
    assert md["gain_schedule"].type == "Boolean" and md["gain_schedule"].start in ("false", False, "0")
    assert md["schedule_wn1"].unit == "rad/s" and math.isnan(float(md["schedule_wn1"].start))
    assert run_rows(pd_fmu) == run_core(None)


def test_default_schedule_keeps_the_fixed_gains_poles(pd_fmu):
    got = run_rows(pd_fmu, gain_schedule=True)
    want = run_core(GainSchedule.from_gains((2400.0, 2600.0, 20.0, 20.0), P))
    fixed = run_core(None)
    for g, w in zip(got, want):
        assert g == pytest.approx(w, rel=1e-12, abs=1e-12)
    assert got[0] == pytest.approx(fixed[0], rel=1e-9)       # home: the fixed design
    assert abs(got[1][0] - fixed[1][0]) > 1e-6 * abs(fixed[1][0])  # away from home: different gains


def test_schedule_with_given_design_poles(pd_fmu):
    got = run_rows(pd_fmu, gain_schedule=True, schedule_wn1=50.0, schedule_wn2=80.0,
                   schedule_zeta1=0.7, schedule_zeta2=0.6)
    want = run_core(GainSchedule(axis_poles((50.0, 80.0), (0.7, 0.6)), P))
    for g, w in zip(got, want):
        assert g == pytest.approx(w, rel=1e-12, abs=1e-12)


def test_partly_given_design_poles_are_an_error(pd_fmu):
    with Instance(pd_fmu, initialize=False, gain_schedule=True, schedule_wn1=50.0) as c:
        with pytest.raises(FmuFailure) as exc:
            c.call("exitInitializationMode")
        assert exc.value.status == 3  # fmi2Error
        with pytest.raises(FmuFailure):
            c.step(1e-3)
    msg = " ".join(exc.value.messages)
    assert INVALID_PARAMETER in msg and "must be given together" in msg, msg
