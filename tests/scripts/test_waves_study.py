"""The waves requirement's table: the guide holds the rendering of docs/figures/waves.json, whose numbers
the study gives (seed 1 of the 5 m case recomputed), and the components study's crest statistic."""

import json
import math

import numpy as np
import pytest
from auvdepth.scripts import readme_numbers
from auvdepth.scripts.simulation.environment import load_environment
from auvdepth.scripts.studies.robustness import waves_hold


@pytest.fixture(scope="module")
def committed():
    return json.loads(waves_hold.WAVES_JSON.read_text())


def test_the_guide_holds_the_rendering_of_waves_json(committed):
    blocks = readme_numbers.page_blocks()
    for name, body in readme_numbers.waves_blocks().items():
        page, text = blocks[name]
        assert page.name == "waves.md" and text == body, f"run the study with --write, then rewrite the '{name}' block"
    assert f"**{'met' if committed['requirement_met'] else 'not met'}**" in blocks["waves-hold"][1]


def test_the_verdict_is_the_requirement_applied_to_the_numbers(committed):
    r = committed["requirement"]
    case = next(c for c in committed["cases"] if c["depth_m"] == r["depth_m"] and c["environment"] == r["environment"])
    assert len(case["rms_m"]) == case["seeds"] == 20
    met = max(case["rms_m"]) <= r["rms_max_m"] and case["broached"] == 0 and case["other_failures"] == 0
    assert committed["requirement_met"] is met
    assert {(c["depth_m"], c["environment"]) for c in committed["cases"]} == {
        (d, e) for d in waves_hold.HOLD_DEPTHS_M for e in waves_hold.ENVIRONMENTS}


@pytest.mark.compiles
def test_seed_1_of_the_5_m_case_is_what_the_study_gives(vehicle, committed):
    case = next(c for c in committed["cases"] if c["depth_m"] == 5.0 and c["environment"] == "realistic-waves")
    again = waves_hold.hold_case(vehicle, 5.0, load_environment("realistic-waves"), 1)
    for key in ("rms_m", "max_abs_pitch_deg", "clearance_m"):
        assert again[key][0] == pytest.approx(case[key][0], rel=1e-12), key
    assert again["broached"] == 0


def test_crest_tail_of_equal_cosines_tends_to_the_gaussian():
    assert waves_hold.crest_tail_ratio(1, samples=10000) == 0.0          # one cosine never reaches 3 sigma
    ratios = [waves_hold.crest_tail_ratio(n, samples=200_000) for n in (4, 16, 64)]
    assert ratios[0] < ratios[1] < ratios[2] < 1.1
    # 2 sigma: close to the Gaussian sea's already (Monte Carlo: 4 standard errors of the estimate)
    p = 0.5 * math.erfc(2 / math.sqrt(2))
    assert abs(waves_hold.crest_tail_ratio(64, level=2.0, samples=200_000) - 1) < 4 * math.sqrt(p / 200_000) / p + 0.02
    assert np.isfinite(ratios).all()
