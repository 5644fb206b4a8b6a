"""The run's figures: the same PNG bytes whether the plot workers or this process draw them."""
from __future__ import annotations

import multiprocessing
import sys

import pytest

from conftest import ROOT

from ckc_fmu.analysis import plots
from ckc_fmu.analysis.metrics import from_result
from ckc_fmu.cosim.master import simulate
from ckc_fmu.cosim.scenario import Overrides, load
from ckc_fmu.export.build.versions import resolve_model


@pytest.mark.skipif("fork" not in multiprocessing.get_all_start_methods() or not sys.platform.startswith("linux"),
                    reason="the plot workers are forked")
def test_workers_draw_the_same_figures_as_the_process(tmp_path):
    s = load(ROOT / "scenarios" / "line.toml", Overrides(stop=3.5), resolve_model=resolve_model)
    r = simulate(s)
    m = from_result(r, s)
    (tmp_path / "serial").mkdir()
    (tmp_path / "workers").mkdir()
    serial = plots.plot_all(r, s, tmp_path / "serial", m)
    renderer = plots.Renderer(multiprocessing.get_context("fork").Pool(2, initializer=plots._warm_up))
    try:
        parallel = plots.plot_all(r, s, tmp_path / "workers", m, renderer=renderer)
    finally:
        renderer.close()
    assert [p.name for p in serial] == [p.name for p in parallel] == list(plots.FIGURES)
    for a, b in zip(serial, parallel):
        assert a.read_bytes() == b.read_bytes() and a.stat().st_size > 10_000, a.name
    assert renderer.pool is None  # closed


def test_the_velocity_scale_is_the_tracking_one_and_the_clipped_transient_is_marked():
    """The report's line: the drop at t = 0 reaches about -100 mm/s in vy, the tracking
    signal is 12 mm/s; the panel's scale is set by the latter, the clipped peak is named."""
    import numpy as np

    s = load(ROOT / "scenarios" / "line.toml", Overrides(stop=4.0), resolve_model=resolve_model)
    r = simulate(s)
    m = from_result(r, s)
    plt = plots._plt()
    run = plots._Run(r, s, m, "line")
    fig = plots._velocity(plt, run)
    try:
        for ax, act, des in zip(fig.axes, run.velocity, (run.path["vx_d"], run.path["vy_d"])):
            act, des = act * 1e3, des * 1e3
            lo, hi = ax.get_ylim()
            later = run.t >= m.window[0]
            assert lo <= min(des.min(), act[later].min()) and max(des.max(), act[later].max()) <= hi
            assert hi - lo < 1.6 * (des.max() - des.min()) + 2.0   # the tracking signal fills the panel
            assert act.min() < lo or act.max() > hi                 # the transient is clipped ...
            note = next(t.get_text() for t in ax.texts if "clipped" in t.get_text())
            i = int(np.argmin(act)) if act.min() < lo else int(np.argmax(act))
            assert f"{act[i]:+.0f} mm/s at t = {run.t[i]:.2f} s" in note   # ... and named, with a marker
            marks = [ln for ln in ax.get_lines() if ln.get_marker() in ("^", "v")]
            assert any(abs(ln.get_xdata()[0] - run.t[i]) < 1e-12 for ln in marks)
        vy = run.velocity[1] * 1e3
        assert vy.min() < -80.0                                     # the report's drop, as the issue measured
    finally:
        plt.close(fig)
