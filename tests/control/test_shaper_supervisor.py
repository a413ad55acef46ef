"""The reference shaper (a table the vehicle can fly) and the depth envelope's supervisor."""

import math
import subprocess
import sys

import numpy as np
import pytest
from auvdepth.control import shaper, supervisor
from auvdepth.control.closed_loop import FAIL_CODES, OUTPUT_NAMES, closed_loop_step
from auvdepth.control.gains import RATE_LAW
from auvdepth.control.reference import Reference, composite, constant
from auvdepth.errors import InputError
from auvdepth.model import load_vehicle
from auvdepth.model.dynamics import IX
from auvdepth.scripts.simulation.settings import SimSettings, step_inputs


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle()


@pytest.fixture(scope="module")
def limits(vehicle):
    return shaper.shaper_limits(vehicle, 0.02)


def _profile(ref, t):
    z, v = ref.evaluate(t)[:2]
    return z, v


def test_limits_follow_the_vehicle_and_the_shifter(vehicle, limits):
    assert limits.v_max == pytest.approx(vehicle["U0"] * math.sin(limits.theta_max))
    faster = shaper.shaper_limits(vehicle, 0.05)
    assert faster.a_max == pytest.approx(limits.a_max * 2.5)           # proportional to the shifter speed
    assert "m/s^2" in limits.describe() and "\n" not in limits.describe()


@pytest.mark.parametrize("ref", [composite(), constant(2.0),
                                 Reference("ramp", ((0.0, 0.0, 0.5, 0, 0, 0), (40.0, 20.0, 0.0, 0, 0, 0)))])
def test_shaped_reference_is_continuous_and_within_its_limits(ref, limits):
    shaped = shaper.shape_reference(ref, limits, 0.0)
    t = np.linspace(0, 300, 300_001)
    z, v = _profile(shaped, t)
    acc = np.gradient(v, t)
    assert np.abs(np.diff(z)).max() < 1e-3                                   # no step left
    assert np.abs(v).max() <= limits.v_max * (1 + 1e-9)
    assert np.abs(acc[np.abs(np.diff(v, prepend=v[0])) < 1e-3]).max() <= limits.a_max * 1.01
    z_raw, _ = _profile(ref, t)
    assert abs(z[-1] - z_raw[-1]) < 0.05                                     # it arrives where the raw one does


def test_a_step_becomes_an_s_curve_from_the_start_depth(limits):
    shaped = shaper.shape_reference(constant(2.0), limits, 0.0)
    t = np.linspace(0, 200, 20_001)
    z, _ = _profile(shaped, t)
    assert z[0] == pytest.approx(0.0, abs=1e-12) and z.max() <= 2.0 + 1e-9   # never past the target
    assert z[-1] == pytest.approx(2.0, abs=1e-9)


def test_a_ramp_faster_than_the_sink_rate_is_refused(limits):
    fast = Reference("fast", ((0.0, 0.0, 2.0, 0, 0, 0), (10.0, 20.0, 0.0, 0, 0, 0)))
    with pytest.raises(InputError, match="faster than the sink-rate limit"):
        shaper.shape_reference(fast, limits, 0.0)


def _step_once(vehicle, settings, x):
    f = closed_loop_step(vehicle, RATE_LAW)
    inp = step_inputs(vehicle, constant(0.5), settings)
    _, _, y = f(x, inp["xc0"], 0.0, inp["ref"], inp["gains"], inp["unc"], inp["dist"], inp["p"], inp["opts"])
    return np.array(y).ravel()


def _rising_near_the_surface():
    x = np.zeros(12)
    x[IX["z"]], x[IX["theta"]], x[IX["u"]] = 1.0, math.radians(30), 1.28    # nose up at 30 deg: rising 0.64 m/s
    return x


def test_supervisor_levels_a_vehicle_rising_toward_the_surface(vehicle):
    off = SimSettings(controller=RATE_LAW)
    on = SimSettings(controller=RATE_LAW, envelope=(0.5, 100.0))
    x = _rising_near_the_surface()
    y_off, y_on = _step_once(vehicle, off, x), _step_once(vehicle, on, x)
    i_flag, i_cmd = OUTPUT_NAMES.index("supervisor"), OUTPUT_NAMES.index("x_m_cmd")
    assert y_off[i_flag] == 0 and y_on[i_flag] == 1
    level = supervisor.level_counterweight(vehicle.params)
    assert y_on[i_cmd] == max(y_off[i_cmd], level)       # never nose-up of level while it acts


def test_supervisor_is_idle_deep_in_the_envelope(vehicle):
    x = _rising_near_the_surface()
    x[IX["z"]] = 30.0
    y = _step_once(vehicle, SimSettings(controller=RATE_LAW, envelope=(0.5, 100.0)), x)
    assert y[OUTPUT_NAMES.index("supervisor")] == 0


def test_supervisor_pitches_up_before_z_max(vehicle):
    x = _rising_near_the_surface()
    x[IX["z"]], x[IX["theta"]] = 39.5, math.radians(-30)                      # diving at 0.64 m/s
    y = _step_once(vehicle, SimSettings(controller=RATE_LAW, envelope=(0.5, 40.0)), x)
    assert y[OUTPUT_NAMES.index("supervisor")] == -1
    y_off = _step_once(vehicle, SimSettings(controller=RATE_LAW), x)
    cmd = OUTPUT_NAMES.index("x_m_cmd")
    assert y[cmd] == min(y_off[cmd], supervisor.level_counterweight(vehicle.params))


def test_envelope_needs_z_min_below_z_max():
    with pytest.raises(InputError, match="z_min < z_max"):
        SimSettings(envelope=(5.0, 2.0))


def test_broached_is_its_own_failure_code():
    assert FAIL_CODES[4].startswith("broached")
    assert sum(v.startswith("broached") for v in FAIL_CODES.values()) == 1


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "auvdepth", *args], capture_output=True, text=True, timeout=300)


def test_sim_refuses_a_reference_shallower_than_z_min_in_one_line(tmp_path):
    ref = tmp_path / "up.toml"
    ref.write_text('[[segment]]\nt_start = 0\nkind = "constant"\ndepth = 0.2\n')
    r = _cli("sim", str(ref), "--z-min", "0.5", "--out", str(tmp_path))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "shallower than the envelope's z_min = 0.5 m" in lines[0]
