"""The rate law's gains scheduled on the shifter speed (issue 20): under an estimator a shifter no faster than
laws.SLOW_SHIFTER_MAX_M_S flies laws.RATE_SLOW_SHIFTER_GAINS, a faster one the fast set; every path that states
or flies a run's gains says the same set, and the search tool ranks the set first on the requirement."""

import dataclasses
import json
import pathlib

import pytest
from auvdepth.control import reference
from auvdepth.control.cosim_autopilot import autopilot_variables
from auvdepth.control.gains import RATE_LAW
from auvdepth.control.laws import RATE_ESTIMATED_GAINS, RATE_SLOW_SHIFTER_GAINS, SLOW_SHIFTER_MAX_M_S
from auvdepth.control.registry import LAWS, Gain, Law
from auvdepth.scripts.cli import main
from auvdepth.scripts.simulation import provenance
from auvdepth.scripts.simulation.batch import run_batch
from auvdepth.scripts.simulation.env_inputs import env_step_inputs
from auvdepth.scripts.simulation.environment import load_environment
from auvdepth.scripts.simulation.settings import SimSettings, step_inputs
from auvdepth.scripts.studies.design import embed_vectors as recorder
from auvdepth.scripts.studies.robustness import estimator_gains, slow_gains
from auvdepth.scripts.studies.robustness.estimator_study import gains_label

GUIDE = pathlib.Path(__file__).resolve().parents[2] / "docs" / "guide" / "estimator.md"
LAW = LAWS.get(RATE_LAW)
PAPER, FAST = LAW.defaults, LAW.defaults_for("complementary")
SLOW = {**FAST, **RATE_SLOW_SHIFTER_GAINS}
NAMES = LAW.gain_names


def _by_name(vec) -> dict:
    return {n: float(v) for n, v in zip(NAMES, vec, strict=False)}


def test_the_schedule_is_on_the_shifter_speed_and_only_under_an_estimator():
    assert set(RATE_SLOW_SHIFTER_GAINS) == set(estimator_gains.SEARCHED) and SLOW != FAST
    assert LAW.defaults_for("complementary", 0.02) == LAW.defaults_for("complementary", SLOW_SHIFTER_MAX_M_S) == SLOW
    assert LAW.defaults_for("complementary", 0.05) == LAW.defaults_for("complementary", None) == FAST
    assert LAW.defaults_for("complementary", SLOW_SHIFTER_MAX_M_S + 1e-6) == FAST
    assert LAW.defaults_for("none", 0.02) == PAPER               # raw readings: the paper's, at any speed
    assert LAWS.get("backstepping-ndo").defaults_for("complementary", 0.02) == LAWS.get("backstepping-ndo").defaults
    with pytest.raises(ValueError, match="slow_shifter_defaults names gains it does not have: \\['k9'\\]"):
        Law("x", "x", "x", (Gain("k1", 1.0, "1/s"),), lambda inputs: None, slow_shifter_defaults={"k9": 2.0})


@pytest.mark.parametrize("rate,env_rate,expected", [(0.02, None, SLOW), (0.025, None, SLOW), (0.03, None, FAST),
                                                    (None, 0.02, SLOW), (None, None, FAST), (0.05, 0.02, FAST)])
def test_step_inputs_and_provenance_state_the_scheduled_set(vehicle, rate, env_rate, expected):
    """--rate, else the environment's shifter (the speed the run flies), sets the schedule."""
    env = load_environment("realistic")
    if env_rate is not None:
        env = dataclasses.replace(env, shifter={**env.shifter, "rate_max_m_s": env_rate})
    s = SimSettings(controller=RATE_LAW, t_final=5.0, environment=env, x_m_rate_max=rate)
    ref = reference.resolve("composite")[0]
    assert _by_name(env_step_inputs(vehicle, ref, s)["gains"]) == expected
    assert provenance.resolved(vehicle, s)["gains"] == expected
    assert _by_name(step_inputs(vehicle, ref, dataclasses.replace(s, gains={"k1": 0.25}))["gains"]) == {**expected,
                                                                                                     "k1": 0.25}
    raw = dataclasses.replace(s, estimator="none")
    assert provenance.resolved(vehicle, raw)["gains"] == PAPER


def test_the_default_slow_run_flies_the_slow_set(vehicle):
    """Not only stated: at 0.02 m/s the default run and a run given the slow set by --gains are one run, the
    fast set another; the study labels say which set flew."""
    ref = reference.resolve("composite")[0]
    s = SimSettings(controller=RATE_LAW, t_final=80.0, environment=load_environment("realistic"), seed=2,
                    x_m_rate_max=0.02)
    runs = [s, dataclasses.replace(s, gains=dict(RATE_SLOW_SHIFTER_GAINS)), dataclasses.replace(s, gains=dict(RATE_ESTIMATED_GAINS))]
    rms = run_batch(vehicle, ref, runs, series=False, stats_from=60.0).stat("e", "rms")
    assert rms[0] == rms[1] and rms[0] != rms[2]
    assert [gains_label(r, vehicle) for r in runs] == ["slow-shifter gains", "slow-shifter gains", "designed gains"]
    assert gains_label(dataclasses.replace(s, x_m_rate_max=0.05), vehicle) == "designed gains"


def test_the_label_resolves_the_speed_as_a_run_does(vehicle):
    """Without --rate the run flies the environment's shifter (SimSettings.shifter_speed): a slow one there
    flies the slow set, and the study's label says so (it once read only --rate, and said "designed")."""
    slow_env = load_environment("realistic").replace("shifter", rate_max_m_s=0.02)
    s = SimSettings(controller=RATE_LAW, environment=slow_env)
    assert s.x_m_rate_max is None and s.shifter_speed(vehicle) == 0.02
    assert provenance.resolved(vehicle, s)["gains"] == SLOW                     # what the run flies
    assert gains_label(s, vehicle) == "slow-shifter gains"
    assert gains_label(SimSettings(controller=RATE_LAW, environment=load_environment("realistic")), vehicle) == \
        "designed gains"


def test_montecarlo_record_and_fmu_name_the_slow_set(tmp_path, capsys, vehicle):
    args = ["--controller", RATE_LAW, "--environment", "realistic", "--t-final", "5", "--json", "--rate", "0.02"]
    assert main(["montecarlo", "-n", "2", *args, "--out", str(tmp_path / "mc"), "--no-plot"]) == 0
    assert json.loads(capsys.readouterr().out)["provenance"]["resolved"]["gains"] == SLOW
    est = recorder.embedded_estimator(vehicle, load_environment("realistic"))
    starts = lambda variables: {v.name: v.start for v in variables if v.name in NAMES}
    ref = reference.resolve("constant")[0]
    slow = autopilot_variables(vehicle, RATE_LAW, ref, est.epar, starts={"x_m_rate_max": 0.02}, estimator=est.name)
    assert starts(slow) == SLOW
    assert starts(autopilot_variables(vehicle, RATE_LAW, ref, est.epar, estimator=est.name)) == FAST


#: Margins closer than this are within the search's noise: the environment driver's shared transcendentals
#: (issue 24), which moved each run by ulps and nothing else, swapped the top two sets (0.3 points apart).
MARGIN_RESOLUTION = 0.01


@pytest.mark.slow
def test_the_slow_set_is_ranked_first_within_noise_and_meets_the_requirement(vehicle):
    """``python -m auvdepth.scripts.studies.robustness.slow_gains``: the law's slow set is ranked first, or within
    the search's noise of the first (:data:`MARGIN_RESOLUTION`), and that set meets issue 20's 0.02 m/s rows
    (seeds 1-20) and Monte Carlo (1000 runs: no failure, p95 <= 0.15 m); the fast set misses the Monte Carlo."""
    res = slow_gains.search(vehicle)
    best = res["ranked"][0]
    registered = next(c for c in res["ranked"] if c["gains"] == RATE_SLOW_SHIFTER_GAINS)
    assert not best["missed"] and best["margin"] - registered["margin"] <= MARGIN_RESOLUTION
    assert not registered["missed"] and registered["margin"] > 0
    assert registered["montecarlo"]["failed"] == 0 and registered["montecarlo"]["rms_p95"] <= slow_gains.MC_P95_MAX
    assert res["start"]["gains"] == {k: RATE_ESTIMATED_GAINS[k] for k in estimator_gains.SEARCHED}
    assert res["start"]["montecarlo"]["rms_p95"] > slow_gains.MC_P95_MAX
    assert slow_gains.markdown(res) in GUIDE.read_text()                   # the guide's table is its output
