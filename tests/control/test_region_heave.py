"""The certified region with u and w free (issue 22): |χ|² = ξᵀQξ, the computed ball, sound certificates with heave."""

import math
import pathlib

import casadi as ca
import numpy as np
import pytest
from auvdepth.control import lyapunov_rate as lr
from auvdepth.control import region as rg
from auvdepth.control import region_check as rc
from auvdepth.control import region_estimate as rest
from auvdepth.control.bounds import load_bounds
from auvdepth.control.gains import DEFAULT_GAINS, RATE_LAW
from auvdepth.control.reference import constant, load_reference
from auvdepth.errors import InputError
from auvdepth.model import STATE_NAMES
from auvdepth.scripts.simulation.settings import SimSettings
from auvdepth.scripts.simulation.simulate import simulate

GAINS = dict(DEFAULT_GAINS[RATE_LAW])
#: check-gains' gamma for the default gains at 0.05 m/s (30 gamma_min, u_max = 1.25)
GAMMA = 30 * 1.25 ** 2 / (4 * GAINS["k1"] * GAINS["k2"])
EXAMPLES = pathlib.Path(__file__).resolve().parents[2] / "examples"
#: the default bounds file's envelope (composite flight: |w| <= 0.12 m/s) and the step file's
WIDE = rg.Envelope(1.05, 1.28, 0.12)


IX = {n: i for i, n in enumerate(STATE_NAMES)}


def _independent_violations(vehicle, envelope, c_cert, c_ball, n=2_000_000, rate=0.05, seed=11):
    """Points of the physical box (e, θ, q, d̃) × envelope with c_ball <= V < c_cert, from lyapunov_rate directly.

    No code of control/region.py: V, V̇ and ẋ_m,cmd of the closed loop at depth 20 + e, u and w drawn
    uniformly.  Returns (points kept, points violating the rate limit, the travel, or V̇ < 0).
    """
    f = lr.rate_lyapunov_function(vehicle)
    y = ca.SX.sym("y", 6)
    x = ca.SX.zeros(12)
    x[IX["z"]], x[IX["theta"]], x[IX["q"]], x[IX["u"]], x[IX["w"]] = 20 + y[0], y[1], y[2], y[4], y[5]
    out = f(x, 0, y[3], 0, 0, ca.DM([GAINS[k] for k in lr.GAIN_NAMES]), GAMMA, ca.DM(constant(20).table()))
    fm = ca.Function("indep", [y], [out[0], out[1], out[4], out[3]]).map(n)
    rng = np.random.default_rng(seed)
    half = np.array([0.4, 0.15, 0.06, 0.03])
    pts = np.vstack([rng.uniform(-half[:, None], half[:, None], (4, n)), rng.uniform(envelope.u_lo, envelope.u_hi, n),
                     rng.uniform(-envelope.w_max, envelope.w_max, n)])
    V, V_dot, x_m_dot, x_m = (np.array(a).ravel() for a in fm(pts))
    keep = (c_cert > V) & (c_ball <= V)
    bad = (np.abs(x_m_dot) >= rate) | (x_m <= vehicle["x_m_min"]) | (x_m >= vehicle["x_m_max"]) | (V_dot >= 0)
    return int(keep.sum()), int((keep & bad).sum())


def _region(vehicle, gamma=GAMMA, rate=0.05):
    return rg.region_function(vehicle, GAINS, gamma, rate, 20.0, rg.ellipsoid_map(vehicle, GAINS, gamma))


def _random_points(envelope, n, radius, seed):
    rng = np.random.default_rng(seed)
    d = rng.standard_normal((4, n))
    d *= radius * rng.uniform(0, 1, n) ** 0.25 / np.linalg.norm(d, axis=0)
    return np.vstack([d, rng.uniform(envelope.u_lo, envelope.u_hi, n), rng.uniform(-envelope.w_max, envelope.w_max, n)])


def test_quadratic_factors_complete_the_square_and_give_vdot(vehicle):
    """|χ|² = ξᵀQ(u)ξ (Q from lyapunov_rate.quadratic_form, a second way) and V̇ = −|χ|² + residual over the wide envelope."""
    fn = _region(vehicle)
    z = np.hstack([_random_points(WIDE, 2000, 0.6, seed=3), _random_points(WIDE, 2000, 0.03, seed=4)])
    vals = np.array(fn.map(z.shape[1])(z))
    zeta, chi = vals[6:10], vals[10:14]
    xi = zeta / np.array([1, math.sqrt(GAMMA), math.sqrt(GAMMA), math.sqrt(GAMMA)])[:, None]
    quad = np.array([xi[:, j] @ lr.quadratic_form(GAINS, z[4, j], GAMMA)[0] @ xi[:, j] for j in range(z.shape[1])])
    assert np.allclose(np.sum(chi ** 2, axis=0), quad, rtol=1e-10, atol=1e-15)
    V_dot, residual = vals[1], vals[4]
    assert np.allclose(V_dot, -np.sum(chi ** 2, axis=0) + residual, rtol=1e-8, atol=1e-13)
    outside = vals[0] > 1e-4                 # outside the ball: the residual stays below |χ|², so V̇ < 0 there
    assert np.max(residual[outside] / np.sum(chi[:, outside] ** 2, axis=0)) < 1.0


def test_heave_moves_the_equilibrium_and_the_ball_holds_the_points_found(vehicle):
    """With |w| <= 0.12, V̇ >= 0 at points near the origin (so a ball is needed); the ball is 10 times their V."""
    fn = _region(vehicle)
    ball = rc.ball_level(fn, WIDE, 0.08)
    assert ball["c_vdot"] > 0 and ball["c_ball"] >= rc.BALL_MARGIN * ball["c_vdot"]
    at = np.array(fn(np.array(ball["vdot_point"]))).ravel()
    assert at[1] >= 0 and at[0] == pytest.approx(ball["c_vdot"])
    frozen = rc.ball_level(fn, rg.Envelope.frozen(vehicle["U0"]), 0.08)
    assert frozen["c_vdot"] == 0 and frozen["c_ball"] == pytest.approx(rg.BALL_FRACTION * 0.08)


@pytest.mark.slow
def test_a_heave_certificate_stopped_early_is_still_sound(vehicle):
    """A small budget on the step envelope: the level it proves holds at 2·10⁵ points, and at independent ones."""
    env = rg.Envelope(1.2, 1.28, 0.005)
    fn = _region(vehicle)
    ball = rc.ball_level(fn, env, 0.0805)["c_ball"]
    cert = rg.certify(vehicle, GAINS, GAMMA, 0.05, env, 0.0805, max_enclosed=200_000, progress=None, c_ball=ball)
    assert cert.vdot_proven and cert.c_ball == ball and ball < cert.c_cert < cert.c_upper
    check = rest.check_inside(fn, env, cert.c_cert, ball, n_points=200_000, seed=22)
    assert check["n_points"] == 200_000 and check["n_violations"] == 0
    assert check["max_rate_use"] < 1 and check["max_vdot_outside_ball"] < 0
    kept, bad = _independent_violations(vehicle, env, cert.c_cert, ball)
    assert kept > 1000 and bad == 0


def test_the_step_bounds_file_covers_a_step_run(vehicle):
    """examples/bounds_step.toml holds u and w of the 6.8 cm step it was measured on (rate law, 0.05 m/s)."""
    bounds = load_bounds(EXAMPLES / "bounds_step.toml")
    run = simulate(vehicle, load_reference(EXAMPLES / "step_68mm.toml"),
                   SimSettings(controller=RATE_LAW, t_final=400.0, x_m_rate_max=0.05))
    late = run.t >= 150
    w, u, e = (run.col(k)[late] for k in ("w", "u", "e"))
    assert np.abs(w).max() <= bounds["Delta_w"] and np.abs(w).max() > 0.2 * bounds["Delta_w"]
    assert bounds["u_min"] <= u.min() and u.max() <= max(bounds["u_max"], vehicle["U0"])
    assert e.min() < -0.05                                      # the step is there


@pytest.mark.slow
def test_check_gains_certifies_the_step_envelope_with_a_ball(vehicle):
    """check-gains' region on the step envelope at 0.05 m/s: converged, ultimately bounded, checked on 10⁶ points."""
    bounds = load_bounds(EXAMPLES / "bounds_step.toml")
    env = rg.Envelope.from_bounds(bounds, vehicle["U0"])
    r = rc.certified_region(vehicle, GAINS, GAMMA, 0.05, env, rc.budget_for(env), n_check=1000, progress=None)
    assert r["ultimately_bounded"] and r["c_cert"] > 10 * r["c_ball"] and r["ratio"] > 0.5
    assert "w any constant in [-0.005, 0.005]" in r["w_model"]
    check = rest.check_inside(_region(vehicle), env, r["c_cert"], r["c_ball"], n_points=1_000_000, seed=22)
    assert check["n_violations"] == 0 and check["max_vdot_outside_ball"] < 0
    kept, bad = _independent_violations(vehicle, env, r["c_cert"], r["c_ball"])
    assert kept > 10_000 and bad == 0
    kept, bad = _independent_violations(vehicle, env, 2 * r["c_estimate"], r["c_ball"])
    assert bad > 0                                              # the independent check can fail


def test_a_surge_envelope_reaching_zero_is_refused_in_one_line(vehicle):
    """u_min = 0 would divide the search box's scale by zero: one clear error instead."""
    with pytest.raises(InputError, match="positive surge speed"):
        rg.certify(vehicle, GAINS, GAMMA, 0.05, rg.Envelope(0.0, 1.28, 0.0), 0.08, progress=None)
