"""``sim --environment``: reproducible by seed, generated = interpreted, bad environments are one line."""

import json
import pathlib
import subprocess
import sys

import pytest
from auvdepth.scripts.simulation.environment import preset_path

pytestmark = pytest.mark.compiles


def auvdepth(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "auvdepth", *args], capture_output=True, text=True, cwd=cwd)


def _sim(tmp_path, name, *extra):
    out = tmp_path / name
    r = auvdepth("sim", "composite", "--environment", "realistic", "--t-final", "70", "--json", "--no-plot",
                 "--out", str(out), *extra)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    return doc, pathlib.Path(doc["timeseries_csv"]).read_bytes()       # named with the settings' hash (issue 13)


def test_seeded_runs_repeat_differ_and_match_the_interpreted_path(tmp_path):
    a, csv_a = _sim(tmp_path, "a", "--seed", "1")
    b, csv_b = _sim(tmp_path, "b", "--seed", "1")
    c, _ = _sim(tmp_path, "c", "--seed", "2")
    i, _ = _sim(tmp_path, "i", "--seed", "1", "--interpreted")
    assert a["metrics"] == b["metrics"] and csv_a == csv_b
    assert a["metrics"]["rms_error_m"] != c["metrics"]["rms_error_m"]
    assert a["environment"] == "realistic" and a["seed"] == 1
    for k, v in a["metrics"].items():
        assert (v is None and i["metrics"][k] is None) or abs(v - i["metrics"][k]) <= 1e-9 * max(1.0, abs(v)), k
    header = next(ln for ln in csv_a.decode().splitlines() if not ln.startswith("#"))
    assert "z_meas [m]" in header and "q_meas [rad/s]" in header


@pytest.mark.parametrize("text_edit,needles", [
    (lambda t: t.replace("noise_m = 0.01", "noise_cm = 1"), ["unknown key 'depth_sensor.noise_cm'", "did you mean 'noise_m'"]),
    (lambda t: t.replace("period_s = 0.05", "period_s = 0.033"), ["[control] period_s = 0.033 s is not a whole number"]),
])
def test_bad_environment_file_is_one_line(tmp_path, text_edit, needles):
    path = tmp_path / "env.toml"
    path.write_text(text_edit(preset_path("realistic").read_text()))
    r = auvdepth("sim", "constant", "--environment", str(path), "--t-final", "5", "--no-plot", "--out", str(tmp_path))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    for n in needles:
        assert n in r.stderr, (n, r.stderr)


@pytest.mark.parametrize("args,needle", [
    (["--environment", "stormy"], "neither a preset"),
    (["--environment", "realistic", "--seed", "-3"], "--seed must be a non-negative integer"),
])
def test_bad_environment_options(tmp_path, args, needle):
    r = auvdepth("sim", "constant", *args, "--t-final", "5", "--no-plot", "--out", str(tmp_path))
    assert r.returncode == 2 and needle in r.stderr and len(r.stderr.strip().splitlines()) == 1
