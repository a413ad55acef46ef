"""Depth-plane model (eqs. 9-13), derived from the 6-DOF model by AD.

The pitch row (eq. 10 = eqs. 2e + 3e) of
:func:`auvdepth.model.dynamics.dynamics_residual` is taken with the paper's
assumptions u_dot = w_dot = p = v = r = phi = 0 substituted symbolically, and
solved for q_dot.  The result is affine in x_G (eq. 12):

    q_dot = f_q + g_q x_G + d,

with ``f_q`` the part at x_G = 0 and ``g_q = d q_dot / d x_G``; nothing of
eq. 11 is retyped.  ``d`` is what the depth-plane model misses and is computed
along any 6-DOF trajectory as ``q_dot - f_q - g_q x_G``.
"""

from __future__ import annotations

import casadi as ca

from ..model import mechanisms
from ..model.dynamics import IX, dynamics_residual
from ..model.parameters import Vehicle


def depth_plane_terms(x, p):
    """f_q and g_q of eq. 12 as SX expressions of the measured state.

    Parameters
    ----------
    x : casadi.SX
        6-DOF state (12); only theta, u, w, q enter (the assumptions remove the rest).
    p : mapping
        Parameters by flat name (floats or SX).

    Returns
    -------
    tuple
        ``(f_q, g_q)``.

    Notes
    -----
    Eq. 12 as printed lists only part of f_q; the derivation (seed-notes.md)
    gives every term of eq. 11 except the x_G one: (X_udot - Z_wdot + M_uwl +
    M_uwf) u w + (M_uqf - Z_qdot) u q + M_ww w|w| + M_qq q|q| - m z_G w q -
    z_G W sin(theta) + x_B B cos(theta), all over I_yy - M_qdot.
    """
    # The paper's depth plane has a constant I_yy: with the vehicle file's counterweight-inertia switch on,
    # the plant's I_yy(x_m) differs from the controller's model, and that difference is part of d.
    p = dict(p, counterweight_inertia=0.0)
    x_G = ca.SX.sym("x_G")
    q_dot = ca.SX.sym("q_dot")
    # eq. 11 assumptions: u_dot = w_dot = p = v = r = phi = 0 (and the other accelerations drop out)
    xa = ca.SX(x)
    for name in ("phi", "v", "p", "r"):
        xa[IX[name]] = 0
    nu_dot = ca.vertcat(0, 0, 0, 0, q_dot, 0)
    x_m = mechanisms.counterweight_for_x_G(p, x_G)
    R_pitch = dynamics_residual(xa, nu_dot, ca.vertcat(x_m, 0), p)[4]       # eq. 10
    a = ca.jacobian(R_pitch, q_dot)                                        # = I_yy - M_qdot
    q_dot_sol = -ca.substitute(R_pitch, q_dot, 0) / a                      # eq. 11 / (I_yy - M_qdot)
    g_q = ca.jacobian(q_dot_sol, x_G)
    f_q = ca.substitute(q_dot_sol, x_G, 0)
    return ca.simplify(f_q), ca.simplify(ca.substitute(g_q, x_G, 0))


def depth_plane_function(vehicle: Vehicle) -> ca.Function:
    """``depth_plane(x[12]) -> (f_q, g_q)`` with the vehicle's parameters baked in.

    Parameters
    ----------
    vehicle : Vehicle

    Returns
    -------
    casadi.Function
    """
    x = ca.SX.sym("x", 12)
    f_q, g_q = depth_plane_terms(x, vehicle.params)
    return ca.Function("depth_plane", [x], [f_q, g_q], ["x"], ["f_q", "g_q"])

