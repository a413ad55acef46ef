"""Issue 25 class 1: every failure check of the plain loop holds in the environment loop (one definition).

The checks live in :func:`auvdepth.control.closed_loop.step_failure` (symbolic, in both loops' step
functions) and the C side's handling of a step's code in ``codegen/auv_failure.h`` (both drivers).
Each case runs on both loops and both backends (generated C, interpreted CasADi).
"""

import dataclasses
import json
import math

import numpy as np
import pytest
from auvdepth.codegen.env_library import SENV, compiled_env
from auvdepth.control import reference
from auvdepth.control.closed_loop import FAIL_CODES, NONFINITE_MEASUREMENT
from auvdepth.errors import InputError
from auvdepth.scripts.cli import main
from auvdepth.scripts.simulation.env_inputs import env_step_inputs
from auvdepth.scripts.simulation.env_simulate import interpreted_run
from auvdepth.scripts.simulation.environment import load_environment
from auvdepth.scripts.simulation.settings import SimSettings
from auvdepth.scripts.simulation.simulate import simulate

pytestmark = pytest.mark.compiles

LOOPS = ("plain", "environment")
BACKENDS = ("generated", "interpreted")


@pytest.fixture(scope="module")
def constant():
    return reference.resolve("constant")[0]


def _settings(loop, env=None, **kw):
    s = SimSettings(t_final=2.0, **kw)
    if loop == "environment":
        s = dataclasses.replace(s, environment=env or load_environment("calm"))
    return s


@pytest.mark.parametrize("loop", LOOPS)
@pytest.mark.parametrize("backend", BACKENDS)
def test_non_finite_command_stops_both_loops(vehicle, constant, loop, backend):
    r = simulate(vehicle, constant, _settings(loop, gains={"k1": 1e308}), backend=backend)
    assert r.fail_code == 5, (loop, backend, r.fail_code)
    assert math.isfinite(r.fail_time) and r.fail_time <= 2.0
    assert "command" in FAIL_CODES[r.fail_code]


@pytest.mark.parametrize("backend", BACKENDS)
def test_huge_sensor_noise_stops_the_environment_loop(vehicle, constant, backend):
    """sigma = 1e308 (refused by the loader since class 2, so put into the driver's inputs here): the run
    stops at the first reading, not after a silent pass."""
    s = _settings("environment")
    inp = env_step_inputs(vehicle, constant, s)
    for c in range(10):
        inp["senv"][SENV.offset["sigma"] + c] = 1e308
    code, t_fail = _run_inputs(vehicle, constant, backend, inp, s)
    assert code != 0 and "non-finite" in FAIL_CODES[code], (backend, code)
    assert t_fail <= 0.02


def test_the_loader_refuses_the_noise_itself():
    with pytest.raises(InputError, match="noise_m"):
        load_environment("calm").replace("depth_sensor", noise_m=1e308)


def _run_inputs(vehicle, constant, backend, inp, s):
    if backend == "generated":
        out = compiled_env(vehicle, s.controller, s.substeps).run(inp, s.n_steps)
        return out.fail_code, out.fail_time
    return interpreted_run(vehicle, s, inp)[3:]


@pytest.mark.parametrize("backend", BACKENDS)
def test_non_finite_measurement_is_its_own_code(vehicle, constant, backend):
    """An infinite reading (here a bias of inf put straight into the driver's inputs, which no file can
    give) is code 6 in both drivers; a NaN initial state stays code 1 (the state is the cause)."""
    s = _settings("environment")
    inp = env_step_inputs(vehicle, constant, s)
    inp["senv"][SENV.offset["bias"]] = math.inf                   # the depth channel
    assert _run_inputs(vehicle, constant, backend, inp, s) == (NONFINITE_MEASUREMENT, 0.01)
    inp = env_step_inputs(vehicle, constant, s)
    inp["x0"][6] = math.nan
    assert _run_inputs(vehicle, constant, backend, inp, s)[0] == 1


@pytest.mark.parametrize("loop", LOOPS)
@pytest.mark.parametrize("backend", BACKENDS)
def test_envelope_checks_hold_in_both_loops(vehicle, constant, loop, backend):
    # a depth limit just below the start: code 3 at the first step in both loops
    r = simulate(vehicle, constant, _settings(loop, depth_max=-0.05, depth_min=-0.1), backend=backend)
    assert r.fail_code in (3, 4), (loop, backend, r.fail_code)
    r = simulate(vehicle, constant, _settings(loop, pitch_limit_deg=1e-6), backend=backend)
    assert r.fail_code == 2 or (r.fail_code == 0 and np.max(np.abs(r.col("theta"))) <= math.radians(1e-6))


def test_generated_and_interpreted_fail_alike(vehicle, constant):
    s = _settings("environment", gains={"k1": 1e308})
    a, b = simulate(vehicle, constant, s), simulate(vehicle, constant, s, backend="interpreted")
    assert (a.fail_code, a.fail_time, a.t.shape) == (b.fail_code, b.fail_time, b.t.shape)


def test_cli_environment_run_with_huge_gain_exits_1(tmp_path, capsys):
    code = main(["sim", "constant", "--t-final", "2", "--gains", "k1=1e308", "--force", "--environment", "calm",
                 "--json", "--no-plot", "--out", str(tmp_path)])
    doc = json.loads(capsys.readouterr().out)
    assert code == 1
    assert doc["verdict"] == "failed" and "non-finite control command" in doc["failure"], doc


def test_montecarlo_under_an_environment_reports_the_failures(tmp_path, capsys):
    code = main(["montecarlo", "-n", "2", "--t-final", "1", "--gains", "k1=1e308", "--force", "--environment", "calm",
                 "--json", "--no-progress", "--out", str(tmp_path)])
    out = capsys.readouterr()
    assert code == 1, out.err
    doc = json.loads(out.out)
    assert doc["failed"] == 2 and doc["completed"] == 0, doc
    assert list(doc["failures_by_reason"]) == [FAIL_CODES[5]]


def test_both_drivers_read_the_code_through_the_one_header():
    from auvdepth.codegen.sources import FAILURE_HEADER, package_source
    for driver in ("driver.c", "env_driver.c"):
        text = package_source(driver)
        assert f'#include "{FAILURE_HEADER}"' in text and "auv_step_failure(flag, y)" in text
        assert "y[AUV_NY - 1]" not in text.split("*/", 1)[1], driver     # nobody reads the code on their own
