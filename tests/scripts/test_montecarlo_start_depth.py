"""Monte Carlo start depths (issue 21): drawn in [x0_depth_min_m, x0_depth_max_m], inside the envelope when
a supervisor is on; the default (0) draws what it drew before."""

import argparse

import pytest
from auvdepth.errors import InputError
from auvdepth.model.dynamics import IX
from auvdepth.scripts.cli import cmd_montecarlo
from auvdepth.scripts.studies.robustness.plants import PERTURBED, MonteCarloSpec, draw_samples, run_rng


def test_the_default_floor_draws_the_same_starts_as_before(vehicle):
    _, _, X0 = draw_samples(vehicle, MonteCarloSpec(n=50, seed=3))
    # The old draw: the run's generator, its perturbation draws, then three uniforms; depth = max x u[0].
    spec = MonteCarloSpec(n=50, seed=3)
    for run in (0, 17, 49):
        rng = run_rng(3, run)
        rng.uniform(-1.0, 1.0, len(PERTURBED) + 1)
        assert X0[run, IX["z"]] == spec.x0_depth_max_m * rng.uniform(0.0, 1.0, 3)[0]


def test_starts_are_drawn_between_the_floor_and_the_maximum(vehicle):
    _, _, X0 = draw_samples(vehicle, MonteCarloSpec(n=400, seed=1, x0_depth_min_m=0.5, x0_depth_max_m=2.0))
    z = X0[:, IX["z"]]
    assert z.min() >= 0.5 and z.max() <= 2.0
    assert z.min() < 0.55 and z.max() > 1.95              # spread over the whole range


@pytest.mark.parametrize(("kw", "match"), [({"x0_depth_min_m": 3.0}, "deeper than --x0-depth-max-m"),
                                           ({"x0_depth_min_m": -1.0}, "non-negative"),
                                           ({"x0_depth_min_m": float("nan")}, "non-negative")])
def test_a_bad_floor_is_refused(kw, match):
    with pytest.raises(InputError, match=match):
        MonteCarloSpec(**kw).validate()


def _args(*extra):
    parser = argparse.ArgumentParser()
    cmd_montecarlo.add_parser(parser.add_subparsers())
    return parser.parse_args(["montecarlo", *extra])


def test_with_an_envelope_every_start_is_inside_it():
    assert cmd_montecarlo._spec(_args()).x0_depth_min_m == 0.0
    assert cmd_montecarlo._spec(_args(), envelope=(0.5, 60.0)).x0_depth_min_m == 0.5
    deep = cmd_montecarlo._spec(_args("--x0-depth-max-m", "0.2"), envelope=(0.5, 60.0))
    assert (deep.x0_depth_min_m, deep.x0_depth_max_m) == (0.5, 0.5)
    assert cmd_montecarlo._spec(_args("--x0-depth-min-m", "1.0"), envelope=(0.5, 60.0)).x0_depth_min_m == 1.0
    assert cmd_montecarlo._spec(_args("--x0-depth-min-m", "1.5")).x0_depth_min_m == 1.5
