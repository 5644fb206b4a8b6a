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
    from ckc_fmu.export.build.folder import BUILD_DIR_VARIABLE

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
    # measured at 1.5 s or more each on an idle machine (--durations, 2026-12-17): the
    # robustness tests of issue 20 and the newcomer checks that start runs or servers
    "test_hardware_fmu::test_lockstep_run_completes_under_a_flood_of_garbage_datagrams",
    "test_build_inputs::test_the_glue_the_shim_loader_and_a_core_module_rebuild_the_fmus_made_from_them",
    "test_hardware_fmu::test_line_hardware_completes_under_loss_with_the_shipped_settings",
    "test_newcomer::test_the_first_run_says_which_fmus_it_builds_on_a_terminal_and_later_runs_do_not",
    "test_fmu_status::test_run_without_a_server_reports_the_fmu_message_in_one_line",
    "test_fmucache_integrity::test_a_zip_bomb_is_refused_before_extraction",
    "test_run_integrity::test_with_server_stops_its_server_when_the_run_is_signalled",
    "test_export_ecos::test_the_documented_ecos_command_line",
    "test_run_integrity::test_sigterm_mid_run_keeps_every_recorded_row_as_sigint_does",
    "test_run_integrity::test_a_second_run_into_a_folder_in_use_is_refused_and_the_folder_holds_one_whole_result",
    "test_export_ecos::test_ecos_applies_the_one_named_set_and_runs_like_the_jacobi_master",
    "test_newcomer::test_design_rates_draws_under_results_and_not_with_json_unless_asked",
    "test_sweep_resume::test_huge_numbers_are_one_line_errors",
    "test_animate::test_drawn_frames_agree_with_forward_kinematics_of_the_recorded_lengths",
    "test_sweep_resume::test_a_kill_while_writing_runs_parquet_leaves_a_whole_file",
    "test_newcomer::test_run_takes_the_fmus_of_the_folder_given_and_says_so",
    "test_newcomer::test_a_piped_run_has_no_carriage_returns_and_at_most_ten_progress_lines",
    "test_run_integrity::test_a_signal_while_the_outputs_are_written_leaves_a_whole_result",
    "test_design::test_cli_bad_input_exits_2",
    "test_compare::test_the_table_holds_each_runs_metrics_json",
    "test_hardware_server::test_lost_datagrams_are_recovered_inside_the_watchdog_with_the_default_policy",
    "test_run_integrity::test_ctrl_c_at_a_terminal_stops_the_run_not_its_server_first",
    "test_fmucache_integrity::test_a_whole_entry_never_looks_damaged",
    "test_design::test_cli_gains_and_rates",
    "test_sweep_resume::test_rows_carry_their_experiment_and_a_digest",
    "test_fmi3_master::test_scenario_naming_an_unsupported_fmu_exits_2",
    "test_fmu_build::test_rebuild_is_skipped_when_nothing_changed",
    "test_sweep_resume::test_resume_reruns_exactly_the_deleted_rows",
    "test_newcomer::test_validate_finds_the_fmi3_builds_that_build_wrote",
    "test_run_cli::test_parameter_values_an_fmu_refuses_are_bad_input",
    "test_input_bounds::test_huge_overrides_are_one_line",
    "test_input_bounds::test_design_arguments_are_bounded",
    "test_run_cli::test_results_csv_is_readable_by_fmpy_and_matches_the_reference",
    "test_input_bounds::test_a_name_that_is_not_one_folder_is_refused",
    "test_input_bounds::test_huge_and_non_finite_numbers_in_the_file_are_one_line",
    "test_fmucache_integrity::test_an_entry_without_its_manifest_is_re_extracted",
    "test_fmucache_integrity::test_a_truncated_cached_binary_is_re_extracted",
    "test_export_container::test_container_fmu_in_fmpy_reproduces_the_master",
    "test_fmucache_integrity::test_a_deleted_resources_folder_is_re_extracted",
    "test_fmucache_integrity::test_a_same_size_same_mtime_edit_is_found_too",
    "test_fmucache_integrity::test_a_same_size_edit_of_a_cached_source_is_re_extracted",
    "test_fmucache_integrity::test_an_empty_model_record_is_re_extracted",
    "test_build_inputs::test_values_that_are_not_files_rebuild_every_fmu_of_their_version",
    "test_fmi3_build::test_a_build_after_loading_fmi3_fmus_in_the_process_keeps_its_binaries",
    "test_fmu_build::test_cli_validate_lists_problems_and_exits_nonzero",
    "test_input_bounds::test_design_at_the_bounds_still_answers",
    "test_fmucache_integrity::test_an_extra_module_in_an_entry_is_damage",
    "test_compare::test_bad_input_is_one_line_and_exit_2",
    "test_fmu_build::test_cli_build",
    "test_run_cli::test_main_job_writes_results_metrics_and_plots",
    "test_run_integrity::test_a_full_disk_is_one_line_exit_1_and_the_earlier_result_stays",
    "test_cli_linearize::test_linearize_bad_input_exits_2_without_traceback",
    "test_fmucache_integrity::test_concurrent_runs_repair_a_damaged_entry_once",
    "test_view_refusals::test_a_kept_run_of_an_fmi3_sweep_opens_and_is_refused_once_its_scenario_changed",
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
    from ckc_fmu.export.build.v2 import BUILDER

    return BUILDER.build_all(tmp_path_factory.mktemp("fmus"))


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
    from ckc_fmu.export.build.v3 import BUILDER

    return BUILDER.build_all(tmp_path_factory.mktemp("fmus3"))
