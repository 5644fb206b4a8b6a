"""Controller design tools against independent references.

References: MODEL.md's published eigenvalues and spectral radii, the report's gains, a
closed-loop matrix built here from finite differences of G (not from the package's
linearization), scipy's solve_ivp stepping the sampled loop, the nonlinear core
controller + plant, and scipy's fsolve for the static equilibrium.
"""
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

from ckc_fmu.analysis import design as D
from ckc_fmu.core import dynamics, kinematics
from ckc_fmu.core.control import CartesianPD, PDGains
from ckc_fmu.core.integrator import advance
from ckc_fmu.analysis.linearize import linearize
from ckc_fmu.core.params import REPORT as P

REPORT_GAINS = (2400.0, 2600.0, 20.0, 20.0)          # the report's published gains
MODEL_POLES = [-16.95 + 61.83j, -16.95 - 61.83j, -16.95 + 64.58j, -16.95 - 64.58j]  # MODEL.md


def fd_stiffness(l1, l2, h=1e-6):
    """dG/dl by central differences of the printed G (eqs. 6-7)."""
    k = np.zeros((2, 2))
    for j in range(2):
        e = np.zeros(2)
        e[j] = h
        gp = np.array(dynamics.gravity(l1 + e[0], l2 + e[1], P))
        gm = np.array(dynamics.gravity(l1 - e[0], l2 - e[1], P))
        k[:, j] = (gp - gm) / (2 * h)
    return k


def reference_eigenvalues(gains, l1, l2):
    """Eigenvalues of m1 l'' + D l' + (K + P) l = 0, K from finite differences, by numpy."""
    kp1, kp2, kd1, kd2 = gains
    k = fd_stiffness(l1, l2)
    m = np.zeros((4, 4))
    m[:2, 2:] = np.eye(2)
    m[2:, :2] = -(k + np.diag([kp1, kp2])) / P.m1
    m[2:, 2:] = -np.diag([kd1, kd2]) / P.m1
    return np.linalg.eigvals(m)


def match(a, b):
    """Largest relative distance from each pole of b to the nearest pole of a (multisets of 4)."""
    a = list(a)
    worst = 0.0
    for v in b:
        i = min(range(len(a)), key=lambda k: abs(a[k] - v))
        worst = max(worst, abs(a[i] - v) / abs(v))
        a.pop(i)
    return worst


# ------------------------------------------------------------------------- continuous loop

def test_stiffness_matches_finite_differences_of_G():
    for l in (P.home, (0.95, 0.90), (1.0, 1.02), (0.81, 0.85)):
        k11, k22, k12 = D.stiffness(*l, P)
        np.testing.assert_allclose([[k11, k12], [k12, k22]], fd_stiffness(*l), rtol=1e-6)


@pytest.mark.parametrize("roots", [(1.0, 2.0, 3.0), (-4373.2, 5051.18, 5055.49), (5.0, 5.0 + 1e-4, -2.0),
                                   (0.5, 7.0, 7.0)])
def test_cubic_real_roots_against_numpy(roots):
    from ckc_fmu.core.gain_schedule import cubic_real_roots
    coeffs = -0.59 * np.poly(roots)
    got = sorted(cubic_real_roots(*coeffs))
    want = sorted(r.real for r in np.roots(coeffs) if abs(r.imag) < 1e-6 * abs(r))
    assert len(got) >= len(set(np.round(want, 3))) and len(got) <= 3
    for w in want:
        assert min(abs(g - w) for g in got) <= 1e-6 * max(1.0, abs(w))
    # one real root and a complex pair
    got = cubic_real_roots(1.0, 0.0, 1.0, -2.0)            # x^3 + x - 2 = (x - 1)(x^2 + x + 2)
    assert got == pytest.approx([1.0], rel=1e-14)


def test_report_gains_give_model_eigenvalues():
    ev = D.eigenvalues(REPORT_GAINS, *P.home, P)
    assert match(ev, MODEL_POLES) < 1e-4          # MODEL.md prints 2 decimals
    assert match(reference_eigenvalues(REPORT_GAINS, *P.home), ev) < 1e-8
    md = D.modes(ev)
    assert [m["wn"] for m in md] == pytest.approx([64.11, 66.77], abs=0.01)   # "wn ~ 64 and 67 rad/s"
    assert [m["zeta"] for m in md] == pytest.approx([0.26, 0.26], abs=0.01)


def test_design_for_model_poles_returns_report_gains():
    d = D.place(MODEL_POLES, *P.home, P)
    assert d.exact
    # the report: hand-tuned gains within 10 % of the designed ones; MODEL.md's poles are
    # rounded to 0.005/s, which moves the gains by < 0.05 %
    for got, want in zip(d.gains, REPORT_GAINS):
        assert got == pytest.approx(want, rel=0.10)
        assert got == pytest.approx(want, rel=5e-3)
    assert match(reference_eigenvalues(d.gains, *P.home), MODEL_POLES) < 1e-9


@pytest.mark.parametrize("poles, at", [
    (D.axis_poles([64.0, 67.0], [0.26, 0.26]), None),
    (D.axis_poles([40.0, 90.0], [0.7, 0.5]), (0.95, 0.90)),
    (D.axis_poles([80.0, 60.0], [1.2, 0.9]), (1.0, 1.02)),                    # over-damped axis 1 (real poles)
    ([-30.0, -45.0, -50.0 + 20.0j, -50.0 - 20.0j], (0.86, 0.92)),
    ([-20.0 + 100.0j, -20.0 - 100.0j, -35.0 + 20.0j, -35.0 - 20.0j], None),
])
def test_placed_poles_are_the_requested_ones(poles, at):
    l = at or P.home
    d = D.place(poles, *l, P)
    assert d.exact and min(d.gains) >= 0.0
    assert match(reference_eigenvalues(d.gains, *l), poles) < 1e-8
    assert match(d.achieved, poles) < 1e-8


def test_per_axis_design_assigns_the_first_pair_to_axis_1():
    # decoupled intuition: a_i = K_ii + kp_i ~ m1 wn_i^2, kd_i ~ 2 zeta_i wn_i m1 (coupling K12 is small)
    d = D.place(D.axis_poles([40.0, 90.0], [0.7, 0.5]), *P.home, P)
    kp1, kp2, kd1, kd2 = d.gains
    assert kp1 == pytest.approx(P.m1 * 40.0 ** 2, rel=0.1) and kp2 == pytest.approx(P.m1 * 90.0 ** 2, rel=0.1)
    assert kd1 == pytest.approx(2 * 0.7 * 40 * P.m1, rel=0.1) and kd2 == pytest.approx(2 * 0.5 * 90 * P.m1, rel=0.1)


def test_unplaceable_poles_give_best_fit_and_the_achieved_poles():
    # four poles at -5: the exact real solutions need a negative kp (a destabilising spring
    # that gravity's stiffness must outweigh); gains are non-negative, so a fit is returned
    poles = [-5.0] * 4
    d = D.place(poles, *P.home, P)
    assert not d.exact
    assert min(d.gains) >= 0.0
    assert match(reference_eigenvalues(d.gains, *P.home), d.achieved) < 1e-8
    assert d.max_pole_error > 0.01
    assert d.candidates, "the cubic has exact real roots here"
    w = 5.0 ** np.arange(5)                # a 4-fold pole is ill-conditioned: compare polynomial coefficients
    for g in d.candidates:
        assert min(g) < 0.0
        np.testing.assert_allclose(np.real(np.poly(reference_eigenvalues(g, *P.home))) / w, np.poly(poles) / w,
                                   atol=1e-7)


@pytest.mark.parametrize("poles, message", [
    ([1 + 2j, 1 - 2j, -3, -4], "left half-plane"),
    ([-1 + 2j, -1 - 3j, -3, -4], "conjugate"),
    ([-1, -2, -3], "4 closed-loop poles"),
    ([0.0, -2, -3, -4], "left half-plane"),
])
def test_bad_poles_are_refused(poles, message):
    with pytest.raises(ValueError, match=message):
        D.place(poles, *P.home, P)


# ------------------------------------------------------------------------- sampled loop

def test_spectral_radius_reproduces_model():
    rho = {f: D.spectral_radius(REPORT_GAINS, f, *P.home, P) for f in (3, 30, 100, 200)}
    assert rho[3] == pytest.approx(211, rel=0.01)
    assert rho[30] == pytest.approx(1.9, abs=0.02)
    assert rho[100] == pytest.approx(0.985, abs=0.001)
    assert rho[200] == pytest.approx(0.94, abs=0.005)
    for f in np.geomspace(100, 5000, 15):
        assert D.spectral_radius(REPORT_GAINS, f, *P.home, P) < 1.0
    # fast sampling tends to the continuous loop: rho -> exp(max Re(lambda) T)
    assert D.spectral_radius(REPORT_GAINS, 5000, *P.home, P) == pytest.approx(math.exp(-16.949 / 5000), rel=1e-4)


def test_slowest_stable_rate():
    f = D.slowest_stable_rate(REPORT_GAINS, *P.home, P)
    assert 35.0 < f < 100.0                                             # MODEL.md: "roughly 35-100 Hz"
    assert D.spectral_radius(REPORT_GAINS, f, *P.home, P) == pytest.approx(1.0, abs=1e-6)
    assert D.spectral_radius(REPORT_GAINS, 0.99 * f, *P.home, P) > 1.0
    assert D.spectral_radius(REPORT_GAINS, 1.01 * f, *P.home, P) < 1.0


def simulate_sampled_linear(gains, rate, x0, n):
    """The sampled linear loop stepped sample by sample with solve_ivp (held force, backward difference)."""
    a, b, _ = linearize(*P.home, P)
    T = 1.0 / rate
    kp, kd = np.array(gains[:2]), np.array(gains[2:])
    x = np.array(x0, dtype=float)
    prev = x[:2].copy()                      # controller memory: previous measured dl
    out = [np.concatenate([x, prev])]
    for _ in range(n):
        u = -kp * x[:2] - kd * (x[:2] - prev) / T
        prev = x[:2].copy()
        sol = solve_ivp(lambda t, z: a @ z + b @ u, (0.0, T), x, method="DOP853", rtol=1e-11, atol=1e-14 * np.max(np.abs(x)))
        x = sol.y[:, -1]
        out.append(np.concatenate([x, prev]))
    return np.array(out)


@pytest.mark.parametrize("rate", [30.0, 100.0])
def test_discrete_model_matches_solve_ivp(rate):
    x0 = [1e-3, -5e-4, 0.0, 0.0]
    n = 60
    xs = simulate_sampled_linear(REPORT_GAINS, rate, x0, n)
    phi = D.sampled_loop_matrix(REPORT_GAINS, 1.0 / rate, *P.home, P)
    X = np.concatenate([x0, x0[:2]])
    for k in range(n + 1):
        np.testing.assert_allclose(xs[k], X, rtol=1e-6, atol=1e-8 * np.max(np.abs(X)))
        X = phi @ X
    # growth rate of the stepped simulation against the spectral radius
    rho = D.spectral_radius(REPORT_GAINS, rate, *P.home, P)
    growth = (np.linalg.norm(xs[n]) / np.linalg.norm(xs[n // 2])) ** (1.0 / (n - n // 2))
    assert growth == pytest.approx(rho, rel=0.03)


def test_nonlinear_core_loop_grows_at_the_spectral_radius():
    """The core CartesianPD (cartesian errors through J^-1) on the nonlinear plant, sampled at 30 Hz."""
    rate = 30.0
    T = 1.0 / rate
    # equilibrium of the nonlinear loop without feed-forward: P J^-1 (p_d - p(l)) = G(l)
    xd, yd = kinematics.forward(*P.home, P)

    def residual(l):
        x, y = kinematics.forward(*l, P, stroke=False)
        ji = kinematics.jacobian_inverse(*l, P, stroke=False)
        e1 = ji[0] * (xd - x) + ji[1] * (yd - y)
        e2 = ji[2] * (xd - x) + ji[3] * (yd - y)
        g1, g2 = dynamics.gravity(*l, P)
        return [2400 * e1 - g1, 2600 * e2 - g2]

    leq = fsolve(residual, P.home, xtol=1e-14)
    c = CartesianPD(P, PDGains(), sample_period=T)
    rhs = dynamics.make_rhs(P)
    z = (leq[0] + 2e-12, leq[1] - 1e-12, 0.0, 0.0)
    errs = []
    for k in range(26):
        f = c.output(k * T, xd, yd, 0.0, 0.0, z[0], z[1])
        z = advance(rhs, z, f[0], f[1], T, 1e-4)
        errs.append(math.hypot(z[0] - leq[0], z[1] - leq[1]))
    rho = D.spectral_radius(REPORT_GAINS, rate, *leq, P)
    growth = (errs[25] / errs[10]) ** (1.0 / 15)
    assert errs[25] < 1e-4                         # still in the linear range
    assert growth == pytest.approx(rho, rel=0.03)


def test_nonlinear_core_loop_with_gravity_feedforward_decays_at_the_spectral_radius():
    """With feed-forward G(l_k) the sampled loop is the one with P - K; checked on the nonlinear loop at 100 Hz."""
    rate, T = 100.0, 0.01
    xd, yd = kinematics.forward(*P.home, P)
    c = CartesianPD(P, PDGains(), sample_period=T, gravity_feedforward=True)
    rhs = dynamics.make_rhs(P)
    z = (P.home_l1 + 2e-6, P.home_l2 - 1e-6, 0.0, 0.0)
    errs = []
    for k in range(401):
        f = c.output(k * T, xd, yd, 0.0, 0.0, z[0], z[1])
        z = advance(rhs, z, f[0], f[1], T, 1e-3)
        errs.append(math.hypot(z[0] - P.home_l1, z[1] - P.home_l2, z[2] * T, z[3] * T))
    # geometric mean of the decay over 200 samples, from windows of one oscillation period
    w = 7
    a, b = max(errs[100:100 + w]), max(errs[300:300 + w])
    growth = (b / a) ** (1.0 / 200)
    rho_ff = D.spectral_radius(REPORT_GAINS, rate, *P.home, P, gravity_feedforward=True)
    rho = D.spectral_radius(REPORT_GAINS, rate, *P.home, P)
    assert math.log(growth) == pytest.approx(math.log(rho_ff), rel=0.05)
    assert abs(math.log(rho) - math.log(rho_ff)) > 0.05 * abs(math.log(rho_ff))   # the two models differ


# ------------------------------------------------------------------------- gain schedule

def path_configurations():
    confs = D.workspace_configurations(P, 25)
    return [l for pts in confs.values() for l in pts]


def test_schedule_at_home_equals_fixed_design():
    sched = D.GainSchedule(D.report_poles(P), P)
    assert sched(*P.home) == pytest.approx(REPORT_GAINS, rel=1e-9)
    d = D.place(MODEL_POLES, *P.home, P)
    assert D.GainSchedule(MODEL_POLES, P)(*P.home) == pytest.approx(d.gains, rel=1e-9)


@pytest.mark.parametrize("poles", [None, D.axis_poles([40.0, 90.0], [0.7, 0.5])])
def test_scheduled_poles_stay_at_design_poles_over_the_paths(poles):
    poles = poles if poles is not None else D.report_poles(P)
    sched = D.GainSchedule(poles, P)
    fixed = D.place(poles, *P.home, P).gains
    worst_sched = worst_fixed = 0.0
    confs = path_configurations()
    assert len(confs) == 75
    for l in confs:
        worst_sched = max(worst_sched, match(reference_eigenvalues(sched(*l), *l), poles))
        worst_fixed = max(worst_fixed, match(reference_eigenvalues(fixed, *l), poles))
    assert worst_sched < 0.01          # the requirement
    assert worst_sched < 1e-6          # what the exact schedule actually achieves
    assert worst_fixed > 1e-4          # and the fixed gains do drift (the test is not vacuous)
    assert sched.fallbacks == 0


def test_schedule_runs_without_scipy_or_numpy():
    """The FMU vendors ckc_fmu.core.gain_schedule: it must work with scipy and numpy unavailable."""
    code = ("import sys; sys.modules['scipy'] = None; sys.modules['numpy'] = None\n"
            "from ckc_fmu.core.gain_schedule import GainSchedule, axis_poles\nfrom ckc_fmu.core.params import REPORT as P\n"
            "s = GainSchedule(axis_poles([64.11, 66.77], [0.2644, 0.2538]), P)\n"
            "print(repr(s(0.95, 0.9)))\nimport numpy\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert "ModuleNotFoundError" in r.stderr or "ImportError" in r.stderr, r.stderr   # numpy really blocked
    g = eval(r.stdout)
    poles = D.axis_poles([64.11, 66.77], [0.2644, 0.2538])
    assert match(reference_eigenvalues(g, 0.95, 0.9), poles) < 1e-6


def test_schedule_from_gains_and_from_fmu_parameters():
    from ckc_fmu.core.gain_schedule import schedule_from_parameters

    s = D.GainSchedule.from_gains(REPORT_GAINS, P)
    assert s(*P.home) == pytest.approx(REPORT_GAINS, rel=1e-9)
    l = (0.95, 0.90)
    assert match(reference_eigenvalues(s(*l), *l), MODEL_POLES) < 1e-4          # the poles of the report's gains
    assert schedule_from_parameters(P, REPORT_GAINS)(*l) == pytest.approx(s(*l), rel=1e-12)
    t = schedule_from_parameters(P, REPORT_GAINS, 50.0, 80.0, 0.7, 0.6)
    assert match(reference_eigenvalues(t(*l), *l), D.axis_poles([50, 80], [0.7, 0.6])) < 1e-8
    with pytest.raises(ValueError, match="given together"):
        schedule_from_parameters(P, REPORT_GAINS, 50.0, math.nan, 0.7, 0.6)


def test_schedule_rejects_reference_that_misses_the_poles():
    with pytest.raises(ValueError, match="do not place"):
        D.GainSchedule(D.report_poles(P), P, reference=(2000.0, 2600.0, 20.0, 20.0))


# ------------------------------------------------------------------------- gravity sag

def hold_home(gravity_feedforward, t_end=1.5, T=1e-3):
    """Core controller + core plant holding home still (zero path speed) to steady state."""
    xd, yd = kinematics.forward(*P.home, P)
    c = CartesianPD(P, PDGains(), sample_period=T, gravity_feedforward=gravity_feedforward)
    rhs = dynamics.make_rhs(P)
    z = (P.home_l1, P.home_l2, 0.0, 0.0)
    for k in range(int(round(t_end / T))):
        f = c.output(k * T, xd, yd, 0.0, 0.0, z[0], z[1])
        z = advance(rhs, z, f[0], f[1], T, T)
    return np.array(z[:2]) - np.array(P.home), np.array(z[2:])


def test_static_sag_without_feedforward_matches_prediction():
    sag, v = hold_home(False)
    assert np.max(np.abs(v)) < 1e-6                     # at rest
    g = np.array(dynamics.gravity(*P.home, P))
    predicted = -np.linalg.solve(np.diag(REPORT_GAINS[:2]), g)   # P^-1 G in joint space (F = -P dl = G)
    assert predicted == pytest.approx([2.3e-3, 1.8e-3], abs=0.06e-3)     # MODEL.md: about 2.3 / 1.8 mm
    # P^-1 G neglects the gravity stiffness K (K/P ~ 1 %) and the J^-1 nonlinearity
    np.testing.assert_allclose(sag, predicted, rtol=0.03)
    # the nonlinear static equilibrium (fsolve), the tight reference
    xd, yd = kinematics.forward(*P.home, P)

    def residual(l):
        x, y = kinematics.forward(*l, P, stroke=False)
        ji = kinematics.jacobian_inverse(*l, P, stroke=False)
        return [2400 * (ji[0] * (xd - x) + ji[1] * (yd - y)) - dynamics.gravity(*l, P)[0],
                2600 * (ji[2] * (xd - x) + ji[3] * (yd - y)) - dynamics.gravity(*l, P)[1]]

    leq = fsolve(residual, P.home, xtol=1e-14) - np.array(P.home)
    np.testing.assert_allclose(sag, leq, rtol=1e-5)


def test_static_sag_with_feedforward_is_below_005_mm():
    sag, v = hold_home(True)
    assert np.max(np.abs(sag)) < 0.05e-3
    assert np.max(np.abs(v)) < 1e-6


# ------------------------------------------------------------------------- command line

def test_cli_design_for_model_poles(cli):
    r = cli("design", "--poles=" + ",".join(f"{v.real}{v.imag:+}j" for v in MODEL_POLES), "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    g = out["gains"]
    assert [g["kp1"], g["kp2"], g["kd1"], g["kd2"]] == pytest.approx(REPORT_GAINS, rel=0.10)
    assert out["design"]["exact"] is True
    ach = [complex(*v) for v in out["design"]["achieved"]]
    assert match(reference_eigenvalues([g["kp1"], g["kp2"], g["kd1"], g["kd2"]], *P.home), ach) < 1e-8
    assert match(ach, MODEL_POLES) < 1e-9


def test_cli_wn_zeta_text_output(cli):
    r = cli("design", "--wn", "64,67", "--zeta", "0.26,0.26", "--at", "0.9,0.88")
    assert r.returncode == 0, r.stderr
    assert "achieved  poles" in r.stdout and "l1 = 0.9000 m" in r.stdout and "Over the three paths" in r.stdout


def test_cli_gains_and_rates(cli, tmp_path):
    png = tmp_path / "rho.png"
    r = cli("design", "--gains", "2400,2600,20,20", "--rates", "3,30,100,200", "--plot", str(png), "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    ev = [complex(*v) for v in out["eigenvalues"]]
    assert match(ev, MODEL_POLES) < 1e-4
    rho = out["sampled"]["spectral_radius"]
    assert rho[0] == pytest.approx(211, rel=0.01) and rho[1] == pytest.approx(1.9, abs=0.02)
    assert rho[2] == pytest.approx(0.985, abs=0.001) and rho[3] == pytest.approx(0.94, abs=0.005)
    assert 35 < out["sampled"]["slowest_stable_rate"] < 100
    ws = out["workspace"]
    assert ws["configurations"] == 180
    assert ws["modes"][0]["wn_min"] <= 64.11 <= ws["modes"][0]["wn_max"]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("args, message", [
    (["--poles=1+2j,1-2j,-3,-4"], "left half-plane"),
    (["--poles=-1+2j,-1-2j,-3"], "4 closed-loop poles"),
    (["--poles=-1+2j,-1-2j,-3,abc"], "is not a number"),
    (["--poles=-1+2j,-1-3j,-3,-4"], "conjugate"),
    (["--gains", "2400,2600,20"], "expected 4 numbers"),
    (["--gains", "2400,x,20,20"], "expected KP1,KP2,KD1,KD2"),
    (["--wn", "64,67"], "--wn and --zeta go together"),
    (["--wn", "64,67", "--zeta", "0.26,-0.1"], "damping ratio"),
    (["--at", "0.2,0.3"], "unreachable"),
    (["--at", "0.5,1.2"], "outside the actuator stroke"),
    (["--rates", "3,-30"], "positive"),
])
def test_cli_bad_input_exits_2(cli, args, message):
    r = cli("design", *args)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert message in r.stderr
    assert "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
