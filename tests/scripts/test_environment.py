"""Environment files: presets load; every kind of bad file is one clear InputError line."""

import dataclasses
import pathlib
import tomllib

import pytest
from auvdepth.control import reference
from auvdepth.errors import InputError
from auvdepth.scripts.simulation.env_inputs import env_step_inputs
from auvdepth.scripts.simulation.environment import OPTIONAL_SECTIONS, PRESETS, SCHEMA, load_environment, preset_path
from auvdepth.scripts.simulation.settings import SimSettings


def _write(tmp_path, text):
    path = tmp_path / "env.toml"
    path.write_text(text)
    return path


def _realistic_text():
    return preset_path("realistic").read_text()


@pytest.mark.parametrize("name", PRESETS)
def test_presets_load_with_every_key(name):
    env = load_environment(name)
    for section, keys in SCHEMA.items():
        assert set(getattr(env, section)) == set(keys)


def test_realistic_values_have_a_source_comment():
    for line in _realistic_text().splitlines():
        if "=" in line and not line.lstrip().startswith("#"):
            assert "#" in line, f"no source comment: {line}"


@pytest.mark.parametrize("edit,needles", [
    (lambda t: t.replace("noise_m = 0.01", "noise_cm = 1"), ["unknown key 'depth_sensor.noise_cm'", "noise_m"]),
    (lambda t: t.replace("[dvl]", "[dvll]"), ["unknown section [dvll]", "dvl"]),
    (lambda t: t.replace("bias_m = 0.05", ""), ["missing key(s) depth_sensor.bias_m"]),
    (lambda t: t.replace("rate_hz = 10.0", 'rate_hz = "fast"'), ["'depth_sensor.rate_hz'", "must be a number"]),
    (lambda t: t.replace("rate_hz = 10.0", "rate_hz = 0"), ["'depth_sensor.rate_hz'", "must be >= 1e-06"]),
    (lambda t: t.replace("noise_m = 0.01", "noise_m = -0.01"), ["'depth_sensor.noise_m'", "must be >= 0"]),
    (lambda t: t.replace("noise_m = 0.01", "noise_m = nan"), ["'depth_sensor.noise_m'", "finite"]),
    (lambda t: t.replace("dropout = 0.05", "dropout = 1.5"), ["'dvl.dropout'", "<= 1"]),
    (lambda t: t.replace("compute_delay = true", "compute_delay = 1"), ["'control.compute_delay'", "true or false"]),
    (lambda t: t.replace("velocity_m_s = [0.2, 0.1, 0.0]", "velocity_m_s = [0.2, 0.1]"), ["'current.velocity_m_s'", "3 numbers"]),
    (lambda t: t.replace("period_s = 0.05", "period_s = 0.05\nperiod_s = 1"), ["TOML syntax error"]),
])
def test_bad_files_are_one_line_errors(tmp_path, edit, needles):
    path = _write(tmp_path, edit(_realistic_text()))
    with pytest.raises(InputError) as err:
        load_environment(path)
    msg = str(err.value)
    assert "\n" not in msg and str(path) in msg
    for n in needles:
        assert n in msg, (n, msg)


def test_missing_section_and_unknown_name(tmp_path):
    text = _realistic_text()
    cut = text[:text.index("[current]")]
    with pytest.raises(InputError, match=r"missing section\(s\) \[current\]"):
        load_environment(_write(tmp_path, cut))
    with pytest.raises(InputError, match="neither a preset"):
        load_environment("stormy")


def test_inf_only_where_documented(tmp_path):
    env = load_environment("realistic")
    assert env.shifter["stuck_at_s"] == float("inf")
    with pytest.raises(InputError, match="finite"):
        load_environment(_write(tmp_path, _realistic_text().replace("deadband_m = 0.0005", "deadband_m = inf")))


@pytest.mark.parametrize("section,key,value,needle", [
    ("control", "period_s", 0.033, "[control] period_s = 0.033 s is not a whole number of plant steps"),
    ("depth_sensor", "rate_hz", 3.0, "[depth_sensor] 1 / rate_hz"),
    ("dvl", "delay_s", 0.015, "[dvl] delay_s"),
    ("dvl", "delay_s", 20.0, "more than 1024 plant steps"),
    ("control", "period_s", 0.3, "L T = 1.5 >= 1"),
])
def test_timing_must_fit_the_plant_step(vehicle, section, key, value, needle):
    env = load_environment("realistic").replace(section, **{key: value})
    ref, _ = reference.resolve("constant")
    with pytest.raises(InputError) as err:
        env_step_inputs(vehicle, ref, SimSettings(t_final=10.0, environment=env))
    assert needle in str(err.value)


def test_seed_must_be_a_non_negative_integer():
    with pytest.raises(InputError, match="--seed"):
        SimSettings(seed=-1)
    with pytest.raises(InputError, match="--seed"):
        dataclasses.replace(SimSettings(), seed=1.5)


def test_schema_matches_the_preset_files():
    for name in PRESETS:
        data = tomllib.loads(pathlib.Path(preset_path(name)).read_text())
        assert set(SCHEMA) - set(OPTIONAL_SECTIONS) <= set(data) <= set(SCHEMA)
