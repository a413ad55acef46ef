"""Gains designed with the estimator in the loop (design-gains --environment, --min-rate) and its bench ratio."""

import json
import subprocess
import sys

import pytest
from auvdepth.control import reference
from auvdepth.scripts.simulation.environment import load_environment
from auvdepth.scripts.simulation.settings import SimSettings
from auvdepth.scripts.studies.design import gain_design
from auvdepth.scripts.studies.robustness import slow_shifter_plants
from auvdepth.scripts.studies.speed.bench import _montecarlo_pair

pytestmark = pytest.mark.compiles


def auvdepth(*args):
    return subprocess.run([sys.executable, "-m", "auvdepth", *args], capture_output=True, text=True)


def test_environment_candidates_see_the_same_seeds(vehicle):
    """Fixed seeds per candidate: the same gains evaluated twice give the same cost; the chatter terms enter it."""
    ds = gain_design.DesignSettings(rates=(0.05,), n_montecarlo=1, environment=load_environment("realistic"),
                                    env_seeds=(1, 2))
    gains = [dict(gain_design.PROTOTYPE_GAINS), dict(gain_design.PROTOTYPE_GAINS)]
    a, b = gain_design.evaluate_at_rate(vehicle, gains, 0.05, ds)
    assert a["cost"] == b["cost"] and a["composite"] == b["composite"]
    c = a["composite"]
    assert 0.0 <= c["at_rate_fraction_after_150s"] <= 1.0 and c["shifter_travel_m_per_min"] > 0
    assert c["max_rms_error_m"] >= c["rms_error_m"]
    travel = c["shifter_travel_m_per_min"]
    worse = dict(a, composite=dict(c, shifter_travel_m_per_min=travel + 1.0))
    extra = 0.25 * (max(0.0, travel + 1.0 - gain_design.TRAVEL_MAX) - max(0.0, travel - gain_design.TRAVEL_MAX))
    assert gain_design.environment_cost(worse) == pytest.approx(a["cost"] + extra, abs=1e-12) and extra > 0


def test_holds_is_the_issue_20_requirement():
    ok = {"failed": 0, "rms_error_m": 0.08, "max_rms_error_m": 0.099, "max_abs_error_m": 0.89,
          "at_rate_fraction_after_150s": 0.29}
    assert gain_design.holds(ok)
    assert not gain_design.holds(dict(ok, max_rms_error_m=0.101))
    assert not gain_design.holds(dict(ok, max_abs_error_m=0.91))
    assert not gain_design.holds(dict(ok, at_rate_fraction_after_150s=0.31))
    assert not gain_design.holds(dict(ok, failed=1))


def test_cli_min_rate_reports_the_slowest_speed_that_holds():
    r = auvdepth("design-gains", "--rate", "0.05", "--environment", "realistic", "--generations", "0",
                 "--montecarlo", "0", "--env-seeds", "1", "--min-rate", "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    ladder = doc["min_rate"]["ladder"]
    assert [s["holds"] for s in ladder[:-1]] == [True] * (len(ladder) - 1)
    held = [s["rate_m_s"] for s in ladder if s["holds"]]
    assert doc["min_rate"]["min_rate_m_s"] == (held[-1] if held else None)
    assert doc["settings"]["environment"] == "realistic"
    bad = auvdepth("design-gains", "--rate", "0.05", "--environment", "realistic", "--env-seeds", "a,b")
    assert bad.returncode == 2 and "--env-seeds 'a,b' must be comma-separated integers" in bad.stderr
    assert bad.stderr.count("\n") == 1


def test_bench_measures_the_estimator_side_by_side(vehicle):
    out = _montecarlo_pair(vehicle, reference.resolve("composite")[0], SimSettings(t_final=5.0), 2, 1)
    assert out["montecarlo_estimator"] == "complementary"
    assert out["montecarlo_estimator_ratio"] == out["montecarlo_env_cpu_s"] / out["montecarlo_env_raw_cpu_s"]


def test_growth_rate_of_the_nominal_plant_is_the_modes_one(vehicle):
    """The pitch/heave growth rate the slow-shifter analysis ranks plants by: +0.330 1/s for AUV2000
    (docs/rate_aware_law.md, `auvdepth modes`); another plant, another rate."""
    nominal = slow_shifter_plants.growth_rate(vehicle, {})
    assert nominal == pytest.approx(0.330, abs=0.001)
    assert slow_shifter_plants.growth_rate(vehicle, {"M_ww": 1.5 * vehicle["M_ww"]}) != nominal
