"""The rate law's estimated defaults (issue 20): a run with an estimator flies the designed gains, every
path that states or uses a run's gains says the same set, and the paper's world keeps the paper's."""

import dataclasses
import json
import pathlib
import re

import numpy as np
import pytest
from auvdepth.codegen import embed
from auvdepth.control import reference
from auvdepth.control.cosim_autopilot import autopilot_block, autopilot_variables
from auvdepth.control.gains import RATE_LAW, run_gains
from auvdepth.control.laws import RATE_ESTIMATED_GAINS
from auvdepth.control.registry import LAWS, Gain, Law
from auvdepth.scripts import readme_numbers
from auvdepth.scripts.cli import main
from auvdepth.scripts.simulation import provenance
from auvdepth.scripts.simulation.batch import run_batch
from auvdepth.scripts.simulation.env_inputs import env_step_inputs
from auvdepth.scripts.simulation.environment import load_environment
from auvdepth.scripts.simulation.settings import SimSettings, step_inputs
from auvdepth.scripts.studies.design import embed_vectors as recorder
from auvdepth.scripts.studies.robustness import estimator_gains
from auvdepth.scripts.studies.robustness.sweep_spec import cell_settings
from auvdepth.scripts.studies.speed import bench

LAW = LAWS.get(RATE_LAW)
PAPER = LAW.defaults
DESIGNED = LAW.defaults_for("complementary")
NAMES = LAW.gain_names


def _by_name(vec) -> dict:
    return {n: float(v) for n, v in zip(NAMES, vec, strict=False)}


def test_the_designed_set_differs_from_the_paper_set_and_only_in_the_searched_gains():
    assert set(RATE_ESTIMATED_GAINS) == set(estimator_gains.SEARCHED)
    assert all(DESIGNED[k] != PAPER[k] for k in RATE_ESTIMATED_GAINS)
    assert {k: DESIGNED[k] for k in ("u_min", "T_preview")} == {k: PAPER[k] for k in ("u_min", "T_preview")}
    assert LAW.defaults_for("none") == PAPER
    # the paper's laws have no estimated set: an estimator leaves their defaults alone
    assert LAWS.get("backstepping-ndo").defaults_for("complementary") == LAWS.get("backstepping-ndo").defaults


def test_a_law_refuses_estimated_defaults_for_gains_it_does_not_have():
    with pytest.raises(ValueError, match="estimated_defaults names gains it does not have: \\['k9'\\]"):
        Law("x", "x", "x", (Gain("k1", 1.0, "1/s"),), lambda inputs: None, estimated_defaults={"k9": 2.0})


@pytest.mark.parametrize("env_name,estimator,expected", [
    (None, None, PAPER), ("calm", None, PAPER), ("realistic", "none", PAPER),
    ("realistic", None, DESIGNED), ("realistic", "complementary", DESIGNED), ("realistic-no-dvl", None, DESIGNED)])
def test_step_inputs_and_provenance_state_the_gains_the_run_flies(vehicle, env_name, estimator, expected):
    env = load_environment(env_name) if env_name else None
    s = SimSettings(controller=RATE_LAW, t_final=5.0, environment=env, estimator=estimator if env else None)
    ref = reference.resolve("composite")[0]
    inp = env_step_inputs(vehicle, ref, s) if env is not None else step_inputs(vehicle, ref, s)
    assert _by_name(inp["gains"]) == expected
    assert provenance.resolved(vehicle, s)["gains"] == expected
    # --gains still overrides, over either set
    over = dataclasses.replace(s, gains={"k1": 0.25})
    assert _by_name(step_inputs(vehicle, ref, over)["gains"]) == {**expected, "k1": 0.25}


def test_the_default_run_under_an_estimator_flies_the_designed_set(vehicle):
    """Not only stated: the default run and a run given the designed set by --gains are the same run,
    and a run given the paper's set is another (the batch that montecarlo and the studies use)."""
    ref = reference.resolve("composite")[0]
    s = SimSettings(controller=RATE_LAW, t_final=80.0, environment=load_environment("realistic"), seed=2,
                    x_m_rate_max=0.05)
    runs = [s, dataclasses.replace(s, gains=dict(RATE_ESTIMATED_GAINS)), dataclasses.replace(s, gains=dict(PAPER))]
    b = run_batch(vehicle, ref, runs, series=False, stats_from=60.0)
    rms = b.stat("e", "rms")
    assert rms[0] == rms[1] and rms[0] != rms[2]


def test_sim_and_montecarlo_records_name_the_designed_set(tmp_path, capsys):
    args = ["--controller", RATE_LAW, "--environment", "realistic", "--t-final", "70", "--json"]
    assert main(["sim", "composite", *args, "--out", str(tmp_path / "sim")]) == 0
    sim = json.loads(capsys.readouterr().out)
    assert sim["settings"]["resolved"]["gains"] == DESIGNED and sim["estimator"] == "complementary"
    assert main(["montecarlo", "-n", "2", *args, "--out", str(tmp_path / "mc"), "--no-plot"]) == 0
    mc = json.loads(capsys.readouterr().out)
    assert mc["provenance"]["resolved"]["gains"] == DESIGNED
    assert main(["sim", "composite", *args, "--estimator", "none", "--out", str(tmp_path / "raw")]) == 0
    assert json.loads(capsys.readouterr().out)["settings"]["resolved"]["gains"] == PAPER


def test_a_sweep_has_no_environment_and_flies_the_paper_set(vehicle):
    s = cell_settings({"controller": RATE_LAW}, 300.0, 0.01)
    assert s.environment is None and _by_name(step_inputs(vehicle, reference.resolve("composite")[0], s)["gains"]) == PAPER


def _config_default(folder) -> dict:
    text = (folder / "auvdepth_controller.c").read_text()
    return {n: float(re.search(rf"cfg->{n} = (\S+);", text).group(1)) for n in NAMES}


def test_export_defaults_and_test_vectors_carry_the_set_of_their_estimator(vehicle, tmp_path):
    env = load_environment("realistic")
    vec = recorder.record_test_vectors(vehicle, RATE_LAW, t_final=2.0, environment=env, seed=1)
    est = recorder.embedded_estimator(vehicle, env)
    embed.export_controller(vehicle, tmp_path / "est", RATE_LAW, test_vectors=vec, estimator=est)
    assert _config_default(tmp_path / "est") == {k: vec.config[k] for k in NAMES} == DESIGNED
    raw = recorder.record_test_vectors(vehicle, RATE_LAW, t_final=2.0, environment=env, seed=1, estimator="none")
    embed.export_controller(vehicle, tmp_path / "raw", RATE_LAW, test_vectors=raw)
    assert _config_default(tmp_path / "raw") == {k: raw.config[k] for k in NAMES} == PAPER
    embed.export_controller(vehicle, tmp_path / "paper", RATE_LAW)
    assert _config_default(tmp_path / "paper") == PAPER


def test_the_fmu_autopilot_starts_from_the_set_of_its_estimator(vehicle):
    ref = reference.resolve("constant")[0]
    est = recorder.embedded_estimator(vehicle, load_environment("realistic"))
    starts = lambda variables: {v.name: v.start for v in variables if v.name in NAMES}
    assert starts(autopilot_variables(vehicle, RATE_LAW, ref, est.epar, estimator=est.name)) == DESIGNED
    assert starts(autopilot_variables(vehicle, RATE_LAW, ref)) == PAPER
    block = autopilot_block(vehicle, RATE_LAW, ref, est.name, est.epar)
    assert starts(block.variables) == DESIGNED
    # the gains the block's law reads are its parameters (nothing baked in): the same vector as a run's
    assert np.array_equal([DESIGNED[n] for n in NAMES], run_gains(vehicle, RATE_LAW, estimator=est.name)[:len(NAMES)])


def test_the_guide_states_the_estimator_cost_from_the_stored_bench():
    """docs/guide/estimator.md's cost is the rendering of docs/data/bench.json, and the ratio is the two CPU times'."""
    bench = json.loads(readme_numbers.BENCH_JSON.read_text())
    guide = pathlib.Path(readme_numbers.ROOT / "docs" / "guide" / "estimator.md").read_text()
    assert readme_numbers.readme_blocks(guide)["estimator-cost"] == readme_numbers.estimator_cost_block(bench)
    assert bench["montecarlo_estimator_ratio"] == pytest.approx(bench["montecarlo_env_cpu_s"] / bench["montecarlo_env_raw_cpu_s"])
    assert f"`montecarlo_estimator_ratio` = {bench['montecarlo_estimator_ratio']:.2f}" in guide


def test_bench_times_the_estimator_against_the_same_run_without_it(vehicle, monkeypatch):
    """The two studies of montecarlo_estimator_ratio differ in the estimator only: same sensors, plants, gains."""
    seen = []
    monkeypatch.setattr(bench, "run_montecarlo", lambda vehicle, ref, s, spec, simd=None: seen.append((s, spec)))
    base = SimSettings(controller=RATE_LAW, t_final=300.0)
    bench._montecarlo_pair(vehicle, reference.resolve("composite")[0], base, 4, 1)
    timed = [(s, spec) for s, spec in seen if spec.n == 4]
    env, raw = timed[1][0], timed[2][0]
    assert env.environment == raw.environment and env.environment.name == "realistic"
    assert (env.estimator_used, raw.estimator_used) == ("complementary", "none")
    assert provenance.resolved(vehicle, env)["gains"] == provenance.resolved(vehicle, raw)["gains"] == DESIGNED
