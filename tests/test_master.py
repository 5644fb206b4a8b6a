"""The master algorithm: against plain-Python stand-in components (no FMU) with closed-form
answers, and the real FMUs against the monolithic scipy reference (ckc_fmu.analysis.reference)."""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest

from ckc_fmu.cosim import master, scenario

from ckc_fmu.analysis import reference
from ckc_fmu.export.build.versions import resolve_model
from ckc_fmu.core.errors import INVALID_PARAMETER, InputError, RunError, RunFailed
from ckc_fmu.cosim.fmi import LogSink, Slave
from ckc_fmu.cosim.fmi.v2 import Fmu2Slave
from ckc_fmu.cosim.interrupt import RunInterrupted
from ckc_fmu.cosim.master import AlgebraicLoopError, pacing
from ckc_fmu.cosim.scenario import Overrides, VariableInfo

ROOT = Path(__file__).resolve().parents[1]
LINE = ROOT / "scenarios" / "line.toml"


# ---------------------------------------------------------------------------------------------
# stand-in components: an Euler integrator (no feedthrough) and a gain (direct feedthrough)

STANDIN_MODELS = {
    # x' = F (explicit Euler over the step, exact for a held F); output x depends on no input
    "Integrator": {"F": VariableInfo("F", 0, "Real", "input", "continuous", "0.0"),
                   "x": VariableInfo("x", 1, "Real", "output", "continuous", None, ()),
                   "x0": VariableInfo("x0", 2, "Real", "parameter", "fixed", "1.0")},
    # F = -a u, computed when read: direct feedthrough
    "Gain": {"u": VariableInfo("u", 0, "Real", "input", "continuous", "0.0"),
             "F": VariableInfo("F", 1, "Real", "output", "continuous", None, ("u",)),
             "a": VariableInfo("a", 2, "Real", "parameter", "fixed", "1.0")},
}


class StandIn(Slave):
    """A Python component with the Slave interface (what the master calls on an FMU); its
    calls are named like an FMI 2.0 FMU's in the master's messages."""

    calls = Fmu2Slave.calls

    def __init__(self, name, model, events):
        self.name, self.model, self.events = name, model, events
        self.v = {0: 0.0, 1: 0.0, 2: 1.0}
        self.fail_at = None
        self.interrupt_at = None
        self.nan_at = None
        self.get_real = self._get
        self.set_real = self._set
        self.do_step = self._step

    def instantiate(self, log): self.events.append((self.name, "instantiate"))
    def setup_experiment(self, start, stop): self.events.append((self.name, "setup"))
    def set_start(self, vr, type_, value): self.v[vr] = value
    def enter_initialization_mode(self): self.events.append((self.name, "enter"))
    def exit_initialization_mode(self):
        self.events.append((self.name, "exit"))
        if self.model == "Integrator":
            self.v[1] = self.v[2]
    def terminate(self): self.events.append((self.name, "terminate"))
    def free(self): self.events.append((self.name, "free"))

    def _get(self, vr, n, out):
        for i in range(n):
            if self.model == "Gain" and vr[i] == 1:
                out[i] = -self.v[2] * self.v[0]
            else:
                out[i] = self.v[vr[i]]
        return 0

    def _set(self, vr, n, val):
        for i in range(n):
            self.v[vr[i]] = val[i]
        return 0

    def _step(self, t, h, flag):
        if self.interrupt_at is not None and t >= self.interrupt_at:
            raise KeyboardInterrupt
        if self.fail_at is not None and t >= self.fail_at:
            return 3
        if self.model == "Integrator":
            self.v[1] += h * self.v[0]
            if self.nan_at is not None and t >= self.nan_at:
                self.v[1] = math.nan
        return 0


def standin_scenario(connections, components=None, **experiment):
    data = {"experiment": {"start": 0.0, "stop": 0.05, "step": 0.01, **experiment},
            "components": components or {"plant": {"fmu": "Integrator", "parameters": {"x0": 1.0}},
                                         "gain": {"fmu": "Gain", "parameters": {"a": 20.0}}},
            "connections": connections, "metrics": {"path": None} if False else {}}
    data.pop("metrics")
    return scenario.from_dict(data, None, describe=lambda p: scenario.ModelDescription(p.name, "guid", "2.0", STANDIN_MODELS[p.name]),
                              resolve_model=lambda name, where: Path(name))


LOOP = {"plant.F": "gain.F", "gain.u": "plant.x"}


def run_standins(s, **kw):
    events = []
    slaves = [StandIn(c.name, c.model, events) for c in s.components]
    return master.simulate(s, slaves, **kw), slaves, events


def test_gauss_seidel_gives_the_zero_delay_recurrence():
    # F_k = -a x_k, x_{k+1} = x_k + h F_k  ->  x_k = x0 (1 - a h)^k exactly
    s = standin_scenario(LOOP)
    res, _, _ = run_standins(s)
    k = np.arange(6)
    assert res.completed and res.time.tolist() == pytest.approx((0.01 * k).tolist(), abs=0)
    assert res["plant.x"] == pytest.approx(1.0 * (1 - 20.0 * 0.01) ** k, rel=1e-15)
    assert res["gain.F"] == pytest.approx(-20.0 * res["plant.x"], rel=1e-15)


def test_jacobi_gives_the_one_step_delay_recurrence():
    # F_k = -a x_{k-1} (F_0 = -a x_0): x_{k+1} = x_k - a h x_{k-1}
    s = standin_scenario(LOOP, algorithm="jacobi")
    res, _, _ = run_standins(s)
    a, h = 20.0, 0.01
    x = [1.0, 1.0 - a * h]
    for _ in range(4):
        x.append(x[-1] - a * h * x[-2])
    assert res["plant.x"] == pytest.approx(x, rel=1e-15)


def test_make_slave_picks_the_runtime_by_the_recorded_fmi_version():
    """The version the model-description read recorded picks the runtime (the v3 slave is no
    FMI 2 slave); a version without a runtime is bad input naming the component and version."""
    from dataclasses import replace

    from ckc_fmu.cosim.fmi import RUNTIMES, make_slave
    from ckc_fmu.cosim.fmi.v3 import Fmu3Slave

    c = standin_scenario(LOOP).component("plant")
    assert type(make_slave(c)) is Fmu2Slave and type(make_slave(replace(c, fmi_version="3.0"))) is Fmu3Slave
    assert not issubclass(Fmu3Slave, Fmu2Slave) and set(RUNTIMES) == {"2", "3"}
    with pytest.raises(InputError, match=r"^plant \(Integrator\): FMI version 1\.0 is not supported; expected "
                                         r"one of 2\.0, 3\.0$"):
        make_slave(replace(c, fmi_version="1.0"))


def test_fmi_call_sequence_and_cleanup_on_normal_end():
    _, _, events = run_standins(standin_scenario(LOOP))
    for name in ("plant", "gain"):
        seq = [e for n, e in events if n == name]
        assert seq == ["instantiate", "setup", "enter", "exit", "terminate", "free"]


def test_algebraic_loop_is_reported_before_anything_is_instantiated():
    comps = {"g1": {"fmu": "Gain"}, "g2": {"fmu": "Gain"}}
    s = standin_scenario({"g1.u": "g2.F", "g2.u": "g1.F"}, components=comps)
    with pytest.raises(AlgebraicLoopError, match=r"algebraic loop.*g1\.u <- g2\.F.*g2\.u <- g1\.F"):
        master.plan_order(s)
    events = []
    with pytest.raises(AlgebraicLoopError):
        master.simulate(s, [StandIn("g1", "Gain", events), StandIn("g2", "Gain", events)])
    assert events == []


def test_fmu_error_stops_the_run_keeps_the_rows_and_frees_everything():
    s = standin_scenario(LOOP, stop=0.1)
    events = []
    slaves = [StandIn(c.name, c.model, events) for c in s.components]
    slaves[0].fail_at = 0.035  # doStep from t = 0.04 fails
    with pytest.raises(RunFailed, match=r"plant: fmi2DoStep from t = 0.04 s .* returned Error") as info:
        master.simulate(s, slaves)
    assert type(info.value.cause) is RunError and str(info.value) == str(info.value.cause)
    rows = info.value.result.data
    assert rows[:, 0].tolist() == pytest.approx([0.0, 0.01, 0.02, 0.03, 0.04], abs=1e-15)
    assert rows[:, 1].tolist() == pytest.approx([(1 - 0.2) ** k for k in range(5)], rel=1e-15)
    for name in ("plant", "gain"):
        assert [e for n, e in events if n == name][-2:] == ["terminate", "free"]


def test_ctrl_c_terminates_and_frees_every_instance():
    s = standin_scenario(LOOP, stop=0.1)
    events = []
    slaves = [StandIn(c.name, c.model, events) for c in s.components]
    slaves[1].interrupt_at = 0.05
    with pytest.raises(RunInterrupted, match=r"^interrupted \(Ctrl-C\)$") as info:
        master.simulate(s, slaves)
    assert info.value.result.error == "interrupted (Ctrl-C)"
    assert info.value.result.data.shape[0] == 6  # t = 0 .. 0.05 observed before the step from 0.05
    for name in ("plant", "gain"):
        assert [e for n, e in events if n == name][-2:] == ["terminate", "free"]


def test_realtime_pacing_follows_the_wall_clock():
    s = standin_scenario(LOOP, stop=0.3, realtime=True)
    w0 = time.perf_counter()
    res, _, _ = run_standins(s)
    assert time.perf_counter() - w0 >= 0.3 - 0.01
    t = res.timing
    misses = t["deadline_misses"]
    assert t["steps"] == 30 and isinstance(misses, int) and 0 <= misses <= 30
    assert (misses > 0) == (t["max_lateness_s"] > 0)  # a miss is a step that ended late
    # a step that took longer than h started no earlier than its slot: it ended at least that late
    assert t["max_lateness_s"] >= t["step_latency_max_s"] - t["step_s"] - 1e-9
    assert 0 < t["step_latency_p50_s"] <= t["step_latency_p99_s"] <= t["step_latency_max_s"]


class FakeClock:
    """A wall clock [s] that moves only when read (1 us a read), slept on, or pushed."""

    def __init__(self):
        self.now = 1000.0

    def __call__(self):
        self.now += 1e-6
        return self.now

    def sleep(self, d):
        self.now += d


def test_pacing_counts_the_steps_that_end_after_their_deadline(monkeypatch):
    clock = FakeClock()
    monkeypatch.setattr(pacing, "clock", clock)
    monkeypatch.setattr(pacing, "sleep", clock.sleep)
    s = standin_scenario(LOOP, stop=0.3, realtime=True)  # h = 10 ms, 30 steps
    events = []
    slaves = [StandIn(c.name, c.model, events) for c in s.components]
    slow = {5: 0.015, 12: 0.015, 20: 0.025}  # step k -> how long its doStep takes [s]
    plant_step = slaves[0].do_step

    def step(t, h, flag):
        clock.now += slow.get(round(t / h), 0.0)
        return plant_step(t, h, flag)

    slaves[0].do_step = step
    res = master.simulate(s, slaves)
    t = res.timing
    # steps 5, 12 and 20 overrun; step 20 ends 15 ms late, so step 21 starts 15 ms late and,
    # although short, ends 5 ms after its deadline; step 22 starts late but ends in time
    assert t["steps"] == 30 and t["deadline_misses"] == 4
    assert t["max_lateness_s"] == pytest.approx(0.015, abs=1e-4)
    assert t["step_latency_max_s"] == pytest.approx(0.025, abs=1e-4)
    assert t["step_latency_p50_s"] == pytest.approx(0.0, abs=1e-4)
    assert res["plant.x"] == pytest.approx(1.0 * (1 - 20.0 * 0.01) ** np.arange(31), rel=1e-15)


def test_the_first_refused_parameter_ends_the_initialization():
    """An FMU that refuses a parameter value at fmi2ExitInitializationMode: InputError naming it,
    and no FMU after it leaves initialization (it would compute from NaN inputs)."""
    s = standin_scenario(LOOP)
    events = []
    slaves = [StandIn(c.name, c.model, events) for c in s.components]
    log = LogSink(level=5)

    def refuse():
        events.append(("plant", "exit"))
        log("plant", 3, "logStatusError", f"plant: {INVALID_PARAMETER} x0 must be positive")

    slaves[0].exit_initialization_mode = refuse
    with pytest.raises(InputError, match=r"components\.plant\.parameters: invalid parameter: x0 must be positive$"):
        master.simulate(s, slaves, log=log)
    assert [e for n, e in events if n == "plant"] == ["instantiate", "setup", "enter", "exit",
                                                      "terminate", "free"]
    assert [e for n, e in events if n == "gain"] == ["instantiate", "setup", "enter", "terminate", "free"]


def test_non_finite_values_stop_the_run():
    s = standin_scenario(LOOP, stop=0.1)
    events = []
    slaves = [StandIn(c.name, c.model, events) for c in s.components]
    slaves[0].nan_at = 0.03
    with pytest.raises(RunFailed, match=r"diverged at t = 0.04 s: non-finite values in plant.x") as info:
        master.simulate(s, slaves)
    assert isinstance(info.value.cause, master.DivergenceError)
    assert info.value.result.time[-1] == pytest.approx(0.04) and not info.value.result.completed


# ---------------------------------------------------------------------------------------------
# the real FMUs against the monolithic reference

def _dist(a, b):
    return np.hypot(a["plant.x"] - b["plant.x"], a["plant.y"] - b["plant.y"])


@pytest.fixture(scope="module")
def line4():
    """The line scenario to t = 4 s (approach and 2 s of tracking)."""
    s = scenario.load(LINE, Overrides(stop=4.0), resolve_model=resolve_model)
    return s, master.simulate(s), reference.simulate(s)


def test_line_cosimulation_matches_the_monolithic_reference(line4):
    s, co, ref = line4
    assert co.completed and co.data.shape[0] == ref.data.shape[0] == 4001
    assert co.time == pytest.approx(ref.time, abs=1e-12)
    # gripper position within 0.05 mm over the whole run (Gauss-Seidel: no added delay)
    assert _dist(co, ref).max() < 0.05e-3
    assert np.abs(co["controller.F1"] - ref["controller.F1"]).max() < 1e-3


def test_jacobi_is_the_reference_with_one_step_of_delay(line4):
    """Gauss-Seidel and Jacobi both complete; their difference is what one communication step
    of delay explains: Jacobi matches the monolithic reference whose controller sees the
    previous point's inputs (within 0.05 mm), and |GS - Jacobi| equals the delay's effect in
    the reference to within 0.01 mm, and stays below 0.5 mm."""
    s, gs, ref0 = line4
    sj = scenario.with_experiment(s, algorithm="jacobi")
    jac = master.simulate(sj)
    ref1 = reference.simulate(s, delay=True)
    assert jac.completed
    assert _dist(jac, ref1).max() < 0.05e-3
    d_cosim, d_ref = _dist(gs, jac).max(), _dist(ref0, ref1).max()
    assert abs(d_cosim - d_ref) < 0.01e-3
    assert 0 < d_cosim < 0.5e-3


def test_halving_the_communication_step_changes_the_deviation_by_less_than_2_percent():
    from ckc_fmu.analysis.metrics import from_result

    s1 = scenario.load(LINE, Overrides(stop=5.0), resolve_model=resolve_model)
    s2 = scenario.load(LINE, Overrides(stop=5.0, step=5e-4), resolve_model=resolve_model)
    assert s2.component("controller").parameter("sample_period") == 1e-3  # controller period fixed
    m1, m2 = from_result(master.simulate(s1), s1), from_result(master.simulate(s2), s2)
    assert m1.window == m2.window == (3.0, 5.0)
    assert abs(m2.max_path_deviation_mm / m1.max_path_deviation_mm - 1) < 0.02


def test_plant_fmu_error_mid_run_stops_with_the_fmu_message():
    s = scenario.load(LINE, Overrides(stop=3.0, sets=Overrides.parse_sets(
        ["plant.min_depth=0.755", "path.direction=-1"])), resolve_model=resolve_model)
    with pytest.raises(RunError, match=r"plant: fmi2DoStep from t = .* near-singular") as info:
        master.simulate(s, log=LogSink(level=5))
    rows = info.value.result.data
    t_fail = rows[-1, 0]
    assert 1.0 < t_fail < 3.0
    assert rows[:, 0] == pytest.approx(np.arange(rows.shape[0]) * 1e-3, abs=1e-12)  # every step before


def test_fmus_load_without_a_writable_cache_folder(tmp_path, monkeypatch):
    """The extraction cache is an optimisation: a cache folder that cannot be written (here a
    file where the folder should be) falls back to a private extraction, same results."""
    blocked = tmp_path / "not_a_folder"
    blocked.write_text("")
    monkeypatch.setenv("CKC_FMU_CACHE_DIR", str(blocked))
    sc = scenario.load(ROOT / "scenarios" / "line.toml", Overrides(stop=0.05), resolve_model=resolve_model)
    r = master.simulate(sc)
    monkeypatch.delenv("CKC_FMU_CACHE_DIR")
    ref = master.simulate(sc)
    assert r.completed and np.array_equal(r.data, ref.data)


def test_cached_extractions_carry_their_bytecode(tmp_path, monkeypatch):
    """Each cached extraction is byte-compiled once for this interpreter, so a run that may not
    write ``__pycache__`` (PYTHONDONTWRITEBYTECODE, a read-only cache) does not compile the FMU's
    Python at every start; the compiled code names the sources where they are, not the private
    folder it was compiled in."""
    import importlib.util
    import marshal

    monkeypatch.setenv("CKC_FMU_CACHE_DIR", str(tmp_path / "cache"))
    sc = scenario.load(ROOT / "scenarios" / "line.toml", Overrides(stop=0.01), resolve_model=resolve_model)
    first = master.simulate(sc)
    folders = sorted((tmp_path / "cache" / "extract").iterdir())
    assert len(folders) == 3
    for folder in folders:
        sources = sorted((folder / "resources").rglob("*.py"))
        assert len(sources) > 10  # the model, its vendored core and pythonfmu
        for src in sources:
            pyc = Path(importlib.util.cache_from_source(str(src)))
            assert pyc.is_file(), pyc
            code = marshal.loads(pyc.read_bytes()[16:])
            assert code.co_filename == str(src)
    again = master.simulate(sc)
    assert np.array_equal(first.data, again.data)
