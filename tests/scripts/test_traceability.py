"""Every run traceable and kept (issue 13): settings recorded with each result, no silent overwrites,
saved runs re-plotted, the uncertain preset's model error, reference jumps reported, exit codes."""

import argparse
import dataclasses
import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest
from auvdepth import __version__
from auvdepth.control import reference as R
from auvdepth.scripts.cli import build_parser, main
from auvdepth.scripts.simulation import provenance
from auvdepth.scripts.simulation.environment import load_environment
from auvdepth.scripts.simulation.saved_run import label, read_run
from auvdepth.scripts.simulation.settings import SimSettings
from auvdepth.scripts.studies.paper.plots import error_unit, wrap_deg
from auvdepth.scripts.studies.speed.bench import targets_met
from numpy.testing import assert_array_equal

pytestmark = pytest.mark.compiles          # compiles C (generated code or the C driver)


@dataclasses.dataclass
class Done:
    returncode: int
    stdout: str
    stderr: str


@pytest.fixture
def auvdepth(capsys):
    """Run the CLI in-process (a subprocess costs seconds of imports each) and capture its output."""
    def run(*args):
        capsys.readouterr()
        code = main([str(a) for a in args])
        out = capsys.readouterr()
        return Done(code, out.out, out.err)
    return run


def help_text(command: str) -> str:
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return " ".join(sub.choices[command].format_help().split())


def test_record_has_every_settings_field_and_only_true_non_defaults(vehicle):
    s = SimSettings(controller="backstepping", t_final=12.0, pitch_torque=1.0, gains={"k1": 2.5})
    rec = provenance.run_record(vehicle, R.composite(), s)
    assert list(rec["settings"]) == [f.name for f in dataclasses.fields(SimSettings)]
    assert rec["settings"]["dt"] == 0.01 and rec["settings"]["x0"] is None          # defaults included
    assert rec["non_default"] == {"controller": "backstepping", "t_final": 12.0, "gains": {"k1": 2.5},
                                  "pitch_torque": 1.0}
    assert rec["resolved"]["gains"] == {"k1": 2.5, "k2": 7.5, "k3": 0.15, "L": 5.0, "U0": vehicle["U0"]}
    assert rec["resolved"]["shifter_speed_m_s"] == vehicle["x_m_rate_max"]
    assert rec["auvdepth_version"] == __version__
    assert len(rec["vehicle"]["sha256"]) == 64 and rec["vehicle"]["path"] == str(vehicle.source)
    h = provenance.settings_hash(rec)
    assert h == provenance.settings_hash(provenance.run_record(vehicle, R.composite(), s))
    other = provenance.run_record(vehicle, R.composite(), dataclasses.replace(s, pitch_torque=1.5))
    assert provenance.settings_hash(other) != h
    assert "pitch_torque=1" in provenance.subtitle(rec) and "dt=" not in provenance.subtitle(rec)


def test_no_silent_overwrite_and_idempotent_rerun(auvdepth, tmp_path):
    a = json.loads(auvdepth("sim", "uncertain", "--t-final", "5", "--no-plot", "--json", "--out", str(tmp_path)).stdout)
    b = json.loads(auvdepth("sim", "uncertain", "--t-final", "5", "--pitch-torque", "1", "--no-plot", "--json",
                            "--out", str(tmp_path)).stdout)
    assert a["timeseries_csv"] != b["timeseries_csv"]
    again = auvdepth("sim", "uncertain", "--t-final", "5", "--no-plot", "--json", "--out", str(tmp_path))
    assert json.loads(again.stdout)["timeseries_csv"] == a["timeseries_csv"]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        p.rsplit("/", 1)[1] for p in (a["timeseries_csv"], b["timeseries_csv"]))
    named = auvdepth("sim", "constant", "--t-final", "2", "--no-plot", "--name", "mine", "--out", str(tmp_path))
    assert named.returncode == 0 and (tmp_path / "mine.csv").is_file()


def test_uncertain_preset_has_the_model_error_unless_overridden(auvdepth, tmp_path):
    def settings(*extra):
        r = auvdepth("sim", "uncertain", "--t-final", "2", "--no-plot", "--json", "--out", str(tmp_path), *extra)
        return json.loads(r.stdout)["settings"]["settings"]
    assert (settings()["fq_scale"], settings()["gq_scale"]) == (1.35, 0.65)
    assert (settings("--uncertainty", "0")["fq_scale"], settings("--uncertainty", "0")["gq_scale"]) == (1.0, 1.0)
    assert settings("--fq-scale", "1.2")["fq_scale"] == 1.2 and settings("--fq-scale", "1.2")["gq_scale"] == 1.0
    assert "0.35" in help_text("sim") and "--uncertainty 0 for the nominal case" in help_text("sim")


def test_csv_head_round_trips_and_plot_overlays(auvdepth, tmp_path):
    r = auvdepth("sim", "composite", "--t-final", "20", "--gains", "k1=2.5", "--json", "--no-plot", "--out",
                 str(tmp_path))
    out = json.loads(r.stdout)
    res, rec = read_run(out["timeseries_csv"])
    assert rec == out["settings"]
    assert res.settings == SimSettings(t_final=20.0, gains={"k1": 2.5}) and res.reference == R.composite()
    data = np.loadtxt(out["timeseries_csv"], delimiter=",", comments="#", skiprows=5)
    assert_array_equal(res.t, data[:, 0]) and len(res.t) == 2000
    r2 = auvdepth("sim", "composite", "--t-final", "20", "--controller", "backstepping", "--json", "--no-plot",
                  "--out", str(tmp_path))
    png = tmp_path / "cmp.png"
    p = auvdepth("plot", out["timeseries_csv"], json.loads(r2.stdout)["timeseries_csv"], "--out", str(png))
    assert p.returncode == 0, p.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and (tmp_path / "cmp_states.png").is_file()


def test_plot_labels_name_what_differs():
    base = {"settings": {"controller": "backstepping-ndo", "dt": 0.01, "pitch_torque": 0.0},
            "reference": {"name": "composite"}, "non_default": {}}
    other = {**base, "settings": {**base["settings"], "pitch_torque": 1.0}, "non_default": {"pitch_torque": 1.0}}
    assert label(base, [other]) == "backstepping-ndo, pitch_torque=0"
    assert label(other, [base]) == "backstepping-ndo, pitch_torque=1"
    assert label(other) == "backstepping-ndo, pitch_torque=1"


@pytest.mark.parametrize("args,needles", [
    (["sim", "saved.csv"], ["saved run", "auvdepth plot saved.csv"]),
    (["plot", "/nonexistent/run.csv"], ["saved run not found"]),
    (["sim", "--from-montecarlo", "x_runs.csv"], ["--from-montecarlo FILE and --run K go together"]),
    (["sim", "constant", "--name", "../up"], ["--name '../up' must be a plain file name stem"]),
])
def test_bad_input_one_line(auvdepth, args, needles):
    r = auvdepth(*args)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert all(n in r.stderr for n in needles), r.stderr


def test_plot_refuses_a_csv_without_record(auvdepth, tmp_path):
    f = tmp_path / "other.csv"
    f.write_text("t,z\n0,1\n")
    r = auvdepth("plot", str(f))
    assert r.returncode == 2 and "only CSV files written by `auvdepth sim`" in r.stderr


def test_reference_jump_warned_in_one_line_and_listed(auvdepth, tmp_path):
    ref = tmp_path / "jump.toml"
    ref.write_text('[[segment]]\nt_start = 0\nt_end = 10\nkind = "constant"\ndepth = 5\n'
                   '[[segment]]\nt_start = 10\nkind = "ramp"\ndepth = 8\nrate = 0.1\n')
    r = auvdepth("sim", str(ref), "--t-final", "20", "--no-plot", "--json", "--out", str(tmp_path))
    warn = [ln for ln in r.stderr.splitlines() if "jumps" in ln]
    assert len(warn) == 1 and "t = 10 s" in warn[0] and "5 m to 8 m" in warn[0]
    d = json.loads(r.stdout)["reference_discontinuities"]
    assert [(j["t"], round(j["jump_m"], 9)) for j in d["jumps"]] == [(10.0, 3.0)]
    assert [(k["t"], k["z_d_dot_after_m_s"]) for k in d["kinks"]] == [(10.0, 0.1)]


def test_guide_example_reference_is_continuous(tmp_path):
    text = (pathlib.Path(__file__).resolve().parents[2] / "docs" / "guide" / "my-reference.md").read_text()
    block = text.split("```toml\n", 1)[1].split("```", 1)[0]
    f = tmp_path / "example.toml"
    f.write_text(block)
    ref = R.load_reference(f)
    d = R.discontinuities(ref)
    assert d["jumps"] == [] and len(ref.rows) == 3
    z, zdot = ref.evaluate(np.array([np.nextafter(120.0, 0), 120.0]))[:2]
    assert abs(z[1] - z[0]) < 1e-5 and abs(zdot[1] - zdot[0]) < 1e-5     # ramp and cosine meet smoothly


def test_version_and_exit_codes_in_help():
    r = subprocess.run([sys.executable, "-m", "auvdepth", "--version"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip() == f"auvdepth {__version__}"
    assert "Exit codes: 0 success" in " ".join(build_parser().format_help().split())
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for cmd in sub.choices:
        text = help_text(cmd)
        assert "Exit codes: 0 success" in text and "2 bad input" in text, cmd
    mc = help_text("montecarlo")
    for needle in ("(default 1)", "(default composite)", "default ./out", "--allow-failures", "without the NDO"):
        assert needle in mc, needle


def test_check_gains_from_run_composite_fails_eq37_exit_1(capsys):
    code = main(["check-gains", "--from-run", "composite", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert out["from_run"]["eq37"]["holds"] is False                 # README: violated from t = 30 s
    assert code == 1 and out["verdict"] == "failed: eq. 37 along the run"


def test_plot_helpers_units_and_yaw_wrap():
    assert error_unit(0.004) == (1000.0, "mm") and error_unit(0.3) == (100.0, "cm") and error_unit(12.0) == (1.0, "m")
    y, jumps = wrap_deg(np.radians([170.0, 179.0, 181.0, 190.0, -200.0]))
    assert list(jumps) == [1, 3] and np.isnan(y[2]) and np.isnan(y[5])
    np.testing.assert_allclose(y[~np.isnan(y)], [170.0, 179.0, -179.0, -170.0, 160.0])


def test_bench_targets_met_scaled_to_1000_runs_on_2_cores():
    r = {"whole_run_speedup": 50.0, "whole_run_step_us": 0.6, "scenario_ms": 12.0, "batch_wall_s": 3.0,
         "batch_runs": 500, "batch_threads": 2}
    met = targets_met(r)
    assert met["whole_run_speedup"]["met"] and not met["whole_run_step_us"]["met"] and met["scenario_ms"]["met"]
    assert met["batch_1000_runs_s_on_2_cores"]["measured"] == 6.0 and met["batch_1000_runs_s_on_2_cores"]["met"]


def test_environment_run_recorded_and_read_back(auvdepth, tmp_path):
    r = auvdepth("sim", "constant", "--environment", "realistic", "--seed", "3", "--t-final", "3", "--no-plot",
                 "--json", "--out", tmp_path)
    out = json.loads(r.stdout)
    rec = out["settings"]["settings"]
    assert rec["seed"] == 3 and rec["environment"]["name"] == "realistic"
    assert rec["environment"]["shifter"]["stuck_at_s"] == "inf"              # strict JSON: inf as a string
    res, _ = read_run(out["timeseries_csv"])
    assert res.settings.environment == dataclasses.replace(load_environment("realistic"),
                                                           source=res.settings.environment.source)
    assert res.settings.seed == 3 and "z_meas" in res.output_names
