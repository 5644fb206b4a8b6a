"""Metrics on synthetic trajectories with known answers (no simulation involved)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from ckc_fmu.analysis.metrics import compute, fit_ellipse
from ckc_fmu.core.params import REPORT
from ckc_fmu.core.paths import PathSpec, Trajectory

MM = 1e-3


def _desired(traj, t):
    d = np.array([traj.evaluate(ti) for ti in t])
    return d[:, 0], d[:, 1], d[:, 2], d[:, 3]


def test_line_offset_by_exactly_3_mm():
    traj = Trajectory(PathSpec.of("line"), REPORT)
    t = np.arange(0.0, 7.0, 1e-3)
    xd, yd, vxd, vyd = _desired(traj, t)
    # the line y = -x - 0.42 has unit normal (1, 1)/sqrt(2): move every point 3 mm along it,
    # and lag 2 mm along the path; speed 76 % of desired
    n = np.array([1.0, 1.0]) / math.sqrt(2)
    tang = np.array([1.0, -1.0]) / math.sqrt(2)
    x = xd + 3 * MM * n[0] - 2 * MM * tang[0]
    y = yd + 3 * MM * n[1] - 2 * MM * tang[1]
    f1 = np.sin(t) * 4.0
    f2 = -np.cos(t) * 9.5
    m = compute(t, x, y, xd, yd, 0.76 * vxd, 0.76 * vyd, vxd, vyd, f1, f2, traj, settling_time=1.0)
    assert m.window == (pytest.approx(3.0), pytest.approx(min(traj.t_end, t[-1])))
    assert m.max_path_deviation_mm == pytest.approx(3.0, abs=1e-6)
    assert m.rms_path_deviation_mm == pytest.approx(3.0, abs=1e-6)
    assert m.max_tracking_error_mm == pytest.approx(math.hypot(3.0, 2.0), abs=1e-6)
    assert m.velocity_ratio == pytest.approx(0.76, abs=1e-12)
    assert m.peak_F1_N == pytest.approx(4.0, abs=1e-5) and m.peak_F2_N == pytest.approx(9.5, abs=1e-5)
    assert m.circle_fit is None


def test_circle_shifted_left_5_mm_and_compressed_3_mm_vertically():
    traj = Trajectory(PathSpec.of("circle", laps=1.25), REPORT)
    cx, cy, r = 13.5 * 0.0254, -33.0 * 0.0254, math.sqrt(14.0) * 0.0254
    t = np.arange(0.0, traj.t_end, 1e-2)
    xd, yd, vxd, vyd = _desired(traj, t)
    th = np.arctan2(yd - cy, xd - cx)
    # the report's experiment: centre 5 mm to the left, height 3 mm smaller (semi-axis 1.5 mm less)
    x = cx - 5 * MM + r * np.cos(th)
    y = cy + (r - 1.5 * MM) * np.sin(th)
    z = np.zeros_like(t)
    m = compute(t, x, y, xd, yd, vxd, vyd, vxd, vyd, z, z, traj, settling_time=1.0)
    c = m.circle_fit
    assert c["centre_shift_x_mm"] == pytest.approx(-5.0, abs=1e-6)
    assert c["centre_shift_y_mm"] == pytest.approx(0.0, abs=1e-6)
    assert c["size_error_x_mm"] == pytest.approx(0.0, abs=1e-6)
    assert c["size_error_y_mm"] == pytest.approx(-3.0, abs=1e-6)
    assert c["desired_radius_m"] == pytest.approx(r, rel=1e-9)
    assert c["coverage_turns"] > 1.0
    # the deviation of a shifted ellipse from the circle: at most the 5 mm shift plus 1.5 mm
    assert 5.0 - 1.5 < m.max_path_deviation_mm <= 5.0 + 1.5 + 1e-6
    assert m.velocity_ratio == pytest.approx(1.0, abs=1e-12)


def test_ellipse_fit_recovers_an_exact_ellipse_from_an_arc():
    th = np.linspace(0.3, 4.0, 300)
    cx, cy, a, b = fit_ellipse(0.2 + 0.05 * np.cos(th), -0.8 + 0.03 * np.sin(th))
    assert (cx, cy, a, b) == pytest.approx((0.2, -0.8, 0.05, 0.03), abs=1e-12)


def test_window_before_the_run_ends_falls_back_to_the_whole_run_with_a_note():
    traj = Trajectory(PathSpec.of("line"), REPORT)
    t = np.arange(0.0, 1.0, 1e-3)
    xd, yd, vxd, vyd = _desired(traj, t)
    m = compute(t, xd, yd, xd, yd, vxd, vyd, vxd, vyd, t, t, traj, settling_time=1.0)
    assert m.notes and "before the tracking window" in m.notes[0]
    assert m.window == (0.0, pytest.approx(t[-1])) and m.samples == t.size
    assert m.max_tracking_error_mm == 0.0


def test_a_run_that_ends_before_the_tracking_window_has_no_velocity_ratio_and_no_circle_fit():
    """The set-point starts from rest: a ratio to its speed during the approach would be any
    number (it was 9.7e6 % for a 10 ms run); and 1 s of a circle is no ellipse to fit."""
    from ckc_fmu.analysis.metrics import table

    for kind in ("line", "circle"):
        traj = Trajectory(PathSpec.of(kind), REPORT)
        t = np.arange(0.0, 1.0, 1e-3)
        xd, yd, vxd, vyd = _desired(traj, t)
        m = compute(t, xd + 1 * MM, yd, xd, yd, vxd + 1e-4, vyd, vxd, vyd, 0 * t, 0 * t, traj, settling_time=1.0)
        assert math.isnan(m.velocity_ratio) and "before the tracking window" in m.notes[0]
        assert m.samples == t.size and m.max_tracking_error_mm == pytest.approx(1.0, abs=1e-9)  # the whole run
        assert "n/a (no tracking window)" in table(m)
        if kind == "circle":
            assert m.circle_fit is None and any(n.startswith("no circle fit") for n in m.notes)


def test_peak_forces_of_the_whole_run_and_of_the_tracking_window():
    """A drop transient at t = 20 ms (12 N, -15 N) and tracking forces 2 + sin t, -3 cos t:
    the whole-run peaks are the transient (with its time), the window's the closed-form
    maxima of the smooth forces over [3, t_end] (issue 23: only the transient was reported)."""
    from ckc_fmu.analysis.metrics import table

    traj = Trajectory(PathSpec.of("line"), REPORT)
    t = np.arange(0.0, 7.0, 1e-3)
    xd, yd, vxd, vyd = _desired(traj, t)
    f1, f2 = 2.0 + np.sin(t), -3.0 * np.cos(t)
    k = 20                                                      # t = 0.020 s
    f1[k], f2[k] = 12.0, -15.0
    m = compute(t, xd, yd, xd, yd, vxd, vyd, vxd, vyd, f1, f2, traj, settling_time=1.0)
    assert (m.peak_F1_N, m.peak_F2_N) == (12.0, 15.0)
    assert m.peak_F1_t_s == pytest.approx(0.02, abs=1e-12) and m.peak_F2_t_s == pytest.approx(0.02, abs=1e-12)
    w = (t >= m.window[0] - 1e-12) & (t <= m.window[1] + 1e-12)
    tw = t[w]
    # max of 2 + sin t over [3, t_end] (t_end < 2 pi + pi/2): at the window's end or at 5 pi / 2
    assert m.window_peak_F1_N == pytest.approx(max(2.0 + math.sin(tw[0]), 2.0 + math.sin(tw[-1]),
                                                   3.0 if tw[0] <= 2.5 * math.pi <= tw[-1] else 0.0), abs=1e-6)
    # |3 cos t| peaks at t = pi (3 N) inside [3, t_end]
    assert tw[0] <= math.pi <= tw[-1] and m.window_peak_F2_N == pytest.approx(3.0, abs=1e-5)
    d = m.as_dict()                                             # metrics.json keeps the old keys, adds the new
    assert {"peak_F1_N", "peak_F2_N", "window_peak_F1_N", "window_peak_F2_N", "peak_F1_t_s"} <= set(d)
    text = table(m)
    lines = text.splitlines()
    assert lines[5].split() == ["peak", "forces", "F1", f"{m.window_peak_F1_N:.2f}", "N,", "F2", "3.00", "N", "in",
                                "the", "tracking", "window"]
    assert lines[6].split() == ["F1", "12.00", "N", "at", "t", "=", "0.020", "s,", "F2", "15.00", "N", "at", "t", "=",
                                "0.020", "s", "over", "the", "whole", "run", "(in", "the", "approach)"]
