"""The robustness study and the Monte Carlo over sensors and currents."""

import dataclasses
import json

import numpy as np
import pytest
from auvdepth.control import reference
from auvdepth.scripts import readme_numbers
from auvdepth.scripts.simulation.environment import load_environment
from auvdepth.scripts.simulation.settings import SimSettings
from auvdepth.scripts.studies.robustness.montecarlo import MonteCarloSpec, draw_sensor_samples, run_montecarlo
from auvdepth.scripts.studies.robustness.robustness import (
    NOISE_LEVELS_M,
    SHIFTER_SPEEDS_M_S,
    RobustnessSpec,
    robustness_markdown,
    run_robustness,
    write_robustness,
)

pytestmark = pytest.mark.compiles


def test_robustness_study_shape_and_physics(vehicle, tmp_path):
    res = run_robustness(vehicle, RobustnessSpec(controllers=("backstepping-ndo",), seeds=1, t_final=90.0))
    table = res["controllers"]["backstepping-ndo"]
    assert [p["value"] for p in table["depth_noise_m"]] == list(NOISE_LEVELS_M)
    assert [p["value"] for p in table["shifter_speed_m_s"]] == list(SHIFTER_SPEEDS_M_S)
    factors = {p["value"]: p["rms_error_m"] for p in table["factors"]}
    assert factors["calm"] < factors["depth_sensor"]                 # a biased depth sensor costs accuracy
    speeds = {p["value"]: p["rms_error_m"] or np.inf for p in table["shifter_speed_m_s"]}
    assert speeds[0.05] > 3 * speeds[0.5]                            # a slow shifter cannot follow the reference
    md = robustness_markdown(res)
    assert md.count("\n| ") >= 4 * 2 + len(table["factors"])
    files = write_robustness(res, tmp_path)
    assert all(f.exists() for f in files)


def test_montecarlo_over_sensors_is_reproducible_and_chunk_independent(vehicle):
    ref = reference.resolve("composite")[0]
    s = SimSettings(t_final=20.0, environment=load_environment("realistic"))
    spec = MonteCarloSpec(n=6, seed=5)
    a = run_montecarlo(vehicle, ref, s, spec, transient_s=5.0, chunk=6)
    b = run_montecarlo(vehicle, ref, s, spec, transient_s=5.0, chunk=4)
    assert np.array_equal(a["rms_error"], b["rms_error"])
    assert a["summary"]["environment"] == "realistic"
    c = run_montecarlo(vehicle, ref, s, dataclasses.replace(spec, seed=6), transient_s=5.0)
    assert not np.array_equal(a["rms_error"], c["rms_error"])


def test_sensor_samples_follow_the_spec():
    env = load_environment("realistic")
    draws = draw_sensor_samples(env, MonteCarloSpec(n=200, seed=1, bias_scale=1.0, noise_spread=0.5,
                                                    current_spread_m_s=0.1), range(200))
    z_bias = np.array([d.bias[0] for d in draws])
    z_sigma = np.array([d.sigma[0] for d in draws])
    cur = np.array([d.current for d in draws])
    assert np.all(np.abs(z_bias) <= env.depth_sensor["bias_m"]) and np.std(z_bias) > 0.01
    assert np.all(np.abs(z_sigma / env.depth_sensor["noise_m"] - 1) <= 0.5)
    assert np.all(np.abs(cur - env.current["velocity_m_s"]) <= 0.1)


def test_committed_robustness_json_is_what_the_code_gives(vehicle):
    """docs/figures/robustness.json (the README's robustness table): one controller recomputed, to rounding."""
    committed = json.loads(readme_numbers.ROBUSTNESS_JSON.read_text())
    fresh = run_robustness(vehicle, RobustnessSpec(controllers=("backstepping-ndo",)))
    old, new = committed["controllers"]["backstepping-ndo"], fresh["controllers"]["backstepping-ndo"]
    assert set(old) == set(new)
    for sweep in old:
        for a, b in zip(old[sweep], new[sweep], strict=True):
            assert a["value"] == b["value"] and a["failed"] == b["failed"]
            assert abs(a["rms_error_m"] - b["rms_error_m"]) <= 1e-9 * a["rms_error_m"], (sweep, a, b)
