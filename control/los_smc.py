"""LOS + sliding-mode pitch control: a reconstruction of the paper's comparison controller (Tran et al. 2019).

The paper compares its backstepping law with the controller of Tran et al. (2019), which it places among
the sliding-mode designs for the depth plane, with line-of-sight (LOS) guidance in the vertical plane,
"an indirect strategy to control depth through pitch angle control" (Section 1).  It does not print
that law, and its text could not be found, so this is a reconstruction from those statements:

- guidance, vertical-plane LOS: ``theta_d = atan(e / Delta)``, clipped to ``+-theta_max``;
- pitch loop, sliding mode on the depth-plane model (eq. 13, ``q_dot = f_q + g_q x_G + d``):
  the surface ``s = q_tilde + lambda theta_tilde`` with ``theta_tilde = theta - theta_d`` and
  ``q_tilde = q - theta_d_dot``; the equivalent control makes ``s_dot = 0`` on the nominal model, and
  a switching term ``-K sat(s / Phi)`` with a boundary layer of width Phi replaces ``sign(s)`` so that
  the counterweight does not chatter:

      x_G = (-f_q + theta_d_ddot - lambda q_tilde - K sat(s / Phi)) / g_q.

``theta_d_dot`` and ``theta_d_ddot`` are derivatives along the model by AD (the kinematics of eq. 1 and
u_dot = v_dot = w_dot = 0), as for the backstepping law.  The law has no disturbance observer: inside
the boundary layer, with the law's x_G, q_dot = f_q + g_q x_G + d = theta_d_ddot - lambda q_tilde
- (K/Phi) s + d, so s_dot = -(K/Phi) s + d and a constant d leaves s_ss = +Phi d / K, hence a steady
pitch error and a depth offset (``tests/control/test_los_smc_notes.py`` checks the sign).

What the defaults make of it (say it wherever a verdict compares with the paper's "Tran 2019"):

- with K = Phi = 1 the law stays inside its boundary layer (|s| < Phi) after the transient, where
  ``-K sat(s/Phi) = -(K/Phi) s``: it is then a feedback-linearised PD pitch loop, not a sliding mode;
- the LOS guidance has no path-angle feed-forward (theta_d = atan(e/Delta) is zero at e = 0), so on a
  ramp z_d_dot the vehicle needs a pitch of asin(z_d_dot/u) that only an error can ask for: it lags by
  about Delta tan(asin(z_d_dot/u)), 0.5 m for a 0.3 m/s ramp at u = 1.28 m/s and Delta = 2 m, by
  construction (:func:`ramp_lag`).
"""

from __future__ import annotations

import math

import casadi as ca

from ..model.dynamics import IX

#: Gain names in gain-vector order (the law's registration, auvdepth.control.laws, gives their defaults).
GAIN_NAMES = ("lambda", "K", "Phi", "lookahead", "theta_max")
LABEL = "LOS + SMC (a reconstruction of Tran et al. 2019)"


def sat(v):
    """Unit saturation, the boundary-layer replacement of sign(v)."""
    return ca.fmin(ca.fmax(v, -1), 1)


def los_smc_x_G(x, e, s_vec, s_dot, f_q, g_q, gains):
    """Desired x_G of the LOS + SMC law and its diagnostics.

    Parameters
    ----------
    x : casadi.SX
        Measured 6-DOF state (12).
    e : casadi.SX
        Depth error z - z_d (eq. 16).
    s_vec, s_dot : casadi.SX
        The variables ``(x, t)`` the law depends on and their rates along the model, for AD.
    f_q, g_q : casadi.SX
        The controller's depth-plane model (eq. 12), g_q already guarded away from 0.
    gains : casadi.SX
        Gain vector; the first five entries are :data:`GAIN_NAMES`.

    Returns
    -------
    tuple
        ``(x_G, diag)`` with diag entries theta_d, theta_d_dot, alpha (= theta_tilde), beta (= s),
        q_d (= theta_d_dot, the pitch rate on the surface's target) and q_d_dot (= theta_d_ddot).
    """
    lam, K, Phi, lookahead, th_max = (gains[i] for i in range(5))
    theta_d = ca.fmin(ca.fmax(ca.atan(e / lookahead), -th_max), th_max)      # vertical-plane LOS
    theta_d_dot = ca.jtimes(theta_d, s_vec, s_dot)
    theta_d_ddot = ca.jtimes(theta_d_dot, s_vec, s_dot)
    theta_tilde = x[IX["theta"]] - theta_d
    q_tilde = x[IX["q"]] - theta_d_dot
    s = q_tilde + lam * theta_tilde                                          # sliding surface
    # s_dot = f_q + g_q x_G - theta_d_ddot + lambda q_tilde = -K sat(s / Phi) on the nominal model
    x_G = (-f_q + theta_d_ddot - lam * q_tilde - K * sat(s / Phi)) / g_q
    return x_G, {"theta_d": theta_d, "theta_d_dot": theta_d_dot, "alpha": theta_tilde, "beta": s,
                 "q_d": theta_d_dot, "q_d_dot": theta_d_ddot}


def ramp_lag(z_d_dot: float, u: float, lookahead: float) -> float:
    """Steady depth lag of the LOS guidance on a ramp, m: Delta tan(asin(z_d_dot / u)).

    Without path-angle feed-forward, theta_d = atan(e / Delta) must itself supply the pitch
    asin(z_d_dot / u) that descends at z_d_dot (eq. 1 with w = 0), so e settles at this value.
    """
    return lookahead * math.tan(math.asin(z_d_dot / u))
