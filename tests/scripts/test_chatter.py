"""The chatter metrics in every metrics block: the paper-setting loop carries their sums too (issue 20)."""

import dataclasses

import numpy as np
import pytest
from auvdepth.control import reference as R
from auvdepth.model import PARAM_NAMES
from auvdepth.scripts.simulation import metrics
from auvdepth.scripts.simulation.batch import run_batch
from auvdepth.scripts.simulation.settings import SimSettings
from auvdepth.scripts.simulation.simulate import simulate
from auvdepth.scripts.studies.robustness.montecarlo import MonteCarloSpec, draw_samples, run_montecarlo
from numpy.testing import assert_allclose

pytestmark = pytest.mark.compiles          # compiles C (generated code or the C driver)


def _check_sums_against_series(vehicle, ref, runs, simd) -> dict:
    b = run_batch(vehicle, ref, runs, series=False, stats_from=60.0, simd=simd)
    sums = metrics.chatter_from_stats(b, runs[0].dt, 60.0)
    for i, s in enumerate(runs):
        r = simulate(vehicle, ref, s)
        series = metrics.chatter_metrics(r.t, r.col("x_m"), s.dt, s.x_m_rate_max, 60.0)
        for k in metrics.CHATTER_NAMES:
            assert np.isfinite(sums[k][i])
            assert_allclose(sums[k][i], series[k], rtol=1e-6, atol=1e-12)   # sums of sqrt|dx|^2 against sums of |dx|
    return sums


@pytest.mark.parametrize("simd", [False, True])
def test_plain_batch_sums_give_the_series_chatter(vehicle, simd):
    """Without an environment, the batch's sums equal the metrics computed from each run's series."""
    ref = R.composite()
    rate_law = [SimSettings(controller="backstepping-ndo-rate", t_final=200.0, x_m_rate_max=r) for r in (0.01, 0.05, 0.5)]
    sums = _check_sums_against_series(vehicle, ref, rate_law, simd)
    assert sums["at_rate_fraction_after_150s"][2] == 0.0 and sums["shifter_reversals_per_min"][1] > 0.0
    # the paper's law on a 2 cm/s shifter is at its limit most of the time (issue 10): the count is not a constant
    paper = _check_sums_against_series(vehicle, ref, [SimSettings(t_final=200.0, x_m_rate_max=0.02)], simd)
    assert paper["at_rate_fraction_after_150s"][0] > 0.1


def test_montecarlo_without_environment_has_chatter_columns(vehicle):
    """The per-run table of a paper-setting Monte Carlo has the chatter metrics (they were NaN)."""
    s = SimSettings(controller="backstepping-ndo-rate", t_final=200.0, x_m_rate_max=0.05)
    spec = MonteCarloSpec(n=3, seed=2)
    res = run_montecarlo(vehicle, R.composite(), s, spec)
    P, dist, X0 = draw_samples(vehicle, spec)
    one = dataclasses.replace(s, x0=tuple(X0[1]), plant_params=dict(zip(PARAM_NAMES, P[1], strict=True)),
                              buoyancy_offset=float(dist[1, 1]))
    r = simulate(vehicle, R.composite(), one)
    series = metrics.chatter_metrics(r.t, r.col("x_m"), s.dt, 0.05, 60.0)
    for k in metrics.CHATTER_NAMES:
        assert np.all(np.isfinite(res[k]))
        assert_allclose(res[k][1], series[k], rtol=1e-6, atol=1e-12)   # sums of sqrt|dx|^2 against sums of |dx|
    assert res["summary"]["shifter_travel_m_per_min"]["p50"] > 0
