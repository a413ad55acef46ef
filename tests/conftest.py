"""Shared fixtures of the test suite."""

import pathlib

import pytest
from auvdepth.model import load_vehicle


@pytest.fixture(scope="session")
def vehicle():
    """The packaged default vehicle (AUV2000), loaded once."""
    return load_vehicle()


#: The slowest tests (over ~5 s each on the shared 2-core machine; ``pytest --durations=70``), marked ``slow``
#: here in one place (issue 26): ``pytest -m 'not slow'`` is the development subset, ``pytest`` the whole suite.
#: An entry is a test's node id without its parameters; a whole module is its path.
SLOW = (
    "tests/scripts/test_env_agreement.py::test_every_law_at_study_length_within_the_plain_lanes_bounds",
    "tests/control/test_nmpc.py::test_within_three_times_the_bound_on_the_nominal_composite",   # 2 x 300 s nmpc
    "tests/control/test_nmpc.py::test_it_flies_the_robustness_studys_current",     # 3 x 300 s nmpc, environment
    "tests/control/test_nmpc.py::test_it_flies_the_example_current_over_eight_seeds",   # 8 x 300 s nmpc, environment
    "tests/control/test_nmpc_flight.py::test_it_flies_the_bounds_problem_at_every_speed",     # 5 x (300 + 100) s nmpc
    "tests/control/test_nmpc_flight.py::test_it_flies_the_shifter_studys_runs_at_every_speed",   # 6 x 300 s nmpc
    "tests/control/test_nmpc_flight.py::test_it_flies_the_robustness_studys_heaviest_depth_noise",   # 3 x 300 s, env
    "tests/scripts/test_cluster.py",                       # the cluster tests: Dask workers
    "tests/scripts/test_results_regression.py::test_committed_results_json_equals_a_fresh_figures_run",
    "tests/scripts/test_results_regression.py::test_readme_generated_tables_are_the_commands_output",
    "tests/codegen/test_library.py::test_changed_vehicle_or_substeps_rebuilds_only_that_library",
    "tests/codegen/test_library.py::test_regen_command_reports_what_it_built_and_why",
    "tests/codegen/test_library.py::test_truncated_library_is_detected_and_rebuilt",
    "tests/codegen/test_simd.py::test_every_controller_and_substeps_within_the_bound",
    # nmpc's environment lane library: about 4 min of CPU to compile on a clean clone (docs/simd.md)
    "tests/codegen/test_env_lanes.py::test_nmpc_in_the_environment_lanes_is_the_scalar_driver_bit_for_bit",
    "tests/codegen/test_simd.py::test_exact_math_is_bit_identical",
    "tests/control/test_laws.py::test_actuator_limits_respected",
    "tests/control/test_laws.py::test_equal_scaling_cancels_at_equilibrium",
    "tests/control/test_laws.py::test_ndo_tracks_constant_pitch_torque_in_6dof",
    "tests/control/test_laws.py::test_slow_shifter_limit_cycles_with_paper_gains",
    "tests/control/test_lyapunov_rate.py::test_check_gains_cli_rate_law_reports_certified_and_sampled_levels",
    "tests/control/test_region.py::test_vdot_is_proven_outside_the_stated_ball",
    "tests/control/test_region.py::test_without_decay_nothing_is_proven_but_the_rate_part_alone_would_be",
    "tests/control/test_region_heave.py::test_check_gains_certifies_the_step_envelope_with_a_ball",
    "tests/control/test_region_heave.py::test_a_heave_certificate_stopped_early_is_still_sound",
    "tests/model/test_current.py::test_uniform_current_only_shifts_the_earth_frame_drift",
    "tests/scripts/test_cli.py::test_open_loop_demo",
    "tests/scripts/test_cli_environment.py::test_seeded_runs_repeat_differ_and_match_the_interpreted_path",
    "tests/scripts/test_montecarlo.py::test_cli_json_and_files",
    "tests/scripts/test_montecarlo.py::test_long_runs_not_refused_by_the_single_run_memory_cap",
    "tests/scripts/test_montecarlo_records.py::test_real_sigint_exits_130_with_the_finished_runs_written",
    "tests/scripts/test_rate_law.py::test_montecarlo_1000_at_005",
    "tests/scripts/test_reliability.py::test_full_disk_in_figures",
    "tests/scripts/test_reliability.py::test_sigint_stops_a_long_c_run_quickly_and_keeps_the_rows",
    "tests/scripts/test_robustness.py::test_committed_robustness_json_is_what_the_code_gives",
    "tests/scripts/test_slow_shifter_bound.py::test_the_study_on_the_worst_lost_plant_over_a_short_horizon",
    "tests/scripts/test_shifter_study.py::test_figures_are_written",
    "tests/scripts/test_startup.py::test_startup_ratios_meet_the_targets",
    "tests/scripts/test_sweep.py::test_shipped_library_is_built_by_a_worker_without_the_senders_files",
    "tests/scripts/test_tuning.py::test_default_baseline_gains_are_the_grid_optimum",
    "tests/test_examples.py::test_custom_reference",
    "tests/scripts/test_benchmarks.py::test_bench_command_numbers",
    "tests/scripts/test_registered_law.py::test_scalar_batch_and_simd_lanes_run_it",
    "tests/scripts/test_estimator_docs.py",                # reruns the estimator guide's tables (minutes)
    # the slow-shifter search: 17 candidates, each seeds 1-20 and a 1000-run Monte Carlo (about 3 min)
    "tests/scripts/test_slow_shifter_gains.py::test_the_slow_set_is_ranked_first_within_noise_and_meets_the_requirement",
    "tests/optimal/test_bound_record.py::test_resolving_the_cheap_entry_gives_the_record",
    # builds two lane libraries afresh; the same check on the cached library is a fast test beside it
    "tests/reliability/test_cache_identity.py::test_a_swapped_lane_library_is_refused",
    # a figures --quick run (about 40 s idle, 2 min at load 13); its refusal half is a fast test beside it
    "tests/scripts/test_figures.py::test_figures_replace_the_whole_set_and_record_provenance",
    # runs every registered law on the composite at each recorded speed (nmpc's first build is ~2 min)
    "tests/optimal/test_bound_record.py::test_no_registered_law_beats_the_recorded_bound",
    # 32-component seas in lanes, exact and libmvec (about 40 s); the other lane tests stay in the subset
    "tests/codegen/test_env_lanes.py::test_waves_in_lanes_bit_for_bit",
    # the guide's generated dry-run line (the dry run times every law's step, nmpc's too); the README tables'
    # check is slow for the same reason, and tests/scripts/test_sweep.py keeps a fast dry run in the subset
    "tests/test_docs.py::test_the_guides_sweep_dry_run_line_is_current",
)
#: Fixtures whose setup is the fresh figures run: every test that uses them is slow.
SLOW_FIXTURES = ("figures_dir",)


@pytest.hookimpl(tryfirst=True)             # before -m and -k deselect: the stale check sees every test
def pytest_collection_modifyitems(config, items):
    """Mark :data:`SLOW` and the users of :data:`SLOW_FIXTURES` ``slow``; refuse a stale entry of a collected file."""
    seen = set()
    for item in items:
        node = item.nodeid.split("[", 1)[0]
        path = node.split("::", 1)[0]
        hit = next((s for s in SLOW if s in (node, path)), None)
        if hit or any(f in getattr(item, "fixturenames", ()) for f in SLOW_FIXTURES):
            item.add_marker(pytest.mark.slow)
        seen.add(hit)
    collected_files = {item.nodeid.split("::", 1)[0] for item in items}
    # a file named with a test id on the command line is collected in part: its entries cannot be judged
    partial = {pathlib.Path(a.split("::", 1)[0]).resolve() for a in config.args if "::" in a}
    stale = [s for s in SLOW if "::" in s and s.split("::", 1)[0] in collected_files and s not in seen
             and (config.rootpath / s.split("::", 1)[0]).resolve() not in partial]
    if stale:
        raise pytest.UsageError(f"tests/conftest.py SLOW names tests that do not exist: {stale}")
