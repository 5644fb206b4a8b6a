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
from ckc_fmu.export.fmubuild import resolve_model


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
