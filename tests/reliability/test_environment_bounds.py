"""Issue 25 class 2: the environment loader bounds every value against what a run can represent.

A delay or period of 1e308, a rate of 1e-310, a 400-digit integer, a resolution of 1e-320 or a noise of
1e308 is refused as one line (exit 2) by every command that reads an environment (sim, montecarlo,
export), never an OverflowError traceback or a silent pass.
"""

import re

import pytest
from auvdepth.errors import InputError
from auvdepth.scripts.cli import main
from auvdepth.scripts.simulation.environment import load_environment, preset_path

HUGE_INT = "9" * 400

EDITS = {
    "delay 1e308": ("depth_sensor", "delay_s", "1e308"),
    "period 1e308": ("control", "period_s", "1e308"),
    "rate 1e-310": ("imu", "rate_hz", "1e-310"),
    "rate 1e308": ("dvl", "rate_hz", "1e308"),
    "400-digit integer": ("depth_sensor", "bias_m", HUGE_INT),
    "400-digit delay": ("dvl", "delay_s", HUGE_INT),
    "resolution 1e-320": ("depth_sensor", "resolution_m", "1e-320"),
    "resolution 1e308": ("dvl", "resolution_m_s", "1e308"),
    "noise 1e308": ("depth_sensor", "noise_m", "1e308"),
    "rate noise 1e308": ("imu", "rate_noise_deg_s", "1e308"),
    "tau 1e-320": ("current", "gauss_markov_tau_s", "1e-320"),
    "stuck 1e308 is fine": None,
    "shifter resolution 1e-320": ("shifter", "resolution_m", "1e-320"),
    "shifter rate 1e308": ("shifter", "rate_max_m_s", "1e308"),
    "propeller tau 1e308": ("propeller", "time_constant_s", "1e308"),
}


def _edited(tmp_path, section, key, value):
    text = preset_path("calm").read_text()
    out, in_section = [], None
    for line in text.splitlines():
        m = re.match(r"\[(\w+)\]", line)
        if m:
            in_section = m.group(1)
        if in_section == section and re.match(rf"{key}\s*=", line):
            line = f"{key} = {value}"
        out.append(line)
    path = tmp_path / "env.toml"
    path.write_text("\n".join(out) + "\n")
    return path


def _one_line(capsys, code):
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


CASES = [k for k, v in EDITS.items() if v is not None]


@pytest.mark.parametrize("case", CASES)
def test_sim_refuses_unrepresentable_values(tmp_path, capsys, case):
    section, key, value = EDITS[case]
    path = _edited(tmp_path, section, key, value)
    code = main(["sim", "constant", "--environment", str(path), "--t-final", "1", "--no-plot", "--out",
                 str(tmp_path / "o")])
    assert key in _one_line(capsys, code)


@pytest.mark.parametrize("case", ["delay 1e308", "rate 1e-310", "400-digit integer", "resolution 1e-320",
                                  "noise 1e308"])
def test_montecarlo_and_export_refuse_them_too(tmp_path, capsys, case):
    section, key, value = EDITS[case]
    path = _edited(tmp_path, section, key, value)
    code = main(["montecarlo", "-n", "2", "--t-final", "1", "--environment", str(path), "--no-progress",
                 "--out", str(tmp_path / "mc")])
    assert key in _one_line(capsys, code)
    code = main(["export", "--with-test", "--test-seconds", "1", "--environment", str(path),
                 "--out", str(tmp_path / "ex")])
    assert key in _one_line(capsys, code)


def test_the_loader_itself_refuses_a_huge_integer(tmp_path):
    with pytest.raises(InputError, match="bias_m"):
        load_environment(_edited(tmp_path, "depth_sensor", "bias_m", HUGE_INT))


def test_realistic_values_still_load(tmp_path):
    env = load_environment(_edited(tmp_path, "shifter", "stuck_at_s", "1e308"))
    assert env.shifter["stuck_at_s"] == 1e308
    assert load_environment("realistic").name == "realistic"


#: Periods and delays within every bound of the loader and the ring, but longer than a 1 s run (a 2 s control
#: period with a law without the NDO, whose discrete observer would refuse it first).
LONGER_THAN_THE_RUN = {"control period 2 s": ("control", "period_s", "2.0"),
                       "DVL every 2 s": ("dvl", "rate_hz", "0.5"),
                       "depth delay 2 s": ("depth_sensor", "delay_s", "2.0")}


@pytest.mark.parametrize("case", sorted(LONGER_THAN_THE_RUN))
def test_periods_and_delays_longer_than_the_run_are_refused(tmp_path, capsys, case):
    """Issue 25 class 2: periods are bounded against t_final too, not only against dt: a law run once, or a
    sensor whose first reading comes after the end, is not the run the file describes."""
    section, key, value = LONGER_THAN_THE_RUN[case]
    path = _edited(tmp_path, section, key, value)
    law = ["--controller", "backstepping"]
    for argv in (["sim", "constant", "--no-plot", "--out", str(tmp_path / "o")],
                 ["montecarlo", "-n", "2", "--no-progress", "--out", str(tmp_path / "mc")]):
        code = main([*argv, *law, "--environment", str(path), "--t-final", "1"])
        err = _one_line(capsys, code)
        assert key in err and "--t-final" in err, err
    assert main(["sim", "constant", "--no-plot", "--json", "--out", str(tmp_path / "o"), *law, "--environment",
                 str(path), "--t-final", "2.5"]) == 0                    # the same file, a run long enough
    capsys.readouterr()
