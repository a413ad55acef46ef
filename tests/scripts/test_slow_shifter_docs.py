"""The slow-shifter table of docs/guide/estimator.md: rendered from the committed analysis, whose growth rates and
authorities are those of the plants it names (issue 20: which plants a 2 cm/s shifter cannot hold, and why)."""

import json
import math
import pathlib

import pytest
from auvdepth.model import load_vehicle
from auvdepth.model.schema import PARAM_NAMES
from auvdepth.scripts.studies.robustness import slow_shifter_plants as ssp
from auvdepth.scripts.studies.robustness.plants import PERTURBED, MonteCarloSpec, draw_samples

DOCS = pathlib.Path(__file__).resolve().parents[2] / "docs" / "guide"
ANALYSIS = json.loads((DOCS / "slow_shifter_plants.json").read_text())


def test_guide_table_is_the_rendered_analysis():
    guide = (DOCS / "estimator.md").read_text()
    assert ssp.markdown(ANALYSIS) in guide


def test_analysis_counts_add_up():
    plants = ANALYSIS["per_plant"]
    assert len(plants) == ANALYSIS["runs"] == ANALYSIS["spec"]["n"]
    assert sum(not p["held"] for p in plants) == ANALYSIS["affected"]
    held_faster = {f"{r:g}": sum(1 for p in plants if not p["held"] and p["min_speed_m_s"] == r) for r in ssp.SPEED_LADDER}
    assert held_faster == {k: v for k, v in ANALYSIS["min_speed_m_s"].items() if k in held_faster}


@pytest.mark.parametrize("k", [0, 1, 2])
def test_growth_rate_and_authority_are_the_plants(k):
    """Plant k (the first affected ones, and a held one, with a growth rate) linearised again gives the
    analysis' numbers; a plant without a level trim gives NaN as the analysis says."""
    vehicle = load_vehicle()
    plants = [p for p in ANALYSIS["per_plant"] if math.isfinite(p["growth_1_s"])]
    pick = [*[p for p in plants if not p["held"]][:2], next(p for p in plants if p["held"])]
    plant = pick[k]
    P, _, _ = draw_samples(vehicle, MonteCarloSpec(**ANALYSIS["spec"]), runs=[plant["run"]])
    perturbed = {n: float(P[0, PARAM_NAMES.index(n)]) for n in PERTURBED}       # the table's p_ columns
    sigma, modulus, beta = ssp.mode_authority(vehicle, perturbed)
    assert sigma == pytest.approx(plant["growth_1_s"], rel=1e-9)
    assert modulus == pytest.approx(plant["modulus_1_s"], rel=1e-9)
    assert beta == pytest.approx(plant["beta_rad_s_per_m"], rel=1e-9)
    no_trim = next(p for p in ANALYSIS["per_plant"] if not math.isfinite(p["growth_1_s"]))
    P, _, _ = draw_samples(vehicle, MonteCarloSpec(**ANALYSIS["spec"]), runs=[no_trim["run"]])
    assert math.isnan(ssp.mode_authority(vehicle, {n: float(P[0, PARAM_NAMES.index(n)]) for n in PERTURBED})[0])


def test_holdable_amplitude_is_the_real_mode_bound():
    """xi_dot = lambda xi + beta u, |u_dot| <= R, u(0) = 0: from xi_0 just under |beta| R / lambda^2 the mode
    is caught, just over it is not (a direct integration of the bound the table uses)."""
    lam, beta, rate = 0.4, 4.0, 0.02
    bound = math.radians(ssp.holdable_amplitude_deg(lam, beta, rate))

    def caught(xi0):
        xi, u, h = xi0, 0.0, 1e-3
        for _ in range(200_000):
            u -= rate * h * (1 if xi > 0 else -1)       # full speed against the mode
            xi += h * (lam * xi + beta * u)
            if abs(xi) > 10 * xi0 or (xi < 0 < xi0):
                break
        return xi < 0 < xi0
    assert caught(0.98 * bound) and not caught(1.02 * bound)
