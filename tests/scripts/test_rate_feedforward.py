"""The rate-aware law's path-angle feed-forward, preview and Euler-consistent q_d (issue 23).

Before issue 23 the reference rate sat inside the bounded pitch's tanh, which compressed it: the law
lagged 2-5 cm on the composite's ramp and cosine, and the slow turn left a steady pitch error (5.5 mm on
the 20 m dive). The thresholds below sit between the old law's values (given in each test) and the new.
"""

import math

import casadi as ca
import numpy as np
import pytest
from auvdepth.control import laws, region
from auvdepth.control import reference as R
from auvdepth.control.gains import DEFAULT_GAINS, N_GAINS, RATE_LAW, gain_vector
from auvdepth.model import STATE_NAMES
from auvdepth.scripts.simulation.metrics import compute_metrics
from auvdepth.scripts.simulation.settings import SimSettings
from auvdepth.scripts.simulation.simulate import simulate
from auvdepth.scripts.studies.optimal.compare import decompose

pytestmark = pytest.mark.compiles
IX = {n: i for i, n in enumerate(STATE_NAMES)}
GAINS = DEFAULT_GAINS[RATE_LAW]


def _theta_d_fn(vehicle):
    x, xc, t = ca.SX.sym("x", 12), ca.SX.sym("xc", laws.N_XC), ca.SX.sym("t")
    table, gains = ca.SX.sym("ref", R.MAX_SEGMENTS * R.ROW), ca.SX.sym("g", N_GAINS)
    _, _, diag = laws.law(RATE_LAW, laws.LawCall(x, xc, t, table, gains, ca.DM([1, 1]), vehicle.params))
    return ca.Function("f", [x, t, table, gains], [diag["theta_d"], diag["q_d"], diag["alpha"], diag["theta_d_dot"]])


def test_theta_d_flies_the_path_angle_exactly_on_a_ramp(vehicle):
    """At e = 0, w = 0 on a ramp theta_d is asin(-z_d_dot / u): the old tanh gave 2.9 % less at 0.2 m/s."""
    f = _theta_d_fn(vehicle)
    g = gain_vector(RATE_LAW)
    for rate, u in ((-0.2, 1.28), (0.31, 1.2), (0.1, 0.9)):
        ref = R.Reference("ramp", ((0.0, 10.0, rate, 0.0, 0.0, 0.0),))
        t = 40.0
        x = np.zeros(12)
        x[IX["z"]], x[IX["u"]] = ref.evaluate(np.array([t]))[0][0], u
        theta_d = float(f(x, t, ref.table(), g)[0])
        assert theta_d == pytest.approx(math.asin(-rate / u), rel=1e-12)
        old = GAINS["theta_max"] * math.tanh(-rate / (u * GAINS["theta_max"]))
        assert abs(old - theta_d) > 1e-3 * abs(theta_d)            # the old law fell short: the test can fail


def test_constant_reference_law_is_the_issue_10_one(vehicle):
    """At a constant depth theta_d is theta_max tanh((k1 e + w cos theta)/(max(u, u_min) theta_max)) (issue 10)."""
    f = _theta_d_fn(vehicle)
    g = gain_vector(RATE_LAW)
    rng = np.random.default_rng(23)
    table = R.constant(20.0).table()
    for _ in range(50):
        x = np.zeros(12)
        x[IX["z"]], x[IX["theta"]] = 20 + rng.uniform(-2, 2), rng.uniform(-0.5, 0.5)
        x[IX["u"]], x[IX["w"]] = rng.uniform(0, 1.5), rng.uniform(-0.2, 0.2)
        theta_d = float(f(x, rng.uniform(0, 300), table, g)[0])
        e = x[IX["z"]] - 20
        th_max = GAINS["theta_max"]
        arg = (GAINS["k1"] * e + x[IX["w"]] * math.cos(x[IX["theta"]])) / (max(x[IX["u"]], GAINS["u_min"]) * th_max)
        assert theta_d == pytest.approx(th_max * math.tanh(arg), rel=1e-12, abs=1e-15)


def test_preview_turns_the_pitch_before_a_kink_and_keeps_it_bounded(vehicle):
    """The composite's kink at t = 100 s (z_d_dot -0.2 -> 0): theta_d moves from T/2 before it, inside theta_max."""
    f = _theta_d_fn(vehicle)
    g = gain_vector(RATE_LAW)
    ref = R.composite()
    half = GAINS["T_preview"] / 2
    x = np.zeros(12)
    x[IX["u"]] = 1.28
    out = {}
    for t in (100 - half - 0.5, 100 - half / 2, 100.0, 100 + half / 2, 100 + half + 0.5):
        x[IX["z"]] = ref.evaluate(np.array([t]))[0][0]
        out[t] = float(f(x, t, ref.table(), g)[0])
    ts = sorted(out)
    assert out[ts[0]] == pytest.approx(math.asin(0.2 / 1.28), rel=1e-9)      # before the window: the ramp's angle
    assert out[ts[0]] > out[ts[1]] > out[ts[2]] > out[ts[3]] > out[ts[4]]     # turning through the window
    assert 0 < out[100.0] < out[ts[0]]                                        # already half-way at the kink
    big = np.array(x)
    big[IX["z"]] += 50.0                                                      # a huge error: still bounded
    assert abs(float(f(big, 100.0, ref.table(), g)[0])) <= GAINS["theta_max"]


def test_q_d_is_euler_consistent(vehicle):
    """theta_dot = q cos(phi) - r sin(phi) (eq. 1): at q = q_d the law's pitch error obeys alpha_dot = -k2 alpha.

    The old q_d = -k2 alpha + theta_d_dot left r sin(phi) + q_d (1 - cos(phi)) over, hence the dive's offset.
    """
    f = _theta_d_fn(vehicle)
    g = gain_vector(RATE_LAW)
    rng = np.random.default_rng(3)
    table = R.composite().table()
    worst_old = 0.0
    for _ in range(30):
        x = np.zeros(12)
        x[IX["z"]], x[IX["theta"]], x[IX["phi"]] = rng.uniform(5, 30), rng.uniform(-0.4, 0.4), rng.uniform(-0.3, 0.3)
        x[IX["u"]], x[IX["w"]], x[IX["r"]] = rng.uniform(0.8, 1.4), rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1)
        _, q_d, alpha, theta_d_dot = (float(v) for v in f(x, rng.uniform(0, 300), table, g))
        phi, r = x[IX["phi"]], x[IX["r"]]
        theta_dot = q_d * math.cos(phi) - r * math.sin(phi)
        assert theta_dot - theta_d_dot == pytest.approx(-GAINS["k2"] * alpha, rel=1e-9, abs=1e-12)
        old_q_d = -GAINS["k2"] * alpha + theta_d_dot
        worst_old = max(worst_old, abs(old_q_d * math.cos(phi) - r * math.sin(phi) - theta_d_dot + GAINS["k2"] * alpha))
    assert worst_old > 1e-3                                                   # the check can fail


def test_region_function_at_constant_depth_has_no_feedforward_operations(vehicle):
    """The certified region (check-gains) is built on the constant-depth law: its graph holds no asin/atanh."""
    f = region.region_function(vehicle, dict(GAINS), 236.0, 0.05)
    ops = {f.instruction_id(k) for k in range(f.n_instructions())}
    assert ca.OP_ASIN not in ops and ca.OP_ATANH not in ops
    assert ca.OP_TANH in ops                                                  # the bounded feedback is there


def _composite(vehicle, rate):
    run = simulate(vehicle, R.composite(), SimSettings(controller=RATE_LAW, t_final=300.0, x_m_rate_max=rate))
    return compute_metrics(run), decompose(run.t, run.col("e"), "composite")


def test_composite_smooth_parts_no_longer_lag(vehicle):
    """0.05 m/s: the old law had ramp 13.4e-3 and cosine 168e-3 m^2 s of int e^2, RMS 53.7 mm; now < 2e-3 each."""
    m, parts = _composite(vehicle, 0.05)
    assert parts["ramp"]["integral_m2s"] < 2e-3
    assert parts["cosine"]["integral_m2s"] < 2e-3
    assert m["rms_error_m"] < 0.030


def test_slow_shifter_does_not_limit_cycle(vehicle):
    """0.01 m/s: the old law had 249 mm RMS; a preview of 4-6 s limit-cycles there (370-383 mm), 12 s does not."""
    m, _ = _composite(vehicle, 0.01)
    assert m["rms_error_m"] < 0.1


def test_dive_steady_offset_is_gone(vehicle):
    """20 m dive at 0.05 m/s: the slow turn left 5.8 mm with the old q_d; the Euler-consistent one < 2 mm."""
    run = simulate(vehicle, R.constant(20.0), SimSettings(controller=RATE_LAW, t_final=100.0, x_m_rate_max=0.05))
    assert abs(compute_metrics(run)["steady_state_error_m"]) < 0.002
