"""The certified region level of backstepping-ndo-rate: below every violation a dense scan finds, checked on 10⁶ points."""

import json
import math
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest
from auvdepth.codegen.region_sweep import CompiledRegion
from auvdepth.control import lyapunov_rate as lr
from auvdepth.control import region as rg
from auvdepth.control import region_check as rc
from auvdepth.control import region_estimate as rest
from auvdepth.control.gains import DEFAULT_GAINS, RATE_LAW
from auvdepth.control.reference import constant
from auvdepth.model import STATE_NAMES

IX = {n: i for i, n in enumerate(STATE_NAMES)}
GAINS = dict(DEFAULT_GAINS[RATE_LAW])
GAMMA_MIN = 1.25 ** 2 / (4 * GAINS["k1"] * GAINS["k2"])
#: gamma that check-gains chooses for the default gains at each speed (multiples of the smallest)
GAMMA = {0.05: 30 * GAMMA_MIN, 0.02: 100 * GAMMA_MIN, 0.5: 10 * GAMMA_MIN}
#: the violating point of issue 22 at 0.05 m/s: (e, theta, q, d~), V = 0.081, |x_m rate| = 0.0514
ISSUE_POINT = (-0.094, -0.039, -0.0025, 0.014)


def _independent_functions(vehicle, gamma, rate, n):
    """y = (e, theta, q, d~) -> (V, |x_m_cmd rate|, x_m_cmd) from the closed loop of lyapunov_rate directly, mapped."""
    f = lr.rate_lyapunov_function(vehicle)
    y = ca.SX.sym("y", 4)
    x = ca.SX.zeros(12)
    x[IX["z"]], x[IX["theta"]], x[IX["q"]], x[IX["u"]] = 20 + y[0], y[1], y[2], vehicle["U0"]
    out = f(x, 0, y[3], 0, 0, ca.DM([GAINS[k] for k in lr.GAIN_NAMES]), gamma, ca.DM(constant(20).table()))
    return ca.Function("indep", [y], [out[0], ca.fabs(out[4]), out[3]]).map(n)


def _ray_scan_violations(vehicle, gamma, rate, n_rays=8000, n_radii=150, seed=5):
    """Dense ray scan in (e, theta, q, d~) (no code of control/region.py): V at every violating point found."""
    rng = np.random.default_rng(seed)
    d = rng.standard_normal((4, n_rays))
    d /= np.linalg.norm(d, axis=0)
    d *= np.array([1.0, 0.3, 0.1, 0.05])[:, None]
    fm = _independent_functions(vehicle, gamma, rate, n_rays)
    lo, hi = vehicle["x_m_min"], vehicle["x_m_max"]
    found = []
    for r in np.geomspace(1e-3, 1.0, n_radii):
        V, xmd, xm = (np.array(a).ravel() for a in fm(d * r))
        bad = (xmd >= rate) | (xm <= lo) | (xm >= hi)
        found.append(V[bad])
    return np.concatenate(found)


@pytest.fixture(scope="module")
def regions(vehicle):
    env = rg.Envelope.frozen(vehicle["U0"])
    return {rate: rc.certified_region(vehicle, GAINS, GAMMA[rate], rate, env, n_check=1000,
                                      progress=None) for rate in (0.05, 0.02)}


@pytest.mark.slow
@pytest.mark.parametrize("rate", [0.05, 0.02])
def test_certified_level_lies_below_every_violation_of_a_dense_scan(vehicle, regions, rate):
    r = regions[rate]
    assert r["c_cert"] > 0 and r["certificate"]["n_evaluated"] <= rg.MAX_ENCLOSED + 8192
    assert r["c_cert"] <= r["c_estimate"] and r["ratio"] > 0.5
    bad = _ray_scan_violations(vehicle, GAMMA[rate], rate)
    assert bad.size > 1000                     # the scan does reach the violations
    assert r["c_cert"] < bad.min()
    assert r["step_m"] < r["step_estimate_m"]


@pytest.mark.slow
def test_the_issue_point_violates_and_lies_above_the_certificate(vehicle, regions):
    V, xmd, _ = (float(np.array(a).ravel()[0]) for a in _independent_functions(vehicle, GAMMA[0.05], 0.05, 1)(
        np.array(ISSUE_POINT)))
    assert pytest.approx(0.0817, abs=5e-4) == V and xmd == pytest.approx(0.0514, abs=2e-4) and xmd > 0.05
    assert regions[0.05]["c_cert"] < V


@pytest.mark.slow
@pytest.mark.parametrize("rate", [0.05, 0.02])
def test_a_million_points_inside_the_certified_set_keep_the_rate_limit_and_vdot_negative(vehicle, regions, rate):
    """The independent check: 10^6 points with V < c_cert (seed 7), rate limit kept and V_dot < 0 everywhere."""
    gamma = GAMMA[rate]
    fn = rg.region_function(vehicle, GAINS, gamma, rate, 20.0, rg.ellipsoid_map(vehicle, GAINS, gamma))
    check = rest.check_inside(fn, rg.Envelope.frozen(vehicle["U0"]), regions[rate]["c_cert"], 0.0,
                              n_points=1_000_000, seed=7)
    assert check["n_points"] == 1_000_000
    assert check["n_violations"] == 0
    assert check["max_rate_use"] < 1 and check["max_vdot_outside_ball"] < 0
    assert check["max_rate_use"] > 0.8           # the points do reach out to where the limit binds


@pytest.mark.slow
def test_fast_shifter_is_certified_too(vehicle):
    r = rc.certified_region(vehicle, GAINS, GAMMA[0.5], 0.5, rg.Envelope.frozen(vehicle["U0"]),
                            n_check=1000, progress=None)
    assert 0 < r["c_cert"] <= r["c_estimate"] and math.isfinite(r["ratio"])
    assert r["step_m"] > 0.1


def test_refinement_never_raises_the_sampled_level_and_confirms_its_point(vehicle):
    gamma = GAMMA[0.05]
    fn = rg.region_function(vehicle, GAINS, gamma, 0.05, 20.0, rg.ellipsoid_map(vehicle, GAINS, gamma))
    env = rg.Envelope.frozen(vehicle["U0"])
    est = rest.sampled_level(fn, env, math.inf, n_rays=500, n_radii=60)
    assert est["c_estimate"] <= est["c_scan"]
    vals = np.array(fn(est["z"])).ravel()
    assert rg.violates(vals[:, None], math.inf)[0] and vals[0] == pytest.approx(est["c_estimate"], rel=1e-9)
    if est["c_refined"] is not None:
        assert est["c_refined"] < est["c_scan"]


def test_certificate_soundness_on_a_small_budget(vehicle):
    """Even stopped early, c_cert is a lower bound: no scanned violation below it (15,000 boxes)."""
    gamma = GAMMA[0.05]
    cert = rg.certify(vehicle, GAINS, gamma, 0.05, rg.Envelope.frozen(vehicle["U0"]), 0.0805, max_enclosed=15000,
                      progress=None)
    assert 0 <= cert.c_cert <= cert.c_upper <= 0.0805
    bad = _ray_scan_violations(vehicle, gamma, 0.05, n_rays=2000, n_radii=60)
    assert cert.c_cert < bad.min()


def test_envelope_from_bounds_holds_U0():
    env = rg.Envelope.from_bounds({"u_min": 1.05, "u_max": 1.25, "Delta_w": 0.12}, 1.28)
    assert (env.u_lo, env.u_hi, env.w_max) == (1.05, 1.28, 0.12)
    assert rg.Envelope.frozen(1.28).as_dict() == {"u_lo": 1.28, "u_hi": 1.28, "w_max": 0.0}


@pytest.mark.slow
def test_design_gains_min_step_uses_the_certified_step(tmp_path):
    """--min-step: the chosen gains certify the step (exit 0); a step no candidate certifies is exit 1, one line."""
    base = [sys.executable, "-m", "auvdepth", "design-gains", "--rate", "0.05", "--generations", "0", "--population", "4",
            "--montecarlo", "0"]
    r = subprocess.run([*base, "--min-step", "0.02", "--json"], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["min_step_met"] and out["certified_step_m"]["0.05"] >= 0.02
    r = subprocess.run([*base, "--min-step", "1.0"], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 1 and "NO candidate of the 1 cheapest certifies 1 m" in r.stderr


def test_vdot_bound_of_the_certificate_holds_pointwise_over_the_envelope(vehicle):
    """V_dot (by AD) = -xi'Q(u)xi + residual at random (eta, u, w), and so V_dot <= -lambda V + residual.

    The certificate proves V_dot < 0 from this bound with the residual enclosed; a wrong residual
    (here: without its delta_q term, or with the sign of the quadratic part flipped) breaks the identity.
    """
    gamma = GAMMA[0.05]
    fn = rg.region_function(vehicle, GAINS, gamma, 0.05, 20.0, rg.ellipsoid_map(vehicle, GAINS, gamma))
    rng = np.random.default_rng(3)
    n = 2000
    d = rng.standard_normal((4, n))
    z = np.vstack([d / np.linalg.norm(d, axis=0) * rng.uniform(0, 0.5, n), rng.uniform(1.05, 1.28, n),
                   rng.uniform(-0.12, 0.12, n)])
    vals = np.array(fn.map(n)(z))
    V, V_dot, residual, guard, zeta = vals[0], vals[1], vals[4], vals[5], vals[6:10]
    xi = zeta / np.array([1.0, math.sqrt(gamma), math.sqrt(gamma), math.sqrt(gamma)])[:, None]
    quad = np.array([xi[:, j] @ lr.quadratic_form(GAINS, z[4, j], gamma)[0] @ xi[:, j] for j in range(n)])
    assert np.all(guard == 0)
    np.testing.assert_allclose(V, 0.5 * np.sum(zeta ** 2, axis=0), rtol=1e-12)
    np.testing.assert_allclose(V_dot, -quad + residual, rtol=1e-9, atol=1e-12)
    assert np.max(np.abs(V_dot + quad)) > 1e-4            # the residual is not zero: it carries w and p_e
    lam = lr.decay_rate(GAINS, 1.28, gamma, 1.05)
    assert np.all(V_dot <= -lam * V + residual + 1e-12)


@pytest.mark.slow
def test_vdot_is_proven_outside_the_stated_ball(vehicle):
    """The certificate proves V_dot < 0 for c_ball <= V < c_cert, checked at 2*10^5 points of that shell."""
    gamma = GAMMA[0.05]
    cert = rg.certify(vehicle, GAINS, gamma, 0.05, rg.Envelope.frozen(vehicle["U0"]), 0.0805, progress=None)
    assert cert.vdot_proven and cert.converged and 0 < cert.c_ball < cert.c_cert / 50
    assert "V_dot" in cert.as_dict()["method"]
    fn = rg.region_function(vehicle, GAINS, gamma, 0.05, 20.0, rg.ellipsoid_map(vehicle, GAINS, gamma))
    check = rest.check_inside(fn, rg.Envelope.frozen(vehicle["U0"]), cert.c_cert, cert.c_ball, n_points=200_000,
                              seed=9)
    assert check["n_violations"] == 0 and check["max_vdot_outside_ball"] < 0


@pytest.mark.slow
def test_without_decay_nothing_is_proven_but_the_rate_part_alone_would_be(vehicle):
    """gamma just above condition R2's bound at u_max = 1.25 leaves the quadratic part indefinite at U0 = 1.28
    (decay < 0): the V_dot proof must then fail everywhere outside the ball, while the rate part alone
    certifies a positive level at the same gamma."""
    gamma = 1.02 * GAMMA_MIN
    env = rg.Envelope.frozen(vehicle["U0"])
    with_vdot = rg.certify(vehicle, GAINS, gamma, 0.5, env, 0.1036, max_enclosed=8000, progress=None)
    rate_only = rg.certify(vehicle, GAINS, gamma, 0.5, env, 0.1036, max_enclosed=8000, progress=None,
                           prove_vdot=False)
    assert with_vdot.decay_rate < 0 and with_vdot.c_cert <= with_vdot.c_ball
    assert rate_only.c_cert > 0.01 and rate_only.c_ball is None and not rate_only.vdot_proven


def test_compiled_region_sweep_gives_the_virtual_machines_values_and_check(vehicle):
    """figures' 10^7-point sweep runs the region function compiled: same values, same check on the same points."""
    gamma = GAMMA[0.05]
    fn = rg.region_function(vehicle, GAINS, gamma, 0.05, 20.0, rg.ellipsoid_map(vehicle, GAINS, gamma))
    compiled = CompiledRegion(fn)
    z = np.random.default_rng(2).uniform(-0.3, 0.3, (6, 5000))
    z[4], z[5] = np.linspace(1.05, 1.28, 5000), np.linspace(-0.12, 0.12, 5000)
    np.testing.assert_allclose(compiled(z), np.array(fn.map(5000)(z)), rtol=1e-12, atol=1e-15)
    env = rg.Envelope.frozen(vehicle["U0"])
    a = rest.check_inside(fn, env, 0.0656, 8e-4, n_points=20_000, seed=7, chunk=10_000)
    b = rest.check_inside(fn, env, 0.0656, 8e-4, n_points=20_000, seed=7, chunk=10_000, evaluate=compiled)
    assert a == b and a["max_rate_use"] > 0.5
