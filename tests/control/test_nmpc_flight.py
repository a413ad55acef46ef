"""nmpc's flight on a fast shifter and under heavy depth noise (issue 23): the prediction's integration, the
plan's guard, the current observer under saturation, and the studies' runs that stopped.

The expected values come from elsewhere than the code under test: a fine RK4 of the same right-hand side
(200 steps per interval) for the prediction's interval, still water for the current estimate (no current:
its estimate must stay near 0), and the studies' own settings (the bound study's and the shifter study's
runs must complete, as the other laws' do).
"""

import casadi as ca
import numpy as np
import pytest
from auvdepth.codegen.library import compiled_step
from auvdepth.control import laws, nmpc, nmpc_current
from auvdepth.control.closed_loop import OUTPUT_NAMES, closed_loop_step
from auvdepth.control.estimators import DEFAULT_ESTIMATOR
from auvdepth.control.heading import STUDY_HEADING_DEG
from auvdepth.control.laws import NMPC_LAW
from auvdepth.control.reference import composite
from auvdepth.control.registry import LAWS
from auvdepth.model.integrators import rk4
from auvdepth.scripts.simulation.batch import run_batch
from auvdepth.scripts.simulation.environment import load_environment
from auvdepth.scripts.simulation.settings import SimSettings, step_inputs
from auvdepth.scripts.studies.optimal.bound_study import BOUND_SPEEDS, run_bound_study
from auvdepth.scripts.studies.paper.shifter_study import SPEEDS, STUDY_SCENARIOS, _study_reference

TRAVEL = (-0.2, 0.2)
STILL = (ca.DM.zeros(nmpc.N_TURN), ca.DM.zeros(2))     # vertical plane, no current
#: A state the fast shifter reaches (the composite at 0.5 m/s: q 0.13-0.27 rad/s across the kink at 50 s).
FAST_PITCH = ca.DM([19.0, 0.5, 1.13, 0.08, 0.3, -0.1])


def _interval(p, s, v_m, substeps):
    """One interval of the prediction by RK4 with ``substeps`` steps of its right-hand side."""
    f = nmpc.prediction_rates(p)
    return np.array(rk4(lambda s_: f(s_, v_m, 0.0, *TRAVEL, *STILL), s, nmpc.INTERVAL_S, substeps)).ravel()


def test_one_interval_holds_a_fast_pitch_rate(vehicle):
    """At q = 0.3 rad/s the prediction's interval is the fine integration's within 1e-3 in each state (m, rad,
    m/s, rad/s; 6e-4 rad on theta measured), q within 0.1 % of its change; a single RK4 step of 0.5 s (the
    law before) is off by more than q's whole change: the quadratic pitch damping's
    eigenvalue, about -45 |q| 1/s, puts it beyond RK4's stability limit above q = 0.12 rad/s."""
    p = vehicle.params
    step = np.array(nmpc.prediction_step(p)(FAST_PITCH, 0.1, 0.0, *TRAVEL, *STILL)).ravel()
    fine = _interval(p, FAST_PITCH, 0.1, 200)
    change = np.abs(fine - np.array(FAST_PITCH).ravel())
    q = nmpc.IP["q"]
    assert np.abs(step - fine).max() < 1e-3
    assert abs(step[q] - fine[q]) < 1e-3 * change[q]
    one = _interval(p, FAST_PITCH, 0.1, 1)
    assert abs(one[q] - fine[q]) > change[q]


def test_a_hard_plan_stays_finite_over_the_horizon(vehicle):
    """A plan at full rate forward then aft (a fast shifter across a kink), from a pitched, pitching state: the
    rollout stays finite and within 1 cm of depth of the fine integration at every node."""
    p, rate = vehicle.params, 0.5
    plan = rate * ca.DM([1.0] * 3 + [-1.0] * 6 + [0.0] * (nmpc.HORIZON_STEPS - 9))
    states = nmpc._rollout_states(nmpc.prediction_step(p), FAST_PITCH, plan, 0.0, TRAVEL, STILL)
    got = np.array([float(s[nmpc.IP["z"]]) for s in states[1:]])
    s, fine = FAST_PITCH, []
    for k in range(nmpc.HORIZON_STEPS):
        s = ca.DM(_interval(p, s, float(plan[k]), 200))
        fine.append(float(s[nmpc.IP["z"]]))
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(got, fine, atol=0.01)


def test_a_plan_that_is_not_finite_keeps_the_starting_plan():
    """A QP whose gradient is NaN (a diverged rollout) gives back its starting plan, not the clipped NaN
    (which was a full-rate plan to one stop, the fast shifter's broach)."""
    n = 4
    P, q, nu0 = ca.SX.sym("P", n, n), ca.SX.sym("q", n), ca.SX.sym("nu0", n)
    qp = ca.Function("qp", [P, q, nu0], [nmpc.box_qp(P, q, -ca.DM.ones(n), ca.DM.ones(n), nu0, 4)])
    start = np.array([0.1, -0.2, 0.3, 0.0])
    got = np.array(qp(np.eye(n), [np.nan, 1.0, 0.0, 0.0], start)).ravel()
    np.testing.assert_array_equal(got, start)
    finite = np.array(qp(np.eye(n), [0.5, -3.0, 0.0, 0.0], start)).ravel()
    np.testing.assert_allclose(finite, [-0.5, 1.0, 0.0, 0.0], atol=1e-12)


def test_the_current_observer_runs_while_the_command_is_saturated(vehicle):
    """The closed loop freezes the baselines' integrators while the command is cut (anti-windup), but nmpc's
    integrator slots hold its current observer, which must follow the measurements: frozen, its estimate
    jumped by K(a)'s change (0.11 m/s on the still-water composite at 0.5 m/s, from rest).  At the travel's
    forward stop, early in the composite's dive from the surface (the reference 6 m below and going away), the
    plan's first rate leaves the travel (a penalty in the plan, a hard stop in the loop), the command is cut,
    and xi still moves by dt xi_dot."""
    assert not LAWS.get(NMPC_LAW).integrators_anti_windup
    assert LAWS.get("pid").integrators_anti_windup
    settings = SimSettings(controller=NMPC_LAW, t_final=1.0, x_m_rate_max=0.5)
    inp = step_inputs(vehicle, composite(), settings)
    x = np.zeros(12)
    x[2], x[4], x[6], x[8] = 0.29, -0.3, 0.375, -0.037      # z, theta, u, w: pitching into the dive
    xc = np.array(inp["xc0"], dtype=float)
    xc[laws.XC_X_M], xc[2], xc[3] = 0.2, 0.03, -0.01       # the shifter at its forward stop, some xi
    step = closed_loop_step(vehicle, NMPC_LAW)
    _, xc_next, y = step(x, xc, 4.8, *(inp[k] for k in ("ref", "gains", "unc", "dist", "p", "opts")))
    assert float(y[OUTPUT_NAMES.index("saturated")]) == 1.0
    xs, xis = ca.SX.sym("x", 12), ca.SX.sym("xi", 2)
    xi_dot = ca.Function("o", [xs, xis], [nmpc_current.current_observer(xs, xis, 0.2, vehicle.params)[1]])
    expected = xc[2:4] + settings.dt * np.array(xi_dot(x, xc[2:4])).ravel()
    np.testing.assert_allclose(np.array(xc_next).ravel()[2:4], expected, rtol=1e-12, atol=1e-15)
    assert np.abs(expected - xc[2:4]).max() > 1e-6                     # it does move


@pytest.mark.compiles
def test_the_current_estimate_stays_near_zero_in_still_water_on_a_fast_shifter(vehicle):
    """The still-water composite at 0.5 m/s from rest (the bound's problem): there is no current, and the
    estimate stays within 1 cm/s of zero (before the observer ran through saturation: 0.11 m/s)."""
    settings = SimSettings(controller=NMPC_LAW, t_final=300.0, x_m_rate_max=0.5)
    out = compiled_step(vehicle, NMPC_LAW).run(step_inputs(vehicle, composite(), settings), settings.n_steps, 10, k0=0)
    assert out.fail_code == 0
    xs, xis, xms = ca.SX.sym("x", 12), ca.SX.sym("xi", 2), ca.SX.sym("x_m")
    c_hat = ca.Function("c", [xs, xis, xms], [nmpc_current.current_observer(xs, xis, xms, vehicle.params)[0]])
    est = np.array([np.array(c_hat(x, xc[2:4], xc[laws.XC_X_M])).ravel() for x, xc in zip(out.x, out.xc, strict=True)])
    assert np.abs(est).max() < 0.01


@pytest.mark.compiles
def test_it_flies_the_bounds_problem_at_every_speed(vehicle):
    """The bound study's runs (raw reference, nominal plant from rest, rudder at zero, default gains), composite
    and 20 m dive at 0.01-0.5 m/s: none stops (the composite stopped at 0.5 m/s: broached at 81 s), and the
    composite stays within 6 mm RMS over t >= 60 s at every speed (3.9-4.0 mm measured)."""
    study = run_bound_study(vehicle, controllers=[NMPC_LAW])
    rows = [r for r in study.rows if r["controller"] == NMPC_LAW]
    assert len(rows) == 2 * len(BOUND_SPEEDS)
    assert not [(r["scenario"], r["rate_m_s"], r["failure"]) for r in rows if r["failure"]]
    assert max(r["rms_error_m"] for r in rows if r["scenario"] == "composite") < 0.006


@pytest.mark.compiles
@pytest.mark.parametrize("scenario", list(STUDY_SCENARIOS))
def test_it_flies_the_shifter_studys_runs_at_every_speed(vehicle, scenario):
    """The shifter-speed study's runs of nmpc (heading held, reference shaped per speed, default gains), every
    speed of 0.01-0.5 m/s: none stops (the 20 m dive stopped at 0.2 m/s), each within 1 cm RMS over t >= 60 s."""
    make_ref, t_final, _ = STUDY_SCENARIOS[scenario]
    refs = [_study_reference(vehicle, make_ref(), r)[0] for r in SPEEDS]
    settings = [SimSettings(controller=NMPC_LAW, t_final=t_final, x_m_rate_max=r, heading_deg=STUDY_HEADING_DEG)
                for r in SPEEDS]
    batch = run_batch(vehicle, refs, settings, series=False, stats_from=60.0)
    assert np.all(batch.fail_code == 0), dict(zip(SPEEDS, batch.fail_code, strict=True))
    assert np.all(batch.stat("e", "rms") < 0.01)


@pytest.mark.compiles
def test_it_flies_the_robustness_studys_heaviest_depth_noise(vehicle):
    """The robustness study's `realistic, depth sigma 0.3 m` point (heading 0 held, the default estimator, seed 1,
    runs 0-2): no run stops (all three broached at 27 s: the prediction's rollouts went to NaN and the plan to
    the aft stop), and each tracks within 0.15 m RMS over t >= 60 s (0.061-0.084 m measured)."""
    env = load_environment("realistic").replace("depth_sensor", noise_m=0.3)
    runs = [SimSettings(controller=NMPC_LAW, t_final=300.0, environment=env, seed=1, run_index=k,
                        estimator=DEFAULT_ESTIMATOR, heading_deg=STUDY_HEADING_DEG) for k in range(3)]
    batch = run_batch(vehicle, composite(), runs, series=False, stats_from=60.0)
    assert np.all(batch.fail_code == 0)
    assert np.all(batch.stat("e", "rms") < 0.15)
