"""The environment driver in SIMD lanes (codegen/env_lanes.c) against the scalar environment driver, run by run."""

import dataclasses
import pathlib

import numpy as np
import pytest
from auvdepth.codegen import simd
from auvdepth.codegen.env_lanes import LANE_PREFIXES, env_lane_library, env_lanes_for
from auvdepth.codegen.env_library import SENV, compiled_env, env_library_name, env_preamble
from auvdepth.codegen.noise import normal, stream_key
from auvdepth.control.gains import CONTROLLERS
from auvdepth.control.reference import composite
from auvdepth.scripts.simulation.batch import run_batch
from auvdepth.scripts.simulation.env_inputs import env_step_inputs
from auvdepth.scripts.simulation.environment import load_environment
from auvdepth.scripts.simulation.settings import SimSettings
from auvdepth.scripts.studies.robustness import sweep
from auvdepth.scripts.studies.robustness.montecarlo import MonteCarloSpec, run_montecarlo
from auvdepth.scripts.studies.robustness.sweep_spec import load_sweep
from auvdepth.scripts.studies.speed.bench import targets_met
from auvdepth.scripts.studies.speed.bench_env import ENV_LANE_KEYS, measure_env_lanes

pytestmark = [pytest.mark.compiles,
              pytest.mark.skipif(not simd.simd_supported(), reason="CPU without AVX2/FMA")]

#: The plain lanes' documented bounds (docs/simd.md): states relative to max(|x|, 1), metrics relative.
STATE_REL_BOUND = 1e-11
METRIC_REL_BOUND = 1e-9
ESTIMATOR = "complementary"
N_RUNS = 13                 # not a multiple of the lane count: lanes refill and go idle
ISAS = ("avx2", "avx512") if simd.lane_isa() == "avx512" else (simd.lane_isa(),)


def _env(**sections):
    env = load_environment("realistic")
    for section, values in sections.items():
        env = env.replace(section, **values)
    return env


#: Environments whose lanes sample at different instants: other sensor rates and delays, another
#: control period (n_ctrl per lane), DVL dropouts from none to most pings, a stuck shifter.
ENVIRONMENTS = (_env(),
                _env(imu={"rate_hz": 50.0, "delay_s": 0.02}, depth_sensor={"rate_hz": 20.0},
                     dvl={"rate_hz": 2.0, "dropout": 0.4}),
                _env(control={"period_s": 0.02, "compute_delay": False}, dvl={"dropout": 0.0}),
                _env(imu={"rate_hz": 25.0}, dvl={"dropout": 0.9}, shifter={"stuck_at_s": 12.0}))


def _mixed_runs():
    """Runs over the environments, seeds and options that complete, and runs that fail at different steps."""
    runs = []
    for i in range(N_RUNS):
        s = SimSettings(t_final=30.0, environment=ENVIRONMENTS[i % len(ENVIRONMENTS)], estimator=ESTIMATOR,
                        seed=1 + i % 3, run_index=i, fq_scale=1.0 + 0.02 * i)
        if i % 4 == 0:
            s = dataclasses.replace(s, envelope=(0.5, 100.0), heading_deg=10.0 * i)   # supervisor, autopilot
        if i % 5 == 1:
            s = dataclasses.replace(s, depth_max=3.0 + 0.4 * i)                      # fails: depth limit
        elif i % 5 == 3:
            s = dataclasses.replace(s, pitch_limit_deg=4.0 + 0.5 * i)                # fails: pitch limit
        runs.append(s)
    return runs


def _batch(vehicle, lanes=None, isa=None, decimate=3):
    runs = _mixed_runs()
    inputs = [env_step_inputs(vehicle, composite(), s) for s in runs]
    env = compiled_env(vehicle, runs[0].controller, runs[0].substeps, ESTIMATOR)
    return env.batch(inputs, runs[0].n_steps, decimate, n_threads=2, stats_from=2.0, lanes=lanes, isa=isa)


@pytest.fixture(scope="module")
def scalar(vehicle):
    return _batch(vehicle)


def _same_outcomes(a, b):
    np.testing.assert_array_equal(a.fail_code, b.fail_code)
    np.testing.assert_array_equal(a.fail_time, b.fail_time)
    for name in ("n_written", "n_done", "n_stat"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_the_mixed_batch_fails_completes_and_samples_at_different_instants(vehicle, scalar):
    codes = set(scalar.fail_code.tolist())
    assert 0 in codes and len(codes - {0}) >= 2, codes                       # completions and two kinds of failure
    assert len(set(scalar.fail_time[scalar.fail_code != 0].tolist())) >= 3   # failures at different steps
    senv = [SENV.view(env_step_inputs(vehicle, composite(), s)["senv"]) for s in _mixed_runs()[:4]]
    assert len({float(v.n_ctrl) for v in senv}) == 2
    assert len({tuple(v.n_sample) for v in senv}) == 3 and len({float(v.dropout) for v in senv}) == 4


def test_vector_normals_are_the_scalar_generator_bit_for_bit(vehicle):
    lib = env_lane_library(vehicle, "backstepping-ndo", 1, ESTIMATOR)
    scalar = compiled_env(vehicle, "backstepping-ndo", 1, ESTIMATOR)
    rng = np.random.default_rng(4)
    n = 3001                                                 # not a multiple of a vector
    runs, streams = rng.integers(0, 50, n), rng.integers(0, 14, n)
    counters = np.concatenate([np.arange(1000), rng.integers(0, 2 ** 40, n - 1000)]).astype(np.uint64)
    keys = np.array([stream_key(7, int(r), int(c)) for r, c in zip(runs, streams, strict=True)], dtype=np.uint64)
    expected = np.array([scalar.normal(7, int(r), int(c), int(k))
                         for r, c, k in zip(runs, streams, counters, strict=True)])
    assert np.array_equal(expected[:50], [normal(int(k), int(c)) for k, c in zip(keys[:50], counters[:50],
                                                                                   strict=True)])
    for isa in (*ISAS, "baseline"):
        assert np.array_equal(lib.normals(keys, counters, isa), expected), isa


def test_many_vector_normals_are_the_scalar_generator_bit_for_bit(vehicle):
    """200,000 numbers on the best ISA: with AVX-512 each deviate's two divisions are FMA sequences
    (noise_lanes.h auv_div_pd), which must round as the divider does for every input they see."""
    lib = env_lane_library(vehicle, "backstepping-ndo", 1, ESTIMATOR)
    scalar = compiled_env(vehicle, "backstepping-ndo", 1, ESTIMATOR)
    per_key, streams = 4000, [(run, stream) for run in range(5) for stream in range(10)]
    keys = np.repeat(np.array([stream_key(11, r, c) for r, c in streams], dtype=np.uint64), per_key)
    counters = np.tile(np.arange(per_key, dtype=np.uint64) * np.uint64(7919), len(streams))
    expected = np.array([scalar.normal(11, r, c, int(k)) for r, c in streams
                         for k in counters[:per_key]])
    got = lib.normals(keys, counters)
    assert np.count_nonzero(got != expected) == 0
    assert abs(float(np.mean(expected))) < 0.01 and abs(float(np.std(expected)) - 1.0) < 0.01   # a real sample


@pytest.mark.parametrize("isa", ISAS)
def test_the_lanes_are_the_scalar_driver_bit_for_bit(vehicle, scalar, isa):
    """Both drivers call codegen/auv_math.h's transcendentals: the same bits on either vector width."""
    out = _batch(vehicle, env_lane_library(vehicle, "backstepping-ndo", 1, ESTIMATOR), isa)
    assert out.simd and not scalar.simd
    _same_outcomes(out, scalar)
    for name in ("x", "y", "x_final", "absmax", "rms"):
        assert np.array_equal(getattr(out, name), getattr(scalar, name), equal_nan=True), name


def test_libmvec_lanes_within_the_plain_lanes_bounds(vehicle, scalar):
    """libmvec's functions round otherwise (math="libmvec", kept to measure them): within the bounds."""
    lanes = _batch(vehicle, env_lane_library(vehicle, "backstepping-ndo", 1, ESTIMATOR, math="libmvec"))
    _same_outcomes(lanes, scalar)
    assert not np.array_equal(lanes.x, scalar.x, equal_nan=True)
    assert np.array_equal(np.isnan(lanes.x), np.isnan(scalar.x))
    assert np.nanmax(np.abs(lanes.x - scalar.x) / np.maximum(np.abs(scalar.x), 1.0)) < STATE_REL_BOUND
    assert np.max(np.abs(lanes.x_final - scalar.x_final) / np.maximum(np.abs(scalar.x_final), 1.0)) < STATE_REL_BOUND
    for name in ("absmax", "rms"):
        a, b = getattr(scalar, name), getattr(lanes, name)
        assert np.array_equal(np.isnan(a), np.isnan(b))
        assert np.nanmax(np.abs(a - b) / np.maximum(np.abs(a), 1e-6)) < METRIC_REL_BOUND, name


def test_every_study_takes_the_lanes_by_default_and_the_scalar_driver_when_asked(vehicle, scalar):
    runs = _mixed_runs()[:5]
    kw = dict(decimate=3, stats_from=2.0)
    default = run_batch(vehicle, composite(), runs, **kw)                    # every study's environment path
    asked = run_batch(vehicle, composite(), runs, env_simd=False, **kw)      # the scalar driver's bits
    forced = run_batch(vehicle, composite(), runs, simd=False, env_simd=None, **kw)      # montecarlo --no-simd
    assert default.simd and not asked.simd and not forced.simd
    assert np.array_equal(asked.x, scalar.x[:5], equal_nan=True)            # the scalar driver, unchanged
    assert np.array_equal(forced.x, scalar.x[:5], equal_nan=True)
    _same_outcomes(default, asked)
    assert np.array_equal(default.x, asked.x, equal_nan=True)                # the lanes: the same bits
    spec = MonteCarloSpec(n=3, seed=1)
    s = SimSettings(t_final=65.0, environment=ENVIRONMENTS[0], estimator=ESTIMATOR)      # past the 60 s transient
    mc_lanes, mc_scalar = run_montecarlo(vehicle, composite(), s, spec), run_montecarlo(vehicle, composite(), s, spec,
                                                                                        simd=False)
    assert np.array_equal(mc_lanes["rms_error"], mc_scalar["rms_error"])
    packaged = load_sweep(pathlib.Path(sweep.__file__).parent / "sweeps" / "shifter_vs_model_error.toml")
    assert sweep.sweep_job(vehicle, packaged).batch_options == {"env_simd": None}


def test_no_lanes_when_asked_or_without_avx2(vehicle, monkeypatch):
    assert env_lanes_for(vehicle, "backstepping-ndo", 1, ESTIMATOR, simd=False) is None
    monkeypatch.setattr("auvdepth.codegen.library.simd_supported", lambda: False)
    assert env_lanes_for(vehicle, "backstepping-ndo", 1, ESTIMATOR) is None
    lib = env_lanes_for(vehicle, "backstepping-ndo", 1, ESTIMATOR, simd=True)
    assert lib.lanes == simd.DEFAULT_LANES
    assert lib.build_result.folder.name.startswith(env_library_name("backstepping-ndo", ESTIMATOR) + "_lanes")


def test_bench_reports_the_environment_lanes_as_ratios(vehicle):
    r = measure_env_lanes(vehicle, composite(), SimSettings(t_final=20.0), runs=5, seed=2)
    assert set(r) == set(ENV_LANE_KEYS)
    assert r["env_lanes_runs"] == 5 and r["env_lanes_estimator"] == ESTIMATOR
    assert r["env_simd_speedup"] == pytest.approx(r["env_scalar_ns_per_run_step"] / r["env_simd_ns_per_run_step"])
    assert r["env_simd_vs_plain_simd"] == pytest.approx(r["env_simd_ns_per_run_step"] / r["plain_simd_ns_per_run_step"])
    assert r["env_simd_speedup"] > 0 and r["env_simd_vs_plain_simd"] > 0      # ratios only: the machine is shared
    assert r["env_simd_same_failures"] and r["env_simd_max_rel_metric_diff"] < METRIC_REL_BOUND
    met = targets_met({"whole_run_speedup": 1.0, "whole_run_step_us": 1.0, "scenario_ms": 1.0, "batch_wall_s": 1.0,
                       "batch_runs": 1, "batch_threads": 2, **r})
    assert met["env_simd_speedup"]["target"] == ">= 3x" and met["env_simd_vs_plain_simd"]["target"] == "<= 1.5x"
    assert met["env_simd_speedup"]["met"] == (r["env_simd_speedup"] >= 3.0)


def test_waves_in_lanes_bit_for_bit(vehicle):
    env = load_environment("realistic-waves")
    base = SimSettings(t_final=15.0, environment=env, estimator=ESTIMATOR, seed=5)
    runs = [dataclasses.replace(base, run_index=i, **({} if i % 3 else {"depth_max": 4.0 + i})) for i in range(9)]
    inputs = [env_step_inputs(vehicle, composite(), s) for s in runs]
    n_waves = int(SENV.view(inputs[0]["senv"]).waves)
    assert n_waves > 0
    scalar_env = compiled_env(vehicle, "backstepping-ndo", 1, ESTIMATOR, n_waves)
    scalar = scalar_env.batch(inputs, runs[0].n_steps, 4, n_threads=2)
    assert set(scalar.fail_code.tolist()) - {0}                                   # some runs fail
    lanes = scalar_env.batch(inputs, runs[0].n_steps, 4, n_threads=2,
                             lanes=env_lane_library(vehicle, "backstepping-ndo", 1, ESTIMATOR, n_waves=n_waves))
    _same_outcomes(lanes, scalar)
    assert np.array_equal(lanes.x, scalar.x, equal_nan=True) and np.array_equal(lanes.y, scalar.y, equal_nan=True)
    fast = run_batch(vehicle, composite(), runs, decimate=4, env_simd=None)
    assert fast.simd
    _same_outcomes(fast, scalar)
    assert np.array_equal(fast.x, scalar.x, equal_nan=True)


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_every_law_emits_in_lanes(vehicle, controller):
    """Every registered law's environment loop has a lane version (an SX operation without one is an error)."""
    fns, _, _ = env_preamble(vehicle, controller, 1, ESTIMATOR)
    text = simd.emit_lane_functions(dict(zip(LANE_PREFIXES, fns, strict=True)))
    assert all(f"{prefix}_{isa}(" in text for prefix in LANE_PREFIXES for isa, _, _ in simd.ISAS)


def test_another_law_in_lanes_within_the_bounds(vehicle):
    controller = "backstepping-ndo-rate"
    base = SimSettings(controller=controller, t_final=10.0, environment=ENVIRONMENTS[1], estimator=ESTIMATOR,
                       envelope=(0.5, 100.0), heading_deg=20.0)
    runs = [dataclasses.replace(base, run_index=i, fq_scale=0.8 + 0.05 * i) for i in range(9)]
    scalar = run_batch(vehicle, composite(), runs, decimate=2, simd=False)
    lanes = run_batch(vehicle, composite(), runs, decimate=2, env_simd=None)
    assert lanes.simd and not scalar.simd
    _same_outcomes(lanes, scalar)
    assert np.nanmax(np.abs(lanes.x - scalar.x) / np.maximum(np.abs(scalar.x), 1.0)) < STATE_REL_BOUND


def test_nmpc_in_the_environment_lanes_is_the_scalar_driver_bit_for_bit(vehicle):
    """nmpc's law (about 260 k SX instructions, its lane function in parts) with the shared transcendentals:
    the scalar environment driver's runs to the bit, failures and supervisor runs among them."""
    runs = [dataclasses.replace(s, controller="nmpc", t_final=15.0) for s in _mixed_runs()[:9]]
    inputs = [env_step_inputs(vehicle, composite(), s) for s in runs]
    env = compiled_env(vehicle, "nmpc", 1, ESTIMATOR)
    scalar = env.batch(inputs, runs[0].n_steps, 3, n_threads=2, stats_from=2.0)
    lanes = env.batch(inputs, runs[0].n_steps, 3, n_threads=2, stats_from=2.0,
                      lanes=env_lane_library(vehicle, "nmpc", 1, ESTIMATOR))
    assert lanes.simd and not scalar.simd and len(set(scalar.fail_code.tolist())) >= 2
    _same_outcomes(lanes, scalar)
    for name in ("x", "y", "x_final", "absmax", "rms"):
        np.testing.assert_array_equal(getattr(lanes, name), getattr(scalar, name), err_msg=name)
