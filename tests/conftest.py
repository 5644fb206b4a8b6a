import os
import shutil
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def run_cli(*args: str, cwd: Path | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
    """Run ``python -m ckc_fmu ARGS`` as a user would, capturing output."""
    return subprocess.run([sys.executable, "-m", "ckc_fmu", *args], cwd=cwd or ROOT, capture_output=True,
                          text=True, timeout=timeout, env={**os.environ, "PYTHONUNBUFFERED": "1"})


@pytest.fixture
def cli():
    return run_cli


#: the session's default build folder and FMU cache (variable -> folder), see hermetic_dirs
HERMETIC: dict[str, Path] = {}
_SAVED: dict[str, str | None] = {}


def pytest_configure(config):
    """Point the default build folder and the FMU cache at temporary folders before any test
    module is imported (so nothing computed at import sees the user's)."""
    from ckc_fmu.cosim.fmucache import CACHE_VARIABLE
    from ckc_fmu.export.fmubuild import BUILD_DIR_VARIABLE

    base = Path(tempfile.mkdtemp(prefix="ckc_fmu_tests_"))
    for name, sub in ((BUILD_DIR_VARIABLE, "build_dir"), (CACHE_VARIABLE, "fmu_cache")):
        HERMETIC[name] = base / sub
        HERMETIC[name].mkdir()
        _SAVED[name] = os.environ.get(name)
        os.environ[name] = str(HERMETIC[name])


def pytest_unconfigure(config):
    for name, value in _SAVED.items():
        if value is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = value
    if HERMETIC:
        shutil.rmtree(next(iter(HERMETIC.values())).parent, ignore_errors=True)


@pytest.fixture(scope="session", autouse=True)
def hermetic_dirs():
    """The session's default build folder and FMU cache: temporary folders, set in this process's
    environment for the whole session (subprocesses, run_cli's among them, inherit them), so no
    test writes into the repository's fmus/build or the user's ~/.cache/ckc-fmu. A test that
    sets its own (monkeypatch.setenv / delenv) wins for its duration. variable -> folder."""
    with pytest.MonkeyPatch.context() as mp:
        for name, folder in HERMETIC.items():  # again, should anything at import have changed them
            mp.setenv(name, str(folder))
        yield dict(HERMETIC)


# ------------------------------------------------------------------------------------------
# the fast lane: python -m pytest -m "not slow" (under 2 minutes on an idle 2-core machine)

#: fixtures that make a test slow: a fresh virtual environment with packages from PyPI; a
#: sweep on a Dask LocalCluster
SLOW_FIXTURES = {"fresh_python", "mixed_sweep"}
#: modules slow throughout: a wheel built and installed in a fresh venv; the whole report
#: reproduced; FMUs run in a fresh venv; the cross-check layout (a build and a run of its own)
SLOW_MODULES = {"test_wheel", "test_reproduce", "test_fmu_venv", "test_crosscheck"}
#: single slow tests (module::function, every parametrization), measured with --durations:
#: long co-simulations through the command line or in real time, Dask clusters, long
#: references, animations rendered frame by frame, waits for timeouts and signals
SLOW_TESTS = {
    "test_animate::test_the_mechanism_is_drawn_with_the_constants_recorded_with_the_run",
    "test_animate::test_gif_has_the_frames_and_delays_asked_for",
    "test_animate::test_default_output_is_animation_gif_in_the_run_folder",
    "test_animate::test_a_run_stopped_at_the_divergence_guard_animates",
    "test_animate::test_mp4_frames_are_piped_raw_to_ffmpeg",
    "test_animate::test_unwritable_output_and_unknown_suffix_are_refused",
    "test_animate::test_run_animate_writes_the_gif_beside_the_results_even_when_the_guard_stops_the_run",
    "test_compare::test_the_figure_is_written_and_opens",
    "test_compare::test_a_run_stopped_at_the_guard_compares_with_its_metrics_missing",
    "test_compare::test_runs_of_different_paths_are_refused_naming_the_parameters",
    "test_fmi3_master::test_fmi3_runs_load_from_the_shared_extraction_cache",
    "test_run_cli::test_ctrl_c_writes_what_was_recorded_and_exits_130",
    "test_hardware_server::test_twenty_percent_loss_changes_nothing_in_lockstep_and_is_counted",
    "test_hardware_fmu::test_no_server_running_exits_1_naming_the_address",
    "test_dynamics::test_rk4_matches_solve_ivp_over_5_s_with_1_ms_steps",
    "test_reference::test_gain_scheduled_line_matches_the_fmu_master",
    "test_sweep::test_an_existing_cluster_through_scheduler_gives_the_same_rows",
    "test_sweep::test_a_killed_worker_loses_no_finished_row",
    "test_sweep::test_ctrl_c_keeps_every_finished_row",
    "test_sweep::test_an_unreachable_scheduler_is_named_not_a_hang",
    "test_sweep::test_resume_runs_only_what_is_missing",
    "test_hardware_auth::test_wrong_key_through_ckc_fmu_run_exits_1_saying_authentication_failed",
    "test_hardware_auth::test_authenticated_run_of_line_hardware_reproduces_line_bit_for_bit",
    "test_hardware_fmu::test_realtime_run_at_1ms_for_10s_reports_latency",
    "test_hardware_fmu::test_swap_changes_nothing_line_against_the_ideal_emulator_in_lockstep",
    "test_hardware_fmu::test_twenty_percent_loss_completes_identically_with_the_losses_counted",
    "test_hardware_envelope::test_sigterm_zeroes_the_forces_and_flushes_the_stats",
    "test_hardware_envelope::test_a_stop_ends_ckc_fmu_run_with_exit_1_naming_the_limit",
    "test_hardware_emulator::test_lvdt_readings_are_quantized_noisy_sampled_and_seeded",
    "test_hardware_emulator::test_end_stop_is_a_driver_fault",
    "test_fmi3_master::test_fmi3_without_pythonfmu3_exits_2_with_the_install_hint",
    "test_fmi3_master::test_line_study_on_fmi3_builds_is_bit_identical_to_fmi2",
    "test_fmi3_master::test_mixed_versions_fmi3_controller_with_fmi2_plant",
    "test_animate::test_a_hardware_backed_run_animates_with_the_controllers_robot_constants",
    "test_export_libcosim::test_libcosim_runs_the_exported_line_ssp_like_the_jacobi_master",
    "test_export_container::test_cli_export_fmu_runs_the_closed_loop_in_the_c_host",
    "test_plots::test_workers_draw_the_same_figures_as_the_process",
}


def is_slow(item) -> bool:
    """Whether a collected test belongs to the slow lane (also: an explicit @pytest.mark.slow)."""
    module = item.path.stem
    return (bool(SLOW_FIXTURES & set(getattr(item, "fixturenames", ()))) or module in SLOW_MODULES
            or f"{module}::{getattr(item, 'originalname', item.name)}" in SLOW_TESTS)


def pytest_collection_modifyitems(config, items):
    collected = {item.path.stem for item in items}
    names = {f"{item.path.stem}::{getattr(item, 'originalname', item.name)}" for item in items}
    for item in items:
        if is_slow(item):
            item.add_marker(pytest.mark.slow)
    for gone in sorted(t for t in SLOW_TESTS if t.split("::")[0] in collected and t not in names):
        warnings.warn(pytest.PytestWarning(f"conftest.SLOW_TESTS names {gone}, which was not collected "
                                           f"(renamed? it runs in the fast lane now)"))


@pytest.fixture(scope="session")
def fresh_python(tmp_path_factory):
    """A virtual environment with only fmpy and numpy from PyPI (created once per session)."""
    where = tmp_path_factory.mktemp("fresh_venv")
    subprocess.run([sys.executable, "-m", "venv", "--clear", str(where)], check=True, capture_output=True)
    py = where / "bin" / "python"
    r = subprocess.run([str(py), "-m", "pip", "install", "-q", "--disable-pip-version-check", "fmpy", "numpy"],
                       capture_output=True, text=True, timeout=600)
    if r.returncode != 0:
        pytest.skip(f"cannot create a fresh fmpy+numpy environment (pip install failed): {r.stderr[-500:]}")
    return py


@pytest.fixture(scope="session")
def built_fmus(tmp_path_factory):
    """Build every registered FMU once per test session into a temporary folder; name -> .fmu path."""
    from ckc_fmu.export.fmubuild import build_all

    return build_all(tmp_path_factory.mktemp("fmus"))


def free_port() -> int:
    """A UDP port on 127.0.0.1 that was free a moment ago (for robot servers in tests)."""
    import socket

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


@pytest.fixture(scope="session")
def built_fmus3(tmp_path_factory):
    """The FMI 3.0 builds (co-simulation and model exchange) once per session; name -> .fmu path
    (skipped without pythonfmu3, the optional ``fmi3`` extra)."""
    pytest.importorskip("pythonfmu3")
    from ckc_fmu.export.fmi3build import build_all

    return build_all(tmp_path_factory.mktemp("fmus3"))
