"""The optimal-control bound (issue 23): its grid and shooting map, the command's input checks, and (slow) the
bound itself: verified by its replay, near the prototype's figures, and beaten by no registered causal law."""

import json
import subprocess
import sys

import numpy as np
import pytest
from auvdepth.control.optimal_bound import FULL_SLOTS, IS, N_S, BoundGrid, interval_function
from auvdepth.control.reference import composite
from auvdepth.control.registry import LAWS
from auvdepth.model.integrators import rk4_step_function
from auvdepth.scripts.cli import cmd_bound, main
from auvdepth.scripts.simulation.metrics import compute_metrics
from auvdepth.scripts.simulation.provenance import CSV_PREFIX, CSV_RECORD_KEY, run_record
from auvdepth.scripts.simulation.saved_run import label, read_run
from auvdepth.scripts.simulation.settings import SimSettings
from auvdepth.scripts.simulation.simulate import simulate
from auvdepth.scripts.studies.optimal.bound import REPLAY_TOLERANCE, BoundResult, solve_bound, write_bound_run
from auvdepth.scripts.studies.optimal.compare import decompose
from auvdepth.scripts.studies.optimal.replay import ReplayResult

#: The prototype's composite bound (issue 23's table): RMS and max |e| for t >= 60 s, m.
PROTOTYPE = {0.5: (0.59e-3, 19e-3), 0.05: (1.51e-3, 36e-3)}


def auvdepth(*args):
    return subprocess.run([sys.executable, "-m", "auvdepth", *args], capture_output=True, text=True)


def test_grid_weights_integrate_the_window():
    grid = BoundGrid(300.0)
    assert (grid.n_intervals, grid.substeps) == (600, 5)
    w, t = grid.weights(), grid.sample_times()
    assert w.sum() == pytest.approx(1.0, rel=1e-12)            # a mean over the window
    assert np.all(w[t < 60.0 - 1e-9] == 0) and np.all(w[t >= 60.0] > 0)
    with pytest.raises(ValueError, match="whole number"):
        BoundGrid(300.0, 0.35, 0.1).check()


def test_shooting_map_matches_the_full_model(vehicle):
    """The reduced 10-state interval map (x, y, psi dropped, x_m a state) against 5 RK4 steps of the full
    12-state plant with x_m held: equal when v_m = 0 (x, y, psi do not feed back)."""
    grid = BoundGrid(300.0)
    f = interval_function(vehicle, grid)
    rng = np.random.default_rng(3)
    s = np.zeros(N_S)
    s[:] = rng.normal(scale=0.05, size=N_S)
    s[IS["u"]], s[IS["z"]], s[IS["x_m"]] = 1.2, 10.0, 0.03
    s_next = np.array(f(s, 0.0, np.zeros(5), np.zeros(5))[0]).ravel()
    step = rk4_step_function()
    x = np.zeros(12)
    x[list(FULL_SLOTS)] = s[:-1]
    x[0], x[1], x[5] = 5.0, -3.0, 0.7                             # x, y, psi: no effect on the rest
    for _ in range(5):
        x = np.array(step(x, [s[IS["x_m"]], vehicle["n0"]], vehicle.vector(), [0, 0], 0.1)).ravel()
    np.testing.assert_allclose(s_next[:-1], x[list(FULL_SLOTS)], rtol=1e-10, atol=1e-12)
    assert s_next[-1] == s[-1]
    moved = np.array(f(s, 0.01, np.zeros(5), np.zeros(5))[0]).ravel()
    assert moved[-1] == pytest.approx(s[-1] + 0.01 * 0.5, abs=1e-15)    # x_m_dot = v_m, exactly


@pytest.mark.parametrize("args,needle", [
    (["bound", "composite", "--rate", "-1"], "--rate must be a positive number"),
    (["bound", "composite", "--rate", "0.05", "--rk4-step", "0.5"], "--rk4-step 0.5 s is too long"),
    (["bound", "composite", "--rate", "0.05", "--interval", "0.35"], "not a whole number of steps"),
    (["bound", "composite", "--rate", "0.05", "--t-final", "50"], "ends before the scored window"),
    (["bound", "nowhere", "--rate", "0.05"], "unknown scenario 'nowhere'"),
    (["bound", "composite"], "--rate"),
])
def test_bad_input_is_one_line(args, needle):
    r = auvdepth(*args)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in r.stderr, r.stderr


_SOLVED = {}


def _bound(vehicle, rate):
    """The composite bound at ``rate``, solved once for the module (minutes each)."""
    if rate not in _SOLVED:
        _SOLVED[rate] = solve_bound(vehicle, composite(), rate, BoundGrid(300.0))
    return _SOLVED[rate]


@pytest.mark.slow
@pytest.mark.parametrize("rate", sorted(PROTOTYPE))
def test_bound_is_verified_by_its_replay(vehicle, rate):
    b = _bound(vehicle, rate)
    assert b.converged, b.status
    assert b.replay_disagreement <= REPLAY_TOLERANCE, b.summary()
    assert b.replay.max_correction_frac < 0.01                   # the optimum is (nearly) feasible as it is
    assert b.regularisation_share < 0.01


@pytest.mark.slow
@pytest.mark.parametrize("rate", sorted(PROTOTYPE))
def test_bound_near_the_prototype(vehicle, rate):
    rms, max_abs = PROTOTYPE[rate]
    b = _bound(vehicle, rate)
    assert b.replay.rms_m == pytest.approx(rms, rel=0.10)
    assert b.replay.max_abs_m == pytest.approx(max_abs, rel=0.10)


@pytest.mark.slow
@pytest.mark.parametrize("rate", sorted(PROTOTYPE))
def test_no_causal_law_beats_the_bound(vehicle, rate):
    b = _bound(vehicle, rate)
    assert len(LAWS) >= 7
    for controller in LAWS.names():
        run = simulate(vehicle, composite(), SimSettings(controller=controller, t_final=300.0, x_m_rate_max=rate))
        rms = compute_metrics(run)["rms_error_m"]
        if run.fail_code:
            continue                                             # a run that left the envelope beats nothing
        assert rms > b.replay.rms_m, (controller, rms, b.replay.rms_m)


@pytest.mark.slow
def test_bound_saved_run_reads_back_for_plot(vehicle, tmp_path):
    b = _bound(vehicle, 0.05)
    path = write_bound_run(tmp_path / "bound.csv", b, vehicle, composite(), "composite")
    run, record = read_run(path)
    assert label(record).startswith("optimal bound (0.05 m/s)")
    assert record["bound"]["verdict"] == "verified"
    assert compute_metrics(run)["rms_error_m"] == pytest.approx(b.replay.rms_m, rel=1e-6)


def test_decomposition_splits_the_window():
    t = np.arange(0.0, 300.0, 0.01)
    e = np.where((t >= 95) & (t < 110), 0.02, 0.001)
    parts = decompose(t, e, "composite")
    assert sum(p["share"] for p in parts.values()) == pytest.approx(1.0, rel=1e-12)
    assert parts["kink_100"]["integral_m2s"] == pytest.approx(0.02 ** 2 * 15, rel=1e-3)
    assert parts["kink_100"]["share"] > 0.9
    assert list(decompose(t, e, "constant")) == ["window"]


def test_rate_list_is_checked():
    r = auvdepth("bound", "composite", "--rate", "0.05,abc")
    assert r.returncode == 2 and "--rate '0.05,abc' must be speeds" in r.stderr


def test_a_bound_record_passes_the_saved_run_schema(vehicle, tmp_path):
    """The record write_bound_run writes (backend "bound replay", its label and summary) reads back."""
    run = simulate(vehicle, composite(), SimSettings(t_final=2.0))
    record = run_record(vehicle, composite(), run.settings, "bound replay", "composite")
    record.update(label="optimal bound (0.05 m/s)", bound={"verdict": "verified"})
    run.write_csv(tmp_path / "b.csv", head=CSV_PREFIX + f"{CSV_RECORD_KEY}: " + json.dumps(record))
    _, back = read_run(tmp_path / "b.csv")
    assert label(back).startswith("optimal bound (0.05 m/s)") and back["bound"]["verdict"] == "verified"


def _made_up_bound(vehicle, rate=0.05):
    """A BoundResult with the 0.05 m/s composite's numbers (optimum 1.539 mm at its RK4 points, replay 1.523 mm
    at dt = 0.01, law 22.02 mm) around a short real run as the replay, for what is printed and summarised."""
    run = simulate(vehicle, composite(), SimSettings(t_final=70.0, x_m_rate_max=rate))
    replay = ReplayResult(run=run, rms_m=1.523e-3, max_abs_m=35.98e-3, max_correction_frac=9e-5,
                          max_x_m_deviation_m=1.7e-6, rms_on_grid_m=1.5387e-3)
    empty = np.zeros(0)
    return BoundResult(rate=rate, grid=BoundGrid(70.0), rms_m=1.5387e-3, max_abs_m=36.0e-3, status=["Solve_Succeeded"],
                       converged=True, regularisation_share=1e-4, iterations=[25, 78], solve_s=1.0, t=empty,
                       nodes=empty, v_m=empty, t_points=empty, z_points=empty, e_points=empty, law_rms_m=22.02e-3,
                       replay=replay)


def test_the_bound_is_the_replay_everywhere(vehicle, tmp_path, monkeypatch, capsys):
    """One definition of "the bound": the verified replay's RMS at the sim's dt (the record's bound_rms_m, what
    `figures` divides by). `bound`'s summary and its printed ratio use it too, never the optimum's RK4 points."""
    made_up = _made_up_bound(vehicle)
    assert made_up.summary()["law_over_bound"] == pytest.approx(22.02 / 1.523, rel=1e-12)
    assert made_up.summary()["bound_rms_m"] == 1.523e-3
    monkeypatch.setattr(cmd_bound, "solve_bound", lambda *a, **k: made_up)
    assert main(["bound", "composite", "--rate", "0.05", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "(14.5x the bound)" in out and "14.3x" not in out, out
    assert "bound (replay, dt 0.01 s)  RMS 1.523 mm, max |e| 35.98 mm" in out, out
