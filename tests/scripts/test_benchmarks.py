"""Speed of the closed-loop paths.

The ``benchmark``-marked tests are pytest-benchmark measurements, deselected
in the normal run; run them with

    pytest -m benchmark --benchmark-enable tests/test_benchmarks.py

The one normal test asserts a speed *ratio* measured side by side in one
process (never an absolute time), with a wide margin so it cannot flake.
"""

import dataclasses
import time

import numpy as np
import pytest
from auvdepth.codegen import library
from auvdepth.control.reference import composite
from auvdepth.control.shaper import shape_reference, shaper_limits
from auvdepth.model.dynamics import IX
from auvdepth.scripts.simulation.batch import run_batch
from auvdepth.scripts.simulation.settings import SimSettings, step_inputs
from auvdepth.scripts.simulation.simulate import simulate
from auvdepth.scripts.studies.speed.bench import run_bench, safe_flight_costs

pytestmark = pytest.mark.compiles          # compiles C (generated code or the C driver)

SCENARIO = SimSettings(controller="backstepping-ndo", t_final=300.0)     # composite, 30,000 steps



@pytest.fixture(scope="module")
def compiled(vehicle):
    return library.compiled_step(vehicle, SCENARIO.controller)


@pytest.fixture(scope="module")
def inputs(vehicle):
    return step_inputs(vehicle, composite(), SCENARIO)


def test_whole_run_is_far_faster_per_step_than_the_interpreted_loop(vehicle, compiled, inputs):
    short = dataclasses.replace(SCENARIO, t_final=3.0)                # 300 interpreted steps
    simulate(vehicle, composite(), dataclasses.replace(short, t_final=0.05), backend="interpreted")   # warm up
    start = time.perf_counter()
    slow = simulate(vehicle, composite(), short, backend="interpreted")
    interpreted = (time.perf_counter() - start) / short.n_steps
    compiled.run(inputs, SCENARIO.n_steps)
    whole = min(_timed(lambda: compiled.run(inputs, SCENARIO.n_steps)) for _ in range(3)) / SCENARIO.n_steps
    assert len(slow.t) == short.n_steps
    assert interpreted / whole >= 10.0, f"whole run only {interpreted / whole:.1f}x faster per step"


def _timed(fn):
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


@pytest.mark.benchmark(group="one step")
def test_bench_interpreted_step(benchmark, vehicle):
    s = dataclasses.replace(SCENARIO, t_final=1.0)                    # 100 steps in a Python loop
    result = benchmark(simulate, vehicle, composite(), s, backend="interpreted")
    assert len(result.t) == s.n_steps and result.fail_code == 0


@pytest.mark.benchmark(group="one step")
def test_bench_generated_step(benchmark, compiled, inputs):
    def loop():
        x, xc = inputs["x0"], inputs["xc0"]
        for k in range(100):
            x, xc, _y = compiled.step(x, xc, k * SCENARIO.dt, inputs)
        return x

    x = benchmark(loop)
    ref = compiled.run(inputs, 101)
    np.testing.assert_array_equal(x, ref.x[100])


@pytest.mark.benchmark(group="whole run (300 s)")
def test_bench_whole_run(benchmark, compiled, inputs):
    out = benchmark(compiled.run, inputs, SCENARIO.n_steps)
    assert out.fail_code == 0 and out.x.shape == (SCENARIO.n_steps, 12)


@pytest.mark.benchmark(group="batch")
def test_bench_batch(benchmark, vehicle, compiled):
    unc = np.random.default_rng(0).uniform(0.7, 1.3, size=(20, 2))
    batch = benchmark(run_batch, vehicle, composite(), SCENARIO, unc=unc, decimate=100)
    assert batch.total_steps == 20 * SCENARIO.n_steps


@pytest.mark.benchmark(group="auvdepth bench")
def test_bench_command_numbers(vehicle, compiled):
    r = run_bench(vehicle, batch_runs=10, loop_steps=300, repeats=2)
    assert r["whole_run_speedup"] == pytest.approx(r["interpreted_step_us"] / r["whole_run_step_us"])
    assert r["batch_runs"] == 10 and r["batch_steps_per_s"] > 0


@pytest.mark.benchmark(group="whole run (300 s)")
def test_bench_whole_run_straight_shaped(benchmark, vehicle, compiled):
    """The whole run with the heading autopilot and the reference shaper on (compare with test_bench_whole_run)."""
    from_rest = shape_reference(composite(), shaper_limits(vehicle, vehicle["x_m_rate_max"]))
    inp = step_inputs(vehicle, from_rest, dataclasses.replace(SCENARIO, heading_deg=0.0))
    out = benchmark(compiled.run, inp, SCENARIO.n_steps)
    psi = out.x[SCENARIO.n_steps // 10:, IX["psi"]]
    assert out.fail_code == 0 and np.abs(np.angle(np.exp(1j * psi))).max() < np.radians(2)


def test_safe_flight_costs_are_measured_side_by_side(vehicle, compiled, inputs):
    r = safe_flight_costs(vehicle, composite(), SCENARIO, compiled, n_steps=SCENARIO.n_steps, repeats=5)
    assert r["safe_flight_ratio"] == pytest.approx(r["safe_flight_on_step_us"] / r["safe_flight_off_step_us"])
    assert r["safe_flight_supervised_ratio"] == pytest.approx(r["safe_flight_supervised_step_us"]
                                                             / r["safe_flight_off_step_us"])
    # the same generated step in all three (switched by opts), fastest of 5 interleaved runs each: a wide
    # margin for a shared machine, never an absolute time
    assert 0.1 < r["safe_flight_ratio"] < 10.0 and 0.1 < r["safe_flight_supervised_ratio"] < 10.0
