"""The examples under examples/ run and print what they claim (issue 26: the Python API, used as a user would)."""

import pathlib
import re
import subprocess
import sys

import pytest

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"
pytestmark = pytest.mark.compiles


def run_example(name, tmp_path) -> str:
    r = subprocess.run([sys.executable, str(EXAMPLES / name), str(tmp_path)], capture_output=True, text=True,
                       cwd=tmp_path, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    return r.stdout


def number(pattern, text) -> float:
    return float(re.search(pattern, text).group(1))


def test_custom_reference(tmp_path):
    out = run_example("custom_reference.py", tmp_path)
    assert "staircase with backstepping-ndo: 30000 steps" in out
    assert number(r"rms_error_m\s+(\S+)", out) < 0.1 and number(r"max_abs_pitch_deg\s+(\S+)", out) < 70
    assert (tmp_path / "staircase.png").stat().st_size > 10_000 and (tmp_path / "staircase_states.png").exists()


def test_montecarlo_with_custom_spreads(tmp_path):
    out = run_example("montecarlo_custom_spreads.py", tmp_path)
    done, runs = map(int, re.search(r"(\d+) of (\d+) runs completed", out).groups())
    assert runs == 64 and done >= 60
    p50, p95 = number(r"p50 (\S+) m", out), number(r"p95 (\S+) m", out)
    assert 0 < p50 <= p95 < 0.2


@pytest.mark.slow
def test_gain_design_for_a_new_vehicle(tmp_path):
    out = run_example("gain_design_new_vehicle.py", tmp_path)
    assert "AUV2000 with a 7 kg counterweight, shifter 0.03 m/s: 13 candidates" in out
    cost, proto = number(r"cost (\S+)", out), number(r"prototype (\S+)\)", out)
    assert cost <= proto                                     # the search never returns worse than its start
    assert {"k1", "k2", "k3", "theta_max"} <= set(re.findall(r"(\w+) [0-9.]+", out.split("gains: ")[1].split("\n")[0]))
