"""The emulator backend: the lab profile's drive physics against closed forms, its sensors,
its faults, and the real-time clock (with a fake clock, so nothing here is timed)."""
import math
import statistics

import pytest

from ckc_fmu.core.dynamics import gravity
from ckc_fmu.hardware.driver import DriverFault
from ckc_fmu.hardware.emulator import LabModel, LabProfile, make_emulator, make_profile
from ckc_fmu.core.params import REPORT

QUIET = dict(lvdt_noise=0.0, adc_bits=40, backlash=0.0)   # exact sensors for the physics checks


def lab(**kw):
    em = make_emulator("lab", **kw)
    em.reset()
    em.begin(False)
    return em


def test_derived_drive_constants_follow_from_the_documented_values():
    p = LabProfile()
    r = 2 * math.pi / 5.08e-3                                 # 0.2 in lead: 1236.8 rad/m
    assert p.ratio(0) == pytest.approx(1236.8, rel=1e-4)
    assert p.reflected_mass(0) == pytest.approx(2.1e-5 * r * r, rel=1e-12)        # 32.1 kg
    assert p.reflected_mass(0) == pytest.approx(32.12, rel=1e-3)
    assert p.back_emf_damping(0) == pytest.approx(0.9 * 0.043 ** 2 * r * r / 2.0, rel=1e-12)  # 1273 N s/m
    assert p.coulomb_force(1) == pytest.approx(0.010 * r, rel=1e-12)                # 12.4 N
    assert p.command_gain(0) == 1.0 and p.command_gain(1) == pytest.approx(0.040 / 0.043, rel=1e-12)
    assert p.resolution() == pytest.approx(0.4 / 4096)                              # 12-bit LVDT channel


def test_gravity_hold_is_a_static_equilibrium_of_the_whole_drive_chain():
    em = lab(**QUIET)
    m = em.model
    g1, g2 = gravity(REPORT.home_l1, REPORT.home_l2, REPORT)
    half = 0.5 * m.profile.backlash[0]
    k = m.profile.stiffness[0]
    assert m.x[4] - m.x[0] == pytest.approx(-(half + abs(g1) / k), abs=1e-15)  # nut pulls back on the link
    em.write(g1 / m.profile.command_gain(0), g2 / m.profile.command_gain(1))
    for _ in range(20):
        em.step(0.01)
    r = em.read()
    assert abs(r.l1 - REPORT.home_l1) < 1e-7 and abs(r.l2 - REPORT.home_l2) < 1e-7
    assert abs(r.l1_dot) < 1e-6 and abs(r.l2_dot) < 1e-6


def test_terminal_velocity_of_the_voltage_mode_drive():
    # steady state of   g F - b_emf w - F_m = 0,  F_m - b_v w - F_k = 0,  F_k = G:  w = (g F - G) / (b_emf + b_v)
    em = lab(coulomb=0.0, **QUIET)
    p = em.model.profile
    dF = 13.0
    g1, g2 = gravity(REPORT.home_l1, REPORT.home_l2, REPORT)
    em.write((g1 + dF) / p.command_gain(0), (g2 - dF) / p.command_gain(1))
    for _ in range(25):
        em.step(0.01)           # 0.25 s, ten mechanical time constants (m_r / b = 25 ms)
    r = em.read()
    g1n, g2n = gravity(r.l1, r.l2, REPORT)
    w1 = (g1 + dF - g1n) / (p.back_emf_damping(0) + p.viscous_damping(0))
    w2 = (g2 - dF - g2n) / (p.back_emf_damping(1) + p.viscous_damping(1))
    assert r.l1_dot == pytest.approx(w1, rel=0.01) and r.l2_dot == pytest.approx(w2, rel=0.01)
    assert 0.009 < r.l1_dot < 0.011                          # about 1 cm/s for 13 N


def test_coulomb_friction_takes_its_share_of_the_force():
    # with Coulomb friction Fc the terminal velocity is (g F - G - Fc) / b once the drive slides
    em = lab(**QUIET)
    p = em.model.profile
    g1, g2 = gravity(REPORT.home_l1, REPORT.home_l2, REPORT)
    fc1, fc2 = p.coulomb_force(0), p.coulomb_force(1)
    em.write((g1 + 2 * fc1) / p.command_gain(0), (g2 + 0.5 * fc2) / p.command_gain(1))
    for _ in range(25):
        em.step(0.01)
    r = em.read()
    b1 = p.back_emf_damping(0) + p.viscous_damping(0)
    assert r.l1_dot == pytest.approx((2 * fc1 - fc1) / b1, rel=0.02)     # slides at Fc / b
    assert abs(r.l2_dot) < 3 * p.friction_smoothing                      # below Fc: (almost) stuck


def test_lvdt_readings_are_quantized_noisy_sampled_and_seeded():
    def readings(seed):
        em = lab(seed=seed)
        p = em.model.profile
        g1, g2 = gravity(REPORT.home_l1, REPORT.home_l2, REPORT)
        em.write(g1 / p.command_gain(0), g2 / p.command_gain(1))
        out = []
        for _ in range(400):
            em.step(2.5e-3)                  # 2.5 ms steps, 1 kHz DAQ: the reading is up to 0.5 ms old
            out.append(em.read())
        return em, out
    em, rs = readings(0)
    q = em.model.profile.resolution()
    assert all(abs(r.l1 / q - round(r.l1 / q)) < 1e-6 for r in rs)                   # on the ADC grid
    assert all(abs(r.t * 1000 - round(r.t * 1000)) < 1e-6 for r in rs)                # DAQ instants
    assert all(0.0 <= em_t - r.t < 1e-3 + 1e-12 for em_t, r in zip((2.5e-3 * (i + 1) for i in range(400)), rs))
    sd = statistics.pstdev(r.l1 for r in rs)
    sigma = math.sqrt(0.03e-3 ** 2 + q * q / 12)             # noise plus quantization, about 0.04 mm
    assert 0.6 * sigma < sd < 1.5 * sigma
    assert abs(statistics.fmean(r.l1 for r in rs) - REPORT.home_l1) < q
    _, again = readings(0)
    _, other = readings(1)
    assert [r.l1 for r in again] == [r.l1 for r in rs] and [r.l1 for r in other] != [r.l1 for r in rs]


def test_end_stop_is_a_driver_fault():
    em = lab(**QUIET)
    em.write(200.0, 0.0)
    with pytest.raises(DriverFault, match=r"end stop: l1 .* stroke \[0.7, 1.1\] m"):
        for _ in range(500):
            em.step(0.01)


def test_realtime_catches_up_with_the_clock_in_daq_ticks():
    now = [100.0]
    em = make_emulator("ideal", clock=lambda: now[0])
    em.reset()
    em.begin(True)
    g = gravity(REPORT.home_l1, REPORT.home_l2, REPORT)
    assert em.read().t == 0.0                       # held still until the first command
    now[0] += 5.0
    assert em.read().t == 0.0
    em.write(*g)                                    # the session clock starts here
    now[0] += 0.0105
    r = em.read()
    assert r.t == pytest.approx(0.010, abs=1e-12)   # the latest 1 kHz tick
    em.write(0.0, 0.0)                              # gravity takes over from here
    now[0] += 0.05
    r = em.read()
    assert r.t == pytest.approx(0.060, abs=1e-12) and r.l1 > REPORT.home_l1


def test_realtime_catch_up_is_bounded_and_the_time_given_up_is_counted():
    now = [100.0]
    em = make_emulator("ideal", clock=lambda: now[0])
    em.reset()
    em.begin(True)
    em.write(0.0, 0.0)
    now[0] += 0.0405
    assert em.read().t == pytest.approx(0.040, abs=1e-12) and em.lag == 0.0      # within the bound: all of it
    now[0] += 2.0                                   # the server did not run for 2 s (a starved CPU)
    r = em.read()
    # one catch-up computes MAX_CATCH_UP (50 ms = 50 ticks) of physics, not 2 s of it
    assert r.t == pytest.approx(0.040 + 0.050, abs=1e-12)
    assert em.lag == pytest.approx(2.0 - 0.050, abs=1e-9) and em.overruns == 1
    now[0] += 0.0100                                # from here the robot's time follows the clock again
    assert em.read().t == pytest.approx(0.100, abs=1e-12)
    em.begin(True)
    assert (em.lag, em.overruns) == (0.0, 0)        # per session


def test_realtime_catch_up_spends_at_most_its_wall_clock_budget():
    from ckc_fmu.hardware.emulator import CATCH_UP_BUDGET
    now = [100.0]

    def slow_clock():                               # every reading of the clock finds 1 ms more passed:
        now[0] += 1e-3                              # each tick of physics costs a millisecond of CPU
        return now[0]
    em = make_emulator("ideal", clock=slow_clock)
    em.reset()
    em.begin(True)
    em.write(0.0, 0.0)                              # clock at 100.001: the session starts
    now[0] += 0.0300                                # 30 ticks owed
    r = em.read()
    # about 31 ticks owed (the clock's own readings add a millisecond or two); the catch-up stops
    # once it has spent more than its budget (5 ms: 6 ticks of 1 ms) and gives the rest up
    spent = int(CATCH_UP_BUDGET / 1e-3) + 1
    assert r.t == pytest.approx(spent * 1e-3, abs=1e-12)
    assert em.lag == pytest.approx(0.031 - spent * 1e-3, abs=1.5e-3) and em.overruns == 1


def test_profile_overrides_are_checked():
    assert make_profile("lab", coulomb=0.0).coulomb == (0.0, 0.0)
    assert make_profile("lab", lead=(5e-3, 6e-3)).lead == (5e-3, 6e-3)
    with pytest.raises(ValueError, match="no parameter.*frobnicate"):
        make_profile("lab", frobnicate=1)
    with pytest.raises(ValueError, match="lead must be positive"):
        make_profile("lab", lead=-1.0)
    with pytest.raises(ValueError, match="unknown emulator profile"):
        make_profile("perfect")
    assert isinstance(make_emulator("lab").model, LabModel)
