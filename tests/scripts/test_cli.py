"""The command line: bad input is one line on stderr and exit code 2; good input gives the documented JSON."""

import json
import pathlib
import subprocess
import sys

import pytest
from auvdepth.control.closed_loop import OUTPUT_NAMES
from auvdepth.model import STATE_NAMES

pytestmark = pytest.mark.compiles          # compiles C (generated code or the C driver)


def auvdepth(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "auvdepth", *args], capture_output=True, text=True, cwd=cwd)


def assert_one_line_error(r, *needles):
    assert r.returncode == 2, (r.returncode, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr
    for n in needles:
        assert n in lines[0], (n, lines[0])


@pytest.mark.parametrize("args,needles", [
    (["sim", "nowhere"], ["unknown scenario 'nowhere'", "composite"]),
    (["sim", "constant", "--controller", "mpc"], ["unknown controller 'mpc'", "los-pid"]),
    (["sim", "constant", "--bogus-option"], ["unrecognized arguments: --bogus-option"]),
    (["sim", "constant", "--dt", "0"], ["--dt must be a positive number"]),
    (["sim", "constant", "--dt", "-0.01"], ["--dt must be a positive number"]),
    (["sim", "constant", "--t-final", "0"], ["--t-final must be a positive number"]),
    (["sim", "constant", "--dt", "0.5"], ["beyond the stable step of RK4", "--substeps"]),
    (["sim", "constant", "--dt", "abc"], ["invalid float value"]),
    (["sim", "constant", "--gains", "k1"], ["must look like name=value"]),
    (["sim", "constant", "--gains", "k7=1"], ["unknown gain 'k7'"]),
    (["sim", "constant", "--x0", "1,2,3"], ["--x0 needs 12 finite numbers"]),
    (["sim", "constant", "--uncertainty", "1.5"], ["--uncertainty 1.5 must be in [0, 1)"]),
    (["sim", "constant", "--fq-scale", "-1"], ["--fq-scale must be a positive factor"]),
    (["sim", "constant", "--x-m0", "0.5"], ["outside the counterweight travel"]),
    (["sim", "constant", "--depth-max", "10"], ["deeper than --depth-max 10 m"]),
    (["sim"], ["give a SCENARIO"]),
    (["sim", "constant", "--substeps", "0"], ["--substeps must be a positive integer"]),
    (["sim", "constant", "--gains", "L=300"], ["NDO gain L = 300", "L dt = 3"]),
    (["sim", "constant", "--pitch-limit", "95"], ["--pitch-limit 95 must be between 0 and 90"]),
    (["sim", "--open-loop", "--t-final", "0.001"], ["is 0 steps"]),
    (["sim", "--open-loop", "--dt", "5"], ["beyond the stable step of RK4"]),
    (["montecarlo", "--seed", "-1"], ["--seed must be a non-negative integer"]),
    (["montecarlo", "-n", "1000000000"], ["number of runs from 1 to"]),
    (["bench", "--batch-runs", "1000000000"], ["--batch-runs must be from 1 to"]),
    (["sim", "constant", "--t-final", "1e7"], ["GB of time series", "--decimate"]),
    (["sim", "constant", "--decimate", "0"], ["--decimate must be a positive integer"]),
    (["nosuchcommand"], ["invalid choice: 'nosuchcommand'"]),
    (["trim", "--speed", "0"], ["--speed must be a positive number"]),
    (["params", "--vehicle", "/nonexistent/v.toml"], ["vehicle file not found"]),
])
def test_bad_input_exit_2_one_line(args, needles):
    assert_one_line_error(auvdepth(*args), *needles)


@pytest.mark.parametrize("body,needle", [
    ('[[segment]]\nt_start = 0\nt_end = 10\nkind = "constant"\ndepth = 5\n'
     '[[segment]]\nt_start = 12\nkind = "constant"\ndepth = 6\n', "gap between"),
    ('[[segment]]\nt_start = 0\nt_end = 10\nkind = "constant"\ndepth = 5\n'
     '[[segment]]\nt_start = 8\nkind = "constant"\ndepth = 6\n', "overlaps the previous segment"),
    ('[[segment]]\nt_start = 0\nkind = "constant"\ndepth = -2\n', "above the surface"),
])
def test_bad_reference_file(tmp_path, body, needle):
    p = tmp_path / "ref.toml"
    p.write_text(body)
    assert_one_line_error(auvdepth("sim", str(p), "--out", str(tmp_path)), needle, str(p))


def test_out_is_a_file(tmp_path):
    f = tmp_path / "afile"
    f.write_text("x")
    assert_one_line_error(auvdepth("sim", "constant", "--out", str(f), "--t-final", "1"), "not a folder")


def test_sim_json_and_csv(tmp_path):
    r = auvdepth("sim", "constant", "--t-final", "30", "--interpreted", "--json", "--no-plot", "--full-output", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert {"scenario", "controller", "vehicle", "dt_s", "t_final_s", "metrics", "timeseries_csv"} <= set(out)
    assert set(out["metrics"]) == {"settling_time_s", "overshoot_m", "rms_error_m", "max_abs_error_m",
                                   "steady_state_error_m", "max_abs_pitch_deg", "max_abs_roll_deg",
                                   "saturation_time_s"}
    assert out["scenario"] == "constant" and out["dt_s"] == 0.01 and out["t_final_s"] == 30.0
    lines = [ln for ln in pathlib.Path(out["timeseries_csv"]).read_text().splitlines() if not ln.startswith("#")]
    header = lines[0].split(",")
    assert header[0] == "t [s]" and header[3] == "z [m]" and "x_m [m]" in header and "d_hat [rad/s^2]" in header
    assert len(header) == 1 + len(STATE_NAMES) + len(OUTPUT_NAMES)
    assert len(lines) == 1 + 3000
    last = [float(v) for v in lines[-1].split(",")]
    assert abs(last[0] - 29.99) < 1e-9
    # the vehicle dives towards 20 m in 30 s
    assert 5 < last[3] < 25


def test_open_loop_demo(tmp_path):
    r = auvdepth("sim", "--open-loop", "--json", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["t_final_s"] == 60.0
    assert out["final_state"]["z"] > 5 and out["final_state"]["theta"] < -0.2   # counterweight forward: dives
    png = pathlib.Path(out["figure_png"]).read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


def test_trim_json():
    r = auvdepth("trim", "--json")
    assert r.returncode == 0
    t = json.loads(r.stdout)
    assert t["residual"] < 1e-10 and abs(t["speed"] - 1.28) < 1e-12 and 20 < t["n"] < 30


def test_guard_and_assumption_warnings_reported(tmp_path):
    """A counterweight with far more authority pitches past 70 deg towards 90: the g_q guard acts, and
    both the guard and the Assumption 3 violation are reported."""
    from auvdepth.model import default_vehicle_path
    text = default_vehicle_path().read_text()
    for old, new in (("m_m = 5.0 ", "m_m = 15.0 "), ("m_h = 25.4791 ", "m_h = 15.4791 "),
                     ("x_m_min = -0.20 ", "x_m_min = -0.30 "), ("x_m_max = 0.20 ", "x_m_max = 0.30 ")):
        assert old in text
        text = text.replace(old, new)
    veh = tmp_path / "strong.toml"
    veh.write_text(text)
    r = auvdepth("sim", "constant", "--vehicle", str(veh), "--pitch-limit", "89", "--t-final", "40", "--json",
                 "--no-plot", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["extra_metrics"]["guard_time_s"] > 0 and out["extra_metrics"]["pitch_over_70deg_s"] > 0
    assert "guard of eq. 26 acted" in r.stderr and "Assumption 3" in r.stderr


def test_gains_violating_eq34_refused_unless_force(tmp_path):
    r = auvdepth("sim", "constant", "--gains", "k3=0.04", "--t-final", "2", "--no-plot", "--out", str(tmp_path))
    assert_one_line_error(r, "violate eq. 34", "(34.3)", "--force")
    r = auvdepth("sim", "constant", "--gains", "k3=0.04", "--t-final", "2", "--no-plot", "--force",
                 "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert "warning: the gains violate eq. 34" in r.stderr and "(34.3)" in r.stderr


def test_missing_compiler_is_one_line_naming_cc(tmp_path):
    import os
    env = dict(os.environ, CC="no-such-compiler-xyz", AUVDEPTH_BUILD_DIR=str(tmp_path / "cache"))
    r = subprocess.run([sys.executable, "-m", "auvdepth", "sim", "constant", "--t-final", "1", "--no-plot",
                        "--out", str(tmp_path)], capture_output=True, text=True, env=env)
    assert_one_line_error(r, "no-such-compiler-xyz", "not found", "CC=")
