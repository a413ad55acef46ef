"""The ``nmpc`` law (issue 23): its QP, its sensitivity, and its closed loop.

The expected values come from elsewhere than the code under test: CasADi's own QP solver (qrqp) for the
active-set QP, central differences of the nonlinear rollout for the AD sensitivity, and the physics of
the runs (a 1.5 m depth change closed within a minute; a shifter that may not move faster than its
limit; a plan that starts before a reference kink only if it sees the kink coming).
"""

import dataclasses
import pathlib

import casadi as ca
import numpy as np
import pytest
from auvdepth.codegen.library import compiled_step, default_lanes, lane_math
from auvdepth.codegen.simd import simd_supported
from auvdepth.control import nmpc
from auvdepth.control.estimators import DEFAULT_ESTIMATOR
from auvdepth.control.heading import STUDY_HEADING_DEG
from auvdepth.control.laws import NMPC_LAW
from auvdepth.control.reference import Reference, composite, constant
from auvdepth.model.dynamics import IX, STATE_NAMES, kinematics
from auvdepth.scripts.simulation.batch import run_batch
from auvdepth.scripts.simulation.environment import SCHEMA, load_environment
from auvdepth.scripts.simulation.metrics import compute_metrics
from auvdepth.scripts.simulation.settings import SimSettings, step_inputs
from auvdepth.scripts.simulation.simulate import simulate
from auvdepth.scripts.studies.optimal.records import find_record, load_records
from auvdepth.scripts.studies.speed.bench_nmpc import CONTROL_PERIOD_S, step_times

EXAMPLES = pathlib.Path(__file__).resolve().parents[2] / "examples"
RATE = 0.05
TURN0 = ca.DM([0.01, 0.03, -0.09])       # a turn like the composite's (phi, v, psi_dot)
HELD0 = (TURN0, ca.DM.zeros(2))          # the held turn and current (still water: the approximations measured)
X0 = np.zeros(len(STATE_NAMES))
X0[IX["z"]], X0[IX["u"]] = 19.5, 1.2


def _qp_function(n, iterations):
    P, q = ca.SX.sym("P", n, n), ca.SX.sym("q", n)
    lo, hi = ca.SX.sym("lo", n), ca.SX.sym("hi", n)
    return ca.Function("qp", [P, q, lo, hi], [nmpc.box_qp(P, q, lo, hi, ca.SX.zeros(n), iterations)])


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_box_qp_matches_casadis_qp_solver(seed):
    """A box QP with several active bounds: the active-set steps reach qrqp's solution."""
    rng = np.random.default_rng(seed)
    n = 8
    M = rng.normal(size=(n, n))
    P = M @ M.T + 0.1 * np.eye(n)
    q = 3.0 * rng.normal(size=n)
    lo, hi = -np.ones(n), np.ones(n)
    solver = ca.conic("ref", "qrqp", {"h": ca.DM(P).sparsity()}, {"print_iter": False, "print_header": False,
                                                                   "print_info": False})
    expected = np.array(solver(h=P, g=q, lbx=lo, ubx=hi)["x"]).ravel()
    assert np.sum(np.isclose(np.abs(expected), 1.0)) >= 2            # the bounds matter in this QP
    got = np.array(_qp_function(n, 12)(P, q, lo, hi)).ravel()
    np.testing.assert_allclose(got, expected, atol=1e-9)
    assert np.all(np.abs(got) <= 1.0)


def test_markov_sensitivity_matches_central_differences(vehicle):
    """dz/dnu of the first node equals the change of the nonlinear rollout's z under a small rate step."""
    p = vehicle.params
    step = nmpc.prediction_step(p)
    s0 = ca.DM([20.0, 0.1, 1.2, 0.02, 0.01, 0.01])
    travel = (-0.2, 0.2)
    sym = ca.SX.sym("s", nmpc.N_P)
    S = ca.Function("S", [sym], [nmpc.markov_sensitivity(step, sym, 0.0, RATE, travel, HELD0)])(s0)
    h = 1e-4
    dz = []
    for sign in (1, -1):
        nu = np.zeros(nmpc.HORIZON_STEPS)
        nu[0] = sign * h
        dz.append(np.array(nmpc._rollout(step, s0, RATE * ca.DM(nu), 0.0, travel, HELD0)).ravel())
    fd = (dz[0] - dz[1]) / (2 * h)
    S = np.array(S)
    # The first node: the interval map's derivative at s0, exact.  Later nodes: the map linearised at s0
    # stands in for the one along the rollout (the law's approximation), close while the state is.
    np.testing.assert_allclose(S[0, 0], fd[0], rtol=1e-6)
    np.testing.assert_allclose(S[:3, 0], fd[:3], rtol=0.2)          # 16 % at the third node, 33 % at the fourth
    assert np.all(S[np.triu_indices(nmpc.HORIZON_STEPS, 1)] == 0)        # causal: no effect before the step


def test_trajectory_sensitivity_follows_the_plan(vehicle):
    """Along a plan that moves the shifter, dz/dnu from the linearisation along the rollout matches central
    differences of the nonlinear rollout within 10 % at every node (6 % measured); the present-state
    linearisation, which the later passes replaced, is off by more than 100 % there (467 % measured)."""
    p = vehicle.params
    step, rates = nmpc.prediction_step(p), nmpc.prediction_rates(p)
    s0, travel = ca.DM([20.0, 0.1, 1.2, 0.02, 0.01, 0.01]), (-0.2, 0.2)
    nu0 = 0.3 * np.sin(np.arange(nmpc.HORIZON_STEPS) / 3.0)
    states = nmpc._rollout_states(step, s0, RATE * ca.DM(nu0), 0.0, travel, HELD0)
    S = np.array(ca.evalf(nmpc.trajectory_sensitivity(rates, states, 0.0, RATE, travel, HELD0)))
    h, fd = 1e-5, np.zeros((nmpc.HORIZON_STEPS, nmpc.HORIZON_STEPS))
    for j in range(nmpc.HORIZON_STEPS):
        up, down = nu0.copy(), nu0.copy()
        up[j] += h
        down[j] -= h
        fd[:, j] = (np.array(nmpc._rollout(step, s0, RATE * ca.DM(up), 0.0, travel, HELD0)).ravel()
                    - np.array(nmpc._rollout(step, s0, RATE * ca.DM(down), 0.0, travel, HELD0)).ravel()) / (2 * h)
    scale = np.abs(fd).max()
    assert np.abs(S - fd).max() < 0.1 * scale
    assert np.all(S[np.triu_indices(nmpc.HORIZON_STEPS, 1)] == 0)
    sym = ca.SX.sym("s", nmpc.N_P)
    lti = np.array(ca.Function("S", [sym], [nmpc.markov_sensitivity(step, sym, 0.0, RATE, travel, HELD0)])(s0))
    assert np.abs(lti - fd).max() > scale


def test_the_held_turn_is_a_steady_turn():
    """The prediction's 6-DOF state in a turn: the model's own Euler kinematics (eq. 1) give phi_dot = 0,
    psi_dot as held, and theta_dot = q cos(phi) - r sin(phi) consistent with the q the prediction integrates."""
    s, turn = ca.DM([20.0, 0.15, 1.2, 0.01, 0.02, 0.0]), ca.DM([-0.012, 0.035, -0.09])
    sym, tsym = ca.SX.sym("s", nmpc.N_P), ca.SX.sym("turn", nmpc.N_TURN)
    x = ca.Function("x", [sym, tsym], [nmpc.full_state(sym, tsym)])(s, turn)
    rates = np.array(ca.Function("k", [sym, tsym], [kinematics(nmpc.full_state(sym, tsym))])(s, turn)).ravel()
    assert abs(rates[IX["phi"]]) < 1e-15
    assert rates[IX["psi"]] == pytest.approx(-0.09, rel=1e-12)
    assert float(x[IX["q"]]) == pytest.approx(0.02, rel=1e-12)
    xs = ca.SX.sym("x", 12)
    back = np.array(ca.Function("m", [xs], [nmpc.measured_turn(xs)])(x)).ravel()
    np.testing.assert_allclose(back, np.array(turn).ravel(), rtol=1e-12)


def test_nmpc_batches_take_the_lanes_with_glibcs_transcendentals(capsys):
    """nmpc's lane step is written in parts (minutes to compile, not half an hour) and calls glibc's scalar
    functions once per lane, so its lanes are the scalar driver's runs to the bit (tests/codegen/test_simd.py)."""
    assert default_lanes(NMPC_LAW) == simd_supported() == default_lanes("pid")
    assert "scalar driver" not in capsys.readouterr().err
    assert lane_math(NMPC_LAW) == "exact" and lane_math("pid") == "libmvec"


@pytest.fixture(scope="module")
def dive(vehicle):
    """20 s towards a 20 m target from 19.5 m, interpreted (no compilation)."""
    settings = SimSettings(controller=NMPC_LAW, t_final=20.0, x0=tuple(X0), x_m_rate_max=RATE)
    return simulate(vehicle, constant(20.0), settings, "interpreted")


def test_the_shifter_never_moves_faster_or_further_than_allowed(dive, vehicle):
    x_m = dive.col("x_m")
    dt = 0.01
    assert np.max(np.abs(np.diff(x_m))) <= RATE * dt * (1 + 1e-9)
    assert np.max(np.abs(x_m)) <= vehicle["x_m_max"] + 1e-12
    # The law's own command already respects the speed: the closed loop's limiter never cuts it.
    assert not np.any(dive.col("saturated"))
    assert np.ptp(x_m) > 0.005                                          # and it does use the shifter


def test_it_closes_a_depth_change(dive):
    """0.5 m down at 1.2 m/s: a few degrees of glide for a few seconds; within 2 cm after 20 s, never 20 cm past.

    (From 1.5 m away the law falls into a limit cycle of +-4 m: docs/guide/nmpc.md, "Known limits".)
    """
    assert dive.fail_code == 0
    z = dive.col("z")
    assert abs(z[-1] - 20.0) < 0.02
    assert z.min() > 19.4 and z.max() < 20.2


def test_it_sees_the_reference_ahead(vehicle):
    """Constant 20 m, then a dive at 0.2 m/s from t = 15 s: the preview starts moving before the kink.

    A law without preview sees e = 0 and z_d_dot = 0 until t = 15 (its shifter holds still after settling);
    this one sees the kink 10 s ahead.
    """
    ref = Reference.from_segments("kink", [{"t_start": 0, "t_end": 15.0, "kind": "constant", "depth": 20.0},
                                           {"t_start": 15.0, "kind": "ramp", "depth": 20.0, "rate": 0.2}])
    x0 = X0.copy()
    x0[IX["z"]] = 20.0
    settings = SimSettings(controller=NMPC_LAW, t_final=15.0, x0=tuple(x0), x_m_rate_max=RATE)
    run = simulate(vehicle, ref, settings, "interpreted")
    t, x_m, e = run.t, run.col("x_m"), run.col("e")
    before = (t > 10.0) & (t < 15.0)
    assert np.max(np.abs(e[t < 5.0])) < 0.05
    # Nose down (x_m forward) for the coming dive, and the depth already leaving 20 m before t = 15 s.
    assert x_m[before][-1] - x_m[before][0] > 0.005
    assert run.col("z")[-1] > 20.0


@pytest.mark.compiles
def test_generated_and_interpreted_paths_agree(vehicle, dive):
    settings = SimSettings(controller=NMPC_LAW, t_final=20.0, x0=tuple(X0), x_m_rate_max=RATE)
    gen = simulate(vehicle, constant(20.0), settings)
    assert gen.fail_code == 0
    np.testing.assert_allclose(gen.x, dive.x, rtol=1e-8, atol=1e-9)


@pytest.mark.compiles
@pytest.mark.benchmark(group="nmpc solve")
def test_bench_nmpc_step_against_the_control_period(benchmark, vehicle):
    """pytest-benchmark of one generated nmpc step (law + plant step), reported as a share of 50 ms.

    The share is printed in ``extra_info``; what is asserted is a ratio to the paper's law's step measured
    here too (the NMPC's fixed work is larger), never an absolute time.
    """
    settings = SimSettings(controller=NMPC_LAW, t_final=10.0, x0=tuple(X0), x_m_rate_max=RATE)
    inp = step_inputs(vehicle, constant(20.0), settings)
    cs = compiled_step(vehicle, NMPC_LAW)
    times = benchmark(step_times, cs, inp, 100, settings.dt)
    benchmark.extra_info["worst_period_ratio"] = float(times.max()) / CONTROL_PERIOD_S
    benchmark.extra_info["median_period_ratio"] = float(np.median(times)) / CONTROL_PERIOD_S
    paper = dataclasses.replace(settings, controller="backstepping-ndo")
    paper_times = step_times(compiled_step(vehicle, "backstepping-ndo"), step_inputs(vehicle, constant(20.0), paper),
                             100, settings.dt)
    assert np.median(times) > np.median(paper_times)


@pytest.mark.compiles
@pytest.mark.parametrize("rate", [0.05, 0.02])
def test_within_three_times_the_bound_on_the_nominal_composite(vehicle, rate):
    """Issue 23's requirement: on the bound's own problem (nominal plant, raw composite, rudder at zero,
    default gains), the RMS over t >= 60 s is at most 3x the recorded optimal-control bound at 0.05 and
    0.02 m/s (3.94 and 3.93 mm measured against 1.52 and 2.26 mm: 2.6x and 1.7x)."""
    entry = find_record(load_records(), "composite", rate, 300.0)
    assert entry is not None and entry["verdict"] == "verified"
    run = simulate(vehicle, composite(), SimSettings(controller=NMPC_LAW, t_final=300.0, x_m_rate_max=rate))
    assert run.fail_code == 0
    assert compute_metrics(run)["rms_error_m"] <= 3.0 * entry["bound_rms_m"]


def _study_current():
    """The robustness study's `current` case: calm with realistic's current (robustness._cases)."""
    return load_environment("calm").replace("current", **load_environment("realistic").current)


def test_the_example_current_file_is_the_studys_case():
    """examples/current.toml, which docs/guide/nmpc.md runs, is the robustness study's `current` case."""
    example, study = load_environment(EXAMPLES / "current.toml"), _study_current()
    for section in SCHEMA:
        assert getattr(example, section) == getattr(study, section), section
    assert example.current["velocity_m_s"] != load_environment("calm").current["velocity_m_s"]


@pytest.mark.compiles
def test_it_flies_the_robustness_studys_current(vehicle):
    """The robustness study's `current` case (calm with realistic's current, heading 0 held, the default
    estimator, seed 1, runs 0-2; ``auvdepth figures``): no run leaves the envelope, and each tracks within
    0.2 m RMS over t >= 60 s (0.102 m measured on run 0 by the two-pass set nmpc flew under an estimator
    before its current observer; the three-pass set, its one setting since, broached at 26 s then:
    docs/guide/nmpc.md)."""
    runs = [SimSettings(controller=NMPC_LAW, t_final=300.0, environment=_study_current(), seed=1, run_index=k,
                        estimator=DEFAULT_ESTIMATOR, heading_deg=STUDY_HEADING_DEG) for k in range(3)]
    batch = run_batch(vehicle, composite(), runs, series=False, stats_from=60.0)
    assert np.all(batch.fail_code == 0)
    assert np.all(batch.stat("e", "rms") < 0.2)


@pytest.mark.compiles
def test_it_flies_the_example_current_over_eight_seeds(vehicle):
    """examples/current.toml (`auvdepth sim composite --controller nmpc --environment examples/current.toml
    --heading 0 --seed N`), seeds 1-8: with its current observer (:mod:`auvdepth.control.nmpc_current`) no
    seed leaves the envelope and each tracks within 0.05 m RMS over t >= 60 s (0.010-0.021 m measured with
    the one setting).  Without the observer seeds 2-6 broached at 31-71 s (issue 23, h23t)."""
    runs = [SimSettings(controller=NMPC_LAW, t_final=300.0, environment=load_environment(EXAMPLES / "current.toml"),
                        seed=seed, estimator=DEFAULT_ESTIMATOR, heading_deg=0.0) for seed in range(1, 9)]
    batch = run_batch(vehicle, composite(), runs, series=False, stats_from=60.0)
    assert np.all(batch.fail_code == 0)
    assert np.all(batch.stat("e", "rms") < 0.05)
