"""The recorded baseline gains are the optimum of the documented tuning (no hand-picked baselines)."""

import pytest
from auvdepth.control import gains
from auvdepth.model import load_vehicle
from auvdepth.scripts.studies.design.tuning import GRIDS, tune_baseline

pytestmark = pytest.mark.compiles          # compiles C (generated code or the C driver)


@pytest.mark.parametrize("controller", sorted(GRIDS))
def test_default_baseline_gains_are_the_grid_optimum(controller):
    res = tune_baseline(load_vehicle(), controller)
    n = 1
    for values in GRIDS[controller].values():
        n *= len(values)
    assert res["n_candidates"] == n
    assert res["best"] == gains.DEFAULT_GAINS[controller]
    costs = [r["cost"] for r in res["ranking"]]
    assert costs == sorted(costs) and costs[0] < float("inf")
    assert res["ranking"][0]["overshoot_m"] < 0.05
