"""The LOS + SMC notes of issue 22: the boundary-layer offset s_ss = +Phi d / K, and the ramp lag of the LOS guidance."""

import math

import casadi as ca
import numpy as np
import pytest
from auvdepth.control import los_smc
from auvdepth.control.laws import assumed_state_derivative
from auvdepth.control.reference import composite
from auvdepth.model import STATE_NAMES
from auvdepth.scripts.simulation.settings import SimSettings
from auvdepth.scripts.simulation.simulate import simulate

IX = {n: i for i, n in enumerate(STATE_NAMES)}


def _s_dot(lam, K, Phi, d, theta_tilde):
    """s_dot of the law's closed loop (q_dot = f_q + g_q x_G + d, eq. 13) at a level, still state with q = 0."""
    x, t, f_q, g_q = ca.SX.sym("x", 12), ca.SX.sym("t"), ca.SX.sym("f_q"), ca.SX.sym("g_q")
    e = x[IX["z"]] - 20
    gains = ca.vertcat(lam, K, Phi, 2.0, 1.2)
    x_G, diag = los_smc.los_smc_x_G(x, e, ca.vertcat(x, t), ca.vertcat(assumed_state_derivative(x), 1), f_q, g_q,
                                    gains)
    q_dot = f_q + g_q * x_G + d
    # s = q - theta_d_dot + lam (theta - theta_d); at u = v = w = 0, z_dot = 0 so theta_d is constant
    s_dot = q_dot - diag["q_d_dot"] + lam * (x[IX["q"]] - diag["theta_d_dot"])
    fn = ca.Function("s", [x, t, f_q, g_q], [diag["beta"], s_dot])
    xv = np.zeros(12)
    xv[IX["z"]] = 20.7
    theta_d = math.atan(0.7 / 2.0)
    xv[IX["theta"]] = theta_d + theta_tilde
    s, sd = (float(v) for v in fn(xv, 0.0, 0.37, -1.9))      # arbitrary f_q, g_q: they cancel
    return s, sd


@pytest.mark.parametrize("d", [0.05, -0.08])
def test_boundary_layer_offset_is_plus_phi_d_over_k(d):
    lam, K, Phi = 0.8, 1.0, 1.0
    s, sd = _s_dot(lam, K, Phi, d, theta_tilde=Phi * d / K / lam)       # q = 0: s = lam theta_tilde = +Phi d / K
    assert s == pytest.approx(Phi * d / K) and sd == pytest.approx(0.0, abs=1e-12)
    s, sd = _s_dot(lam, K, Phi, d, theta_tilde=-Phi * d / K / lam)      # the sign printed before: not an equilibrium
    assert abs(sd) == pytest.approx(2 * abs(d))


def test_ramp_lag_of_the_los_guidance():
    """0.3 m/s ramp, u = 1.28 m/s, lookahead 2 m: the e at which atan(e / Delta) gives the ramp's pitch, about 0.5 m."""
    lag = los_smc.ramp_lag(0.3, 1.28, 2.0)
    e = np.linspace(0, 2, 2_000_001)
    e_eq = e[np.argmin(np.abs(1.28 * np.sin(np.arctan(e / 2.0)) - 0.3))]   # u sin(theta_d(e)) = z_d_dot
    assert lag == pytest.approx(e_eq, abs=2e-6) and lag == pytest.approx(0.48, abs=0.01)


def test_default_gains_keep_los_smc_inside_its_boundary_layer(vehicle):
    """K = Phi = 1: |s| < Phi over the whole composite run, so sat(s/Phi) = s/Phi: a feedback-linearised PD loop."""
    result = simulate(vehicle, composite(), SimSettings(controller="los-smc", t_final=300.0), backend="generated")
    assert np.max(np.abs(result.col("beta"))) < 1.0
