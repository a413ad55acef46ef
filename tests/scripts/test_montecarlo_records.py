"""Monte Carlo per-run records (issue 13): the table, one run rerun alone, failures and Ctrl-C."""

import csv
import json
import os
import pathlib
import signal
import subprocess
import sys

import numpy as np
import pytest
from auvdepth.control import reference as R
from auvdepth.model import PARAM_NAMES, load_vehicle
from auvdepth.scripts.cli import cmd_montecarlo, main
from auvdepth.scripts.simulation.settings import SimSettings
from auvdepth.scripts.studies.robustness.cluster import Progress
from auvdepth.scripts.studies.robustness.montecarlo import PERTURBED, MonteCarloSpec, draw_samples, run_montecarlo

pytestmark = pytest.mark.compiles          # compiles C (generated code or the C driver)


def _rows(path):
    return list(csv.DictReader(ln for ln in pathlib.Path(path).read_text().splitlines() if not ln.startswith("#")))


@pytest.fixture(scope="module")
def failing_study(tmp_path_factory):
    """A study where some plants are far too heavy or buoyant: some runs fail."""
    out = tmp_path_factory.mktemp("mc")
    args = ["montecarlo", "-n", "6", "--seed", "1", "--scenario", "constant", "--t-final", "60",
            "--buoyancy-spread-n", "300", "--json", "--out", str(out)]
    return out, args


def test_table_rerun_alone_and_failures_exit_1(failing_study, capsys):
    out, args = failing_study
    code = main(args)
    s = json.loads(capsys.readouterr().out)
    assert s["failed"] >= 1 and code == 1 and s["verdict"].endswith("runs failed")
    rows = _rows(s["runs_csv"])
    assert [int(r["run"]) for r in rows] == list(range(6))
    P, dist, X0 = draw_samples(*_vehicle_and_spec())
    for r in rows:                                            # every drawn value, exactly (repr floats)
        i = int(r["run"])
        assert [float(r[f"p_{n}"]) for n in PERTURBED] == [P[i, PARAM_NAMES.index(n)] for n in PERTURBED]
        assert float(r["buoyancy_residual_n"]) == dist[i, 1] and float(r["z0_m"]) == X0[i, 2]
        assert (r["fail_reason"] == "") == (r["fail_code"] == "0")
    failed = [f["run"] for f in s["failures"]]
    assert sorted(map(int, s["reproduce"]["failures"])) == failed
    k = failed[0]
    assert s["reproduce"]["failures"][str(k)].endswith(f"--from-montecarlo {s['runs_csv']} --run {k}")
    # the failing run, rerun alone: the same failure at the same time
    assert main(["sim", "--from-montecarlo", s["runs_csv"], "--run", str(k), "--no-plot", "--json",
                 "--out", str(out)]) == 1
    one = json.loads(capsys.readouterr().out)
    assert one["verdict"] == "failed" and abs(one["t_end_s"] - float(rows[k]["fail_time_s"])) < 1e-9
    assert rows[k]["fail_reason"] in one["failure"]
    # allowed: exit 0, still counted
    assert main([*args, "--allow-failures"]) == 0
    assert json.loads(capsys.readouterr().out)["failed"] == s["failed"]


def _vehicle_and_spec():
    return load_vehicle(), MonteCarloSpec(n=6, seed=1, buoyancy_spread_n=300.0)


def test_worst_run_rerun_alone_gives_the_same_metrics(tmp_path, capsys):
    args = ["montecarlo", "-n", "3", "--seed", "4", "--scenario", "constant", "--t-final", "70", "--json",
            "--out", str(tmp_path)]
    assert main(args) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["verdict"] == "pass" and s["provenance"]["spec"]["seed"] == 4
    assert "_n3_seed4_" in s["runs_csv"] and "_n3_seed4_" in s["summary_json"]
    k = s["worst_run"]
    row = _rows(s["runs_csv"])[k]
    cmd = s["reproduce"]["worst"].split()
    assert cmd[:2] == ["auvdepth", "sim"]
    assert main([*cmd[1:], "--no-plot", "--json", "--out", str(tmp_path)]) == 0
    one = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(one["metrics"]["rms_error_m"], float(row["rms_error_m"]), rtol=1e-9)
    np.testing.assert_allclose(one["metrics"]["max_abs_error_m"], float(row["max_abs_error_m"]), rtol=1e-9)


def test_rerun_refuses_a_changed_vehicle(tmp_path, capsys):
    assert main(["montecarlo", "-n", "1", "--t-final", "2", "--scenario", "constant", "--json",
                 "--out", str(tmp_path)]) == 0
    s = json.loads(capsys.readouterr().out)
    veh = tmp_path / "v.toml"
    veh.write_text(pathlib.Path(s["provenance"]["vehicle"]["path"]).read_text().replace("I_yy = 3.45", "I_yy = 3.5"))
    assert main(["sim", "--from-montecarlo", s["runs_csv"], "--run", "0", "--vehicle", str(veh)]) == 2
    assert "is not the study's (sha256" in capsys.readouterr().err
    assert main(["sim", "--from-montecarlo", s["runs_csv"], "--run", "5"]) == 2
    assert "--run 5: the table has runs 0 to 0" in capsys.readouterr().err


def test_interrupt_keeps_the_finished_chunks(vehicle):
    calls = []

    def progress(runs):
        calls.append(runs)
        if len(calls) == 2:
            raise KeyboardInterrupt
    res = run_montecarlo(vehicle, R.constant(10.0), SimSettings(t_final=5.0), MonteCarloSpec(n=7, seed=2),
                         chunk=3, progress=progress)
    s = res["summary"]
    # the interrupt came after the second chunk had been stored: 6 of 7 runs
    assert s["interrupted"] and s["status"] == "interrupted: 6 of 7" and s["runs"] == 6
    assert res["e"].shape[0] == 6 and len(res["rows"]) == 6 and list(res["run"]) == list(range(6))


def test_cli_ctrl_c_writes_what_finished_and_exits_130(tmp_path, capsys, monkeypatch):
    first = []

    class Interrupting(Progress):               # Ctrl-C right after the first chunk
        def update(self, runs):
            first.append(runs)
            raise KeyboardInterrupt
    monkeypatch.setattr(cmd_montecarlo, "Progress", Interrupting)
    code = main(["montecarlo", "-n", "600", "--t-final", "2", "--scenario", "constant", "--out", str(tmp_path)])
    captured = capsys.readouterr()
    k = first[0]
    assert 0 < k < 600 and code == 130 and f"interrupted: {k} of 600" in captured.out
    summary = json.loads(next(tmp_path.glob("*_n600_seed1_*.json")).read_text())
    assert summary["status"] == f"interrupted: {k} of 600" and summary["verdict"] == "interrupted"
    assert len(_rows(next(tmp_path.glob("*_runs.csv")))) == k
    assert next(tmp_path.glob("*.png")).stat().st_size > 10_000


def test_uncertain_scenario_has_its_model_error(tmp_path, capsys):
    for extra, expected in (([], (1.35, 0.65)), (["--uncertainty", "0"], (1.0, 1.0))):
        assert main(["montecarlo", "-n", "1", "--scenario", "uncertain", "--t-final", "2", "--json",
                     "--out", str(tmp_path), *extra]) == 0
        rec = json.loads(capsys.readouterr().out)["provenance"]["settings"]
        assert (rec["fq_scale"], rec["gq_scale"]) == expected


def test_real_sigint_exits_130_with_the_finished_runs_written(tmp_path):
    """A real Ctrl-C (SIGINT) while the batch runs: the chunks that finished are written, exit 130."""
    p = subprocess.Popen([sys.executable, "-m", "auvdepth", "montecarlo", "-n", "5000", "--out", str(tmp_path)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    seen = b""
    while b"/5000 runs" not in seen:                       # the first chunk is done: interrupt the next
        chunk = os.read(p.stderr.fileno(), 256)
        assert chunk, seen.decode(errors="replace")
        seen += chunk
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=300)
    assert p.returncode == 130, (out, err)
    summary = json.loads(next(tmp_path.glob("*_n5000_seed1_*.json")).read_text())
    k = summary["runs"]
    assert 0 < k < 5000 and summary["status"] == f"interrupted: {k} of 5000"
    assert len(_rows(next(tmp_path.glob("*_runs.csv")))) == k
    assert f"interrupted: {k} of 5000".encode() in out


def test_rerun_of_an_environment_study_is_refused(tmp_path, capsys):
    assert main(["montecarlo", "-n", "1", "--scenario", "constant", "--t-final", "2", "--environment", "calm",
                 "--json", "--out", str(tmp_path)]) == 0
    s = json.loads(capsys.readouterr().out)
    assert "_calm_n1_seed1_" in s["runs_csv"] and s["provenance"]["settings"]["environment"]["name"] == "calm"
    assert main(["sim", "--from-montecarlo", s["runs_csv"], "--run", "0"]) == 2
    assert "draws its sensors" in capsys.readouterr().err
