"""``ckc-fmu sweep``: sweep files validated before any run, runs on a real Dask LocalCluster
(2 worker processes) and on a real ``dask scheduler`` + ``dask worker``, rows for failing
and diverging runs, bit-identity with ``ckc-fmu run --set``, resume, a killed worker."""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, run_cli

from ckc_fmu.export.build.versions import resolve_model
from ckc_fmu.core.errors import InputError
from ckc_fmu.sweep import spec, table as T

LINE = ROOT / "scenarios" / "line.toml"
FAST = """
scenario = "{scenario}"
name = "{name}"
[experiment]
stop = {stop}
[sweep]
mode = "grid"
[sweep.parameters]
{params}
"""
#: four 0.3 s runs: ok, diverged (T = 20 ms is far beyond the 93.9 Hz limit), two refused (speed < 0)
MIXED = '"path.speed" = [0.017, -1.0]\n"controller.sample_period" = [0.001, 0.02]'


def load(path: Path) -> spec.Sweep:
    return spec.load(path, resolve_model)


def write(tmp: Path, name: str = "s", stop: float = 0.3, params: str = MIXED, scenario: str = str(LINE)) -> Path:
    p = tmp / f"{name}.toml"
    p.write_text(FAST.format(scenario=scenario, name=name, stop=stop, params=params))
    return p


# ------------------------------------------------------------------------------------------
# sweep files: validated before anything runs

BAD = {
    "unknown instance": ('"ctrl.kp1" = [1.0]', 'sweep.parameters."ctrl.kp1"', "unknown instance 'ctrl'"),
    "unknown parameter": ('"controller.kq1" = [1.0]', 'sweep.parameters."controller.kq1"', "no parameter 'kq1'"),
    "output not a parameter": ('"controller.F1" = [1.0]', 'sweep.parameters."controller.F1"', "no parameter 'F1'"),
    "wrong type": ('"controller.kp1" = ["big"]', 'sweep.parameters."controller.kp1"', "expected a finite number"),
    "boolean wrong type": ('"controller.gain_schedule" = [1.0]', "controller.gain_schedule", "true or false"),
    "empty list": ('"controller.kp1" = []', 'sweep.parameters."controller.kp1"', "empty list"),
    "distribution in grid": ('"controller.kp1" = { uniform = [1.0, 2.0] }', 'sweep.parameters."controller.kp1"',
                             "distribution in grid mode"),
    "no reference": ('"kp1" = [1.0]', 'sweep.parameters."kp1"', "not a parameter reference"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_malformed_grid_sweeps_name_the_file_and_key(tmp_path, case):
    params, key, problem = BAD[case]
    f = write(tmp_path, params=params)
    with pytest.raises(InputError) as e:
        load(f)
    msg = str(e.value)
    assert str(f) in msg and key in msg and problem in msg, msg


RANDOM_BAD = {
    "negative std": ('mode = "random"\nsamples = 4', '"controller.kp1" = { normal = [2400.0, -1.0] }',
                     "sweep.parameters.\"controller.kp1\".normal", "negative"),
    "samples < 1": ('mode = "lhs"\nsamples = 0', '"controller.kp1" = { uniform = [1.0, 2.0] }',
                    "sweep.samples", "whole number >= 1"),
    "no samples": ('mode = "random"', '"controller.kp1" = { uniform = [1.0, 2.0] }', "sweep.samples", "missing"),
    "list in random mode": ('mode = "random"\nsamples = 3', '"controller.kp1" = [1.0, 2.0]',
                            'sweep.parameters."controller.kp1"', "list of values in 'random' mode"),
    "uniform bounds": ('mode = "random"\nsamples = 3', '"controller.kp1" = { uniform = [2.0, 1.0] }',
                       'sweep.parameters."controller.kp1".uniform', "not below"),
    "normal on an integer-free boolean": ('mode = "random"\nsamples = 3',
                                          '"controller.gain_schedule" = { normal = [0.0, 1.0] }',
                                          'sweep.parameters."controller.gain_schedule"', "needs a Real parameter"),
    "unknown mode": ('mode = "sobol"', '"controller.kp1" = [1.0]', "sweep.mode", "'sobol'"),
    "seed in grid": ('mode = "grid"\nseed = 3', '"controller.kp1" = [1.0]', "sweep.seed", "grid mode"),
}


@pytest.mark.parametrize("case", sorted(RANDOM_BAD))
def test_malformed_sampled_sweeps_name_the_file_and_key(tmp_path, case):
    head, params, key, problem = RANDOM_BAD[case]
    f = tmp_path / "s.toml"
    f.write_text(f'scenario = "{LINE}"\n[sweep]\n{head}\n[sweep.parameters]\n{params}\n')
    with pytest.raises(InputError) as e:
        load(f)
    msg = str(e.value)
    assert str(f) in msg and key in msg and problem in msg, msg


def test_top_level_problems(tmp_path):
    f = tmp_path / "s.toml"
    for text, key in [('scenario = "nowhere_such"\n[sweep]\n[sweep.parameters]\n"controller.kp1" = [1.0]', "scenario"),
                      (f'scenario = "{LINE}"\nsweeps = 1', "sweeps"),
                      (f'scenario = "{LINE}"\n[experiment]\nstop = -1.0\n[sweep]\n', "experiment.stop"),
                      (f'scenario = "{LINE}"\n', "sweep")]:
        f.write_text(text)
        with pytest.raises(InputError) as e:
            load(f)
        assert f"{f}: {key}" in str(e.value), str(e.value)


def test_cli_bad_sweep_exits_2_with_one_line(tmp_path):
    f = write(tmp_path, params='"controller.kp1" = []')
    r = run_cli("sweep", str(f), "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert 'sweep.parameters."controller.kp1"' in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (tmp_path / "o" / "runs.csv").exists() or len((tmp_path / "o" / "runs.csv").read_text().splitlines()) <= 1


def test_bundled_scenario_by_name_and_grid_order(tmp_path):
    s = load(write(tmp_path, scenario="line", params='"controller.kp1" = [1.0, 2.0]\n"controller.kd1" = [3.0, 4.0, 5.0]'))
    assert s.scenario_file.name == "line.toml"
    assert [dict(r) for r in s.runs][:4] == [{"controller.kp1": 1.0, "controller.kd1": v} for v in (3.0, 4.0, 5.0)] + \
        [{"controller.kp1": 2.0, "controller.kd1": 3.0}]
    assert len(s.runs) == 6 and s.run_overrides(5).sets[-2:] == (("controller", "kp1", 2.0), ("controller", "kd1", 5.0))


def test_latin_hypercube_is_stratified_and_seeded(tmp_path):
    f = tmp_path / "s.toml"
    body = (f'scenario = "{LINE}"\n[sweep]\nmode = "lhs"\nsamples = 50\nseed = 7\n[sweep.parameters]\n'
            '"controller.kp1" = {{ uniform = [1000.0, 2000.0] }}\n"plant.m" = {{ normal = [4.91, 0.0] }}\n'
            '"path.kind" = {{ choice = ["line", "circle"] }}\n')
    f.write_text(body.replace("{{", "{").replace("}}", "}"))
    a, b = load(f), load(f)
    assert a.runs == b.runs
    kp = np.array([dict(r)["controller.kp1"] for r in a.runs])
    strata = np.floor((kp - 1000.0) / 1000.0 * 50).astype(int)
    assert sorted(strata) == list(range(50))          # one sample in each of the 50 strata
    assert {dict(r)["plant.m"] for r in a.runs} == {4.91}
    kinds = [dict(r)["path.kind"] for r in a.runs]
    assert kinds.count("line") == 25 and kinds.count("circle") == 25  # stratified choice: exactly half each
    f.write_text(body.replace("{{", "{").replace("}}", "}").replace("seed = 7", "seed = 8"))
    assert load(f).runs != a.runs


# ------------------------------------------------------------------------------------------
# runs on Dask

def rows_by_run(path: Path) -> dict[int, dict]:
    return {r["run"]: r for r in T.read(path)}


@pytest.fixture(scope="module")
def mixed_sweep(tmp_path_factory):
    """The MIXED sweep through the CLI on a LocalCluster of 2 worker processes, results kept."""
    tmp = tmp_path_factory.mktemp("sweep")
    f = write(tmp, name="mixed")
    r = run_cli("sweep", str(f), "--workers", "2", "--out", str(tmp / "out"), "--keep-results", "--quiet",
                timeout=300)
    return r, tmp / "out", f


def test_failing_and_diverging_runs_are_rows(mixed_sweep):
    r, out, _ = mixed_sweep
    assert r.returncode == 0, r.stderr
    rows = rows_by_run(out / "runs.csv")
    assert sorted(rows) == [0, 1, 2, 3]
    assert rows[0]["status"] == "ok" and 0.0 < rows[0]["max_tracking_error_mm"] < 50.0
    assert rows[1]["status"] == "diverged" and "beyond guard.max_tracking_error_mm" in rows[1]["error"]
    assert rows[1]["steps"] < 300
    for i in (2, 3):
        assert rows[i]["status"] == "failed" and "speed" in rows[i]["error"], rows[i]
    assert {rows[i]["worker"] for i in rows} <= {"0", "1"}
    assert (out / "runs.parquet").is_file() and (out / "sweep_heatmap.png").is_file()


def test_parquet_holds_the_csv_rows(mixed_sweep):
    import pyarrow.parquet as pq

    _, out, _ = mixed_sweep
    t = pq.read_table(out / "runs.parquet").to_pylist()
    csv_rows = rows_by_run(out / "runs.csv")
    assert [row["run"] for row in t] == [0, 1, 2, 3]
    for row in t:
        c = csv_rows[row["run"]]
        assert row["status"] == c["status"] and row["path.speed"] == c["path.speed"]
        assert row["max_path_deviation_mm"] == c["max_path_deviation_mm"] or (
            np.isnan(row["max_path_deviation_mm"]) and np.isnan(c["max_path_deviation_mm"]))


def test_a_sweep_run_is_bit_identical_to_ckc_fmu_run_set(mixed_sweep, tmp_path):
    _, out, _ = mixed_sweep
    r = run_cli("run", str(LINE), "--stop", "0.3", "--set", "path.speed=0.017", "--set",
                "controller.sample_period=0.001", "--out", str(tmp_path), "--no-plots", "--quiet")
    assert r.returncode == 0, r.stderr
    assert (out / "runs" / "00000" / "results.csv").read_bytes() == (tmp_path / "results.csv").read_bytes()


def test_reused_instances_give_the_same_bits_as_fresh_ones(tmp_path):
    """worker.run_one in one process: run B after run A (instances reset, not re-created)
    equals run B on fresh instances, to the last bit of every recorded double."""
    from ckc_fmu.cosim.master import simulate
    from ckc_fmu.sweep import execute, worker

    s = load(write(tmp_path, params=MIXED))
    prep = execute.prepare(s, [0, 1], resolve_model)
    blobs = {d: p.read_bytes() for d, p in prep.files.items()}
    try:
        worker.run_one(1, prep.scenarios[1], blobs, prep.digests, True)        # A: diverges
        row, (cols, data) = worker.run_one(0, prep.scenarios[0], blobs, prep.digests, True)  # B, reused
        assert row["status"] == "ok" and all(sl.runs == 2 for sl in worker._POOL.values())
    finally:
        worker.shutdown()
    fresh = simulate(prep.scenarios[0], realtime=False)
    assert cols == fresh.columns and np.array_equal(data, fresh.data)


def test_an_fmi3_sweep_is_bit_identical_to_run_fmi3(tmp_path):
    """--fmi 3 sweeps the FMI 3.0 builds: on one worker process the second run resets the
    pooled FMI 3 instances (fmi3Reset); each run's results.csv is the bytes of 'ckc-fmu run
    --fmi 3 --set' with its values, and its row says FMI 3.0."""
    pytest.importorskip("pythonfmu3")
    f = write(tmp_path, name="fmi3", stop=0.1, params='"controller.kp1" = [2300.0, 2500.0]')
    r = run_cli("sweep", str(f), "--fmi", "3", "--workers", "1", "--out", str(tmp_path / "out"), "--keep-results",
                "--no-plots", "--quiet", timeout=300)
    assert r.returncode == 0, r.stderr
    rows = rows_by_run(tmp_path / "out" / "runs.csv")
    assert [rows[i]["status"] for i in (0, 1)] == ["ok", "ok"] and {rows[i]["fmi"] for i in rows} == {"3.0"}
    assert rows[0]["worker"] == rows[1]["worker"]  # one process: run 1 ran on the reset instances
    for run, kp1 in ((0, 2300.0), (1, 2500.0)):
        out = tmp_path / f"run{run}"
        r = run_cli("run", str(LINE), "--fmi", "3", "--stop", "0.1", "--set", f"controller.kp1={kp1!r}",
                    "--out", str(out), "--no-plots", "--quiet")
        assert r.returncode == 0, r.stderr
        kept = (tmp_path / "out" / "runs" / f"{run:05d}" / "results.csv").read_bytes()
        assert kept == (out / "results.csv").read_bytes(), run


def test_reused_fmi3_instances_give_the_same_bits_as_fresh_ones(tmp_path):
    """As for FMI 2.0: an FMI 3.0 run B after run A on pooled instances (fmi3Reset, not a new
    instance) equals run B on fresh instances, to the last bit."""
    import functools

    pytest.importorskip("pythonfmu3")
    from ckc_fmu.cosim.fmi.v3 import Fmu3Slave
    from ckc_fmu.cosim.master import simulate
    from ckc_fmu.sweep import execute, worker

    resolve3 = functools.partial(resolve_model, fmi=3)
    s = spec.load(write(tmp_path, params=MIXED), resolve3)
    prep = execute.prepare(s, [0, 1], resolve3)
    blobs = {d: p.read_bytes() for d, p in prep.files.items()}
    try:
        worker.run_one(1, prep.scenarios[1], blobs, prep.digests, True)        # A: diverges
        row, (cols, data) = worker.run_one(0, prep.scenarios[0], blobs, prep.digests, True)  # B, reused
        pooled = list(worker._POOL.values())
        assert row["status"] == "ok" and len(pooled) == 3
        assert all(sl.runs == 2 and type(sl.slave) is Fmu3Slave for sl in pooled)
    finally:
        worker.shutdown()
    fresh = simulate(prep.scenarios[0], realtime=False)
    assert cols == fresh.columns and np.array_equal(data, fresh.data)


def test_resume_runs_only_what_is_missing(mixed_sweep, tmp_path):
    _, out, f = mixed_sweep
    shutil.copy(out / "runs.csv", tmp_path / "runs.csv")
    shutil.copy(out / "sweep.json", tmp_path / "sweep.json")
    lines = (tmp_path / "runs.csv").read_text().splitlines(keepends=True)
    (tmp_path / "runs.csv").write_text("".join(lines[:3]))  # header + two finished rows, as after a Ctrl-C
    kept = rows_by_run(tmp_path / "runs.csv")
    r = run_cli("sweep", str(f), "--workers", "1", "--out", str(tmp_path), "--resume", "--no-plots", timeout=300)
    assert r.returncode == 0, r.stderr
    assert "2 to run" in r.stdout, r.stdout
    rows, full = rows_by_run(tmp_path / "runs.csv"), rows_by_run(out / "runs.csv")
    assert sorted(rows) == [0, 1, 2, 3]
    assert (tmp_path / "runs.csv").read_text().splitlines(keepends=True)[:3] == lines[:3]  # kept rows untouched
    assert len(kept) == 2 and set(kept) <= set(rows)
    for k in rows:
        assert rows[k]["status"] == full[k]["status"]
        a, b = rows[k]["max_path_deviation_mm"], full[k]["max_path_deviation_mm"]
        assert a == b or (np.isnan(a) and np.isnan(b))
    # a table of another sweep is refused, naming the file
    (tmp_path / "runs.csv").write_text("run,x\n0,1\n")
    r = run_cli("sweep", str(f), "--out", str(tmp_path), "--resume")
    assert r.returncode == 2 and "runs.csv" in r.stderr and "Traceback" not in r.stderr


def test_ctrl_c_keeps_every_finished_row(tmp_path):
    # many more runs than can finish between seeing two rows and the signal, however the
    # machine schedules the worker and the master (12 runs of 1 s once all finished first)
    n = 400
    f = write(tmp_path, name="long", stop=1.0, params='"controller.kp1" = [' + ", ".join(
        str(2000.0 + 0.5 * i) for i in range(n)) + "]")
    # SIGINT as a terminal's foreground process has it: a test suite started in the background of a
    # shell (a CI runner, 'pytest &') inherits it ignored, and Python keeps an inherited SIG_IGN
    proc = subprocess.Popen([sys.executable, "-m", "ckc_fmu", "sweep", str(f), "--workers", "1", "--out",
                             str(tmp_path / "o"), "--quiet", "--no-plots"], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    csv = tmp_path / "o" / "runs.csv"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and (not csv.exists() or len(csv.read_text().splitlines()) < 3):
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    rows = rows_by_run(csv)
    assert 2 <= len(rows) < n and all(r["status"] == "ok" for r in rows.values())
    assert (tmp_path / "o" / "runs.parquet").is_file()
    assert (f"ckc-fmu sweep: interrupted: kept {len(rows)} of {n} runs in {csv}; the same command with --resume "
            "runs the rest") in err, err
    assert err.count("interrupted") == 1, err  # said once, with what was kept


def test_a_killed_worker_loses_no_finished_row(tmp_path):
    """A worker process killed mid-sweep: Dask reruns its task elsewhere, no row is lost or doubled."""
    from ckc_fmu.sweep import execute
    from ckc_fmu.sweep.table import RunTable

    s = load(write(tmp_path, name="kill", stop=0.5, params='"controller.kp1" = [' + ", ".join(
        str(2000.0 + 10 * i) for i in range(10)) + "]"))
    prep = execute.prepare(s, list(range(10)), resolve_model)
    tab = RunTable(tmp_path, s, resume=False)
    client, cluster = execute.connect(None, 2)
    try:
        pids = client.run(os.getpid)
        t = threading.Thread(target=execute.execute, args=(s, prep, tab, client, None, lambda *a: None))
        t.start()
        deadline = time.monotonic() + 120
        while len(tab.rows) < 2 and time.monotonic() < deadline:
            time.sleep(0.02)
        victim = sorted(pids.values())[0]
        os.kill(victim, signal.SIGKILL)
        t.join(timeout=240)
        assert not t.is_alive()
    finally:
        client.close()
        cluster.close()
    rows = rows_by_run(tmp_path / "runs.csv")
    assert sorted(rows) == list(range(10)) and all(r["status"] == "ok" for r in rows.values())
    assert len((tmp_path / "runs.csv").read_text().splitlines()) == 11   # no run recorded twice


def _free_tcp_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_an_existing_cluster_through_scheduler_gives_the_same_rows(mixed_sweep, tmp_path):
    _, out, f = mixed_sweep
    port = _free_tcp_port()
    bindir = Path(sys.executable).parent
    dask = [str(bindir / "dask")] if (bindir / "dask").exists() else [sys.executable, "-m", "distributed.cli.dask_spec"]
    sched = subprocess.Popen(dask + ["scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    work = subprocess.Popen(dask + ["worker", f"tcp://127.0.0.1:{port}", "--nworkers", "2", "--nthreads", "1",
                                    "--no-dashboard", "--host", "127.0.0.1"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        r = run_cli("sweep", str(f), "--scheduler", f"tcp://127.0.0.1:{port}", "--out", str(tmp_path), "--quiet",
                    "--no-plots", timeout=300)
    finally:
        for p in (work, sched):
            p.terminate()
        for p in (work, sched):
            p.wait(timeout=30)
    assert r.returncode == 0, r.stderr
    a, b = rows_by_run(tmp_path / "runs.csv"), rows_by_run(out / "runs.csv")
    assert sorted(a) == sorted(b)
    for k in a:
        for col in ("status", "steps") + T.TAIL[2:-2]:
            assert a[k][col] == b[k][col] or (isinstance(a[k][col], float) and np.isnan(a[k][col])
                                              and np.isnan(b[k][col])), (k, col)


def test_an_unreachable_scheduler_is_named_not_a_hang(tmp_path):
    f = write(tmp_path, params='"controller.kp1" = [2400.0]')
    port = _free_tcp_port()
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "ckc_fmu", "sweep", str(f), "--scheduler", f"tcp://127.0.0.1:{port}",
                        "--out", str(tmp_path / "o")], cwd=ROOT, capture_output=True, text=True, timeout=120,
                       env={**os.environ, "CKC_FMU_DASK_TIMEOUT": "2"})
    assert r.returncode == 1 and f"tcp://127.0.0.1:{port}" in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert time.monotonic() - t0 < 60
    r = run_cli("sweep", str(f), "--scheduler", "localhost", "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "--scheduler 'localhost'" in r.stderr


# ------------------------------------------------------------------------------------------
# plots: axes with the parameters' units, outlined histogram bars

def _figures_drawn(monkeypatch) -> list:
    """The matplotlib figures plot_sweep saves (captured at savefig)."""
    from matplotlib.figure import Figure

    seen, save = [], Figure.savefig
    monkeypatch.setattr(Figure, "savefig", lambda self, *a, **k: (seen.append(self), save(self, *a, **k))[1])
    return seen


def test_the_heat_map_and_scatter_axes_carry_the_parameters_units(tmp_path, monkeypatch):
    from ckc_fmu.core import interfaces
    from ckc_fmu.sweep.plots import plot_sweep, units_of

    fmus = {"controller": resolve_model("CartesianPD", "test"), "plant": resolve_model("CkcPlant", "test")}
    units = units_of(["controller.kp1", "controller.sample_period", "plant.m1", "controller.gain_schedule"], fmus)
    table = interfaces.get("CartesianPD")
    assert units == {"controller.kp1": table["kp1"].unit, "controller.sample_period": table["sample_period"].unit,
                     "plant.m1": interfaces.get("CkcPlant")["m1"].unit, "controller.gain_schedule": ""}
    assert units["controller.kp1"] == "N/m" and units["controller.sample_period"] == "s"   # the report's units
    sweep = load(write(tmp_path, params='"controller.kp1" = [1200.0, 2400.0]\n"controller.sample_period" = '
                                        '[0.001, 0.02]'))
    rows = [{"run": i, "status": "ok" if i < 3 else "diverged", "controller.kp1": kp, "controller.sample_period": T,
             "max_path_deviation_mm": 1.0 + i if i < 3 else float("nan"), "velocity_ratio": 0.99}
            for i, (kp, T) in enumerate([(1200.0, 0.001), (1200.0, 0.02), (2400.0, 0.001), (2400.0, 0.02)])]
    seen = _figures_drawn(monkeypatch)
    assert [p.name for p in plot_sweep(sweep, rows, tmp_path, units)] == ["sweep_heatmap.png"]
    ax = seen[0].axes[0]
    assert ax.get_xlabel() == "controller.sample_period [s]" and ax.get_ylabel() == "controller.kp1 [N/m]"
    assert [t.get_text() for t in ax.texts].count("div.") == 1


def test_histograms_have_outlined_bars_and_units(tmp_path, monkeypatch):
    from matplotlib.colors import to_rgba

    from ckc_fmu.sweep.plots import plot_sweep

    p = tmp_path / "r.toml"
    p.write_text(f'scenario = "{LINE}"\nname = "r"\n[experiment]\nstop = 0.3\n[sweep]\nmode = "random"\nsamples = 20\n'
                 '[sweep.parameters]\n"plant.m1" = { uniform = [0.5, 0.7] }\n')
    sweep = load(p)
    rng = np.random.default_rng(3)
    rows = [{"run": i, "status": "ok", "plant.m1": float(m), "max_path_deviation_mm": float(2 * m),
             "rms_path_deviation_mm": float(1.5 * m), "velocity_ratio": float(0.98 + 0.01 * m)}
            for i, m in enumerate(rng.uniform(0.5, 0.7, 20))]
    seen = _figures_drawn(monkeypatch)
    written = plot_sweep(sweep, rows, tmp_path, {"plant.m1": "kg"})
    assert [w.name for w in written] == ["sweep_scatter.png", "sweep_histograms.png"]
    assert seen[0].axes[0].get_xlabel() == "plant.m1 [kg]"
    hist = seen[1].axes
    assert [a.get_xlabel() for a in hist] == ["max path deviation [mm]", "rms path deviation [mm]",
                                              "velocity ratio [1] (actual / desired speed)"]
    for a in hist:
        bars = a.patches
        assert bars and sum(b.get_height() for b in bars) == 20
        assert all(b.get_linewidth() > 0 and b.get_edgecolor() != to_rgba("C0") for b in bars)
