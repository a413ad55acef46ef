"""Issue 24's command-level measurements: ``montecarlo`` taken apart around its batch, the lane batch on 1
and 2 threads, and the phases a command marks (``bench``'s keys ``montecarlo_wall_over_batch``,
``thread_efficiency``, ``cluster_wall_over_inprocess``)."""

import json
import time

import numpy as np
import pytest
from auvdepth.control.reference import composite
from auvdepth.scripts import phases
from auvdepth.scripts.cli import main
from auvdepth.scripts.simulation.settings import SimSettings
from auvdepth.scripts.studies.speed import bench_command

pytestmark = pytest.mark.compiles


def test_phases_add_up_by_name_and_are_written_only_when_asked(tmp_path, monkeypatch):
    phases.enter()
    for _ in range(2):
        with phases.phase("drawing"):
            time.sleep(0.01)
    with phases.phase("batch"):
        pass
    t = phases.totals()
    assert set(t) == {"drawing", "batch"} and 0.02 <= t["drawing"] < 1.0 and t["batch"] < t["drawing"]
    monkeypatch.delenv(phases.PHASES_ENV, raising=False)
    phases.write_if_asked()
    assert not list(tmp_path.iterdir())
    monkeypatch.setenv(phases.PHASES_ENV, str(tmp_path / "p.json"))
    phases.write_if_asked()
    r = json.loads((tmp_path / "p.json").read_text())
    assert r["seconds"] == t and r["entered"] <= r["ended"] <= time.time()


def test_the_montecarlo_command_is_taken_apart_around_its_batch():
    r = bench_command.measure_montecarlo_command(32, None, extra=("--t-final", "30"))
    p = r["montecarlo_command_phases_s"]
    assert set(p) == set(phases.PHASES)
    assert p["plotting"] == 0.0 and p["cluster start"] < 0.05                # --no-plot, in this process
    assert all(p[k] > 0 for k in ("compile check", "drawing", "batch inputs", "batch", "per-run results", "writing"))
    assert 0 < r["montecarlo_command_startup_s"] < r["montecarlo_command_wall_s"]
    assert r["montecarlo_command_other_s"] >= 0                              # the phases are within the wall
    assert r["montecarlo_wall_over_batch"] == pytest.approx(r["montecarlo_command_wall_s"] / p["batch"])
    assert r["montecarlo_wall_over_batch"] > 1


def test_the_lane_batch_on_one_and_two_threads(vehicle):
    unc = np.random.default_rng(1).uniform(0.7, 1.3, size=(16, 2))
    r = bench_command.measure_threads(vehicle, composite(), SimSettings(t_final=20.0), unc, rounds=1)
    assert r["thread_runs"] == 16 and len(r["thread_load"]) == 2
    assert r["thread_efficiency"] == pytest.approx(r["thread_ns_per_run_step_1"] / r["thread_ns_per_run_step_2"])
    assert 0.2 < r["thread_cpu_efficiency"] < 5 and 0 < r["thread_cpu_share"] <= 1.05
    assert r["thread_openblas_cpu_s"] >= 0 and -0.5 < r["thread_output_writes_share"] < 0.5
    met = bench_command.command_targets(r)["thread_efficiency"]
    assert met[2] == (r["thread_efficiency"] >= 1 / 1.3)


def test_montecarlo_no_plot_writes_the_summary_and_the_runs_only(tmp_path, capsys):
    assert main(["montecarlo", "-n", "16", "--t-final", "20", "--no-plot", "--no-progress", "--json",
                 "--out", str(tmp_path)]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["figure_png"] is None
    assert sorted(p.suffix for p in tmp_path.iterdir()) == [".csv", ".json"]
