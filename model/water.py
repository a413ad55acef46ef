"""The water around the hull in the body frame: a current, waves, and the force of an accelerating sea.

The 6-DOF model (:mod:`.dynamics`) takes the water's body-frame velocity nu_c and its rate in its
hydrodynamic terms (nu_r = nu - nu_c, Fossen 2011, sec. 10.3); this module turns an earth-frame current
(and the orbital velocity of waves, :mod:`.waves`) into them, and gives the Froude-Krylov force.
"""

from __future__ import annotations

import casadi as ca

from . import mechanisms

__all__ = ["body_current", "body_to_earth", "body_water", "euler_rotations", "froude_krylov"]


def euler_rotations(x):
    """Eq. 1's rotations of a state's Euler angles: ``(J1, J2)``, body to earth frame.

    The one place they are written: :func:`body_to_earth` and ``dynamics.kinematics`` take them from
    here (a graph only holds what its outputs use, so J1 alone does not carry J2's terms).
    """
    phi, th, psi = x[3], x[4], x[5]
    cf, sf, ct, st, cs, ss = ca.cos(phi), ca.sin(phi), ca.cos(th), ca.sin(th), ca.cos(psi), ca.sin(psi)
    J1 = ca.vertcat(
        ca.horzcat(cs * ct, -ss * cf + cs * st * sf, ss * sf + cs * st * cf),
        ca.horzcat(ss * ct, cs * cf + ss * st * sf, -cs * sf + ss * st * cf),
        ca.horzcat(-st, ct * sf, ct * cf))
    sec = 1 / ct                                   # one division, not four (J2 has 1/cos(theta) in four places)
    J2 = ca.vertcat(
        ca.horzcat(1, sf * st * sec, cf * st * sec),
        ca.horzcat(0, cf, -sf),
        ca.horzcat(0, sf * sec, cf * sec))
    return J1, J2


def body_to_earth(x):
    """Eq. 1's rotation J1 (body to earth frame) of a state's Euler angles."""
    return euler_rotations(x)[0]


def body_current(x, V_c, shear):
    """The water's velocity in the body frame and its rate, for an earth-frame current.

    Parameters
    ----------
    x : casadi.SX
        State (12).
    V_c : casadi.SX
        Earth-frame current (north, east, down; m/s) at the surface, z = 0.
    shear : casadi.SX
        Its linear change with depth, d V_c / dz (1/s): the current at depth z
        is ``V_c + shear z``.

    Returns
    -------
    tuple
        ``(nu_c, nu_c_dot)``, each 3 SX: ``nu_c = J1^T V_c(z)`` (eq. 1's J1)
        and ``nu_c_dot = -omega x nu_c + J1^T shear z_dot``, the body-frame rate
        of a current constant in time over the step (d/dt J1^T = -S(omega) J1^T);
        with shear != 0 the current is not irrotational (its vorticity is the
        shear), and only its transport term is kept: the vorticity's effect
        on the hull (a moment from the velocity gradient along the body) is
        not modelled.  It is :func:`body_water` in a calm sea (written once: the graph is the same).
    """
    nu_c, nu_c_dot, _ = body_water(x, V_c, shear, ([0, 0, 0], [0, 0, 0], [0, 0, 0]))
    return nu_c, nu_c_dot


def body_water(x, V_c, shear, orbital):
    """:func:`body_current` with waves: the water's body-frame velocity, its rate, its local acceleration.

    Parameters
    ----------
    x, V_c, shear : casadi.SX
        As for :func:`body_current`.
    orbital : tuple
        ``(V_w, V_w_rate, A_w)``: the orbital velocity at the vehicle (earth frame), its rate following the
        vehicle and the local acceleration (:func:`auvdepth.model.waves.orbital_kinematics`).

    Returns
    -------
    tuple
        ``(nu_c, nu_c_dot, a_w)``, each 3 SX: the current's and the sea's velocity in the body frame,
        its body-frame rate (``-omega x nu_c + J1^T (shear z_dot + V_w_rate)``) and ``J1^T A_w``, the
        Froude-Krylov acceleration of :func:`dynamics_residual`.
    """
    V_w, V_w_rate, A_w = (ca.vertcat(*v) for v in orbital)
    J1 = body_to_earth(x)
    nu_c = ca.mtimes(J1.T, V_c + shear * x[2] + V_w)
    z_dot = ca.mtimes(J1[2, :], x[6:9])
    nu_c_dot = -ca.cross(x[9:12], nu_c) + ca.mtimes(J1.T, shear * z_dot + V_w_rate)
    return nu_c, nu_c_dot, ca.mtimes(J1.T, A_w)


def froude_krylov(p, centre, a_w):
    """The Froude-Krylov force and moment of an accelerating sea, added to eq. 3a-3f.

    The undisturbed pressure field of a sea whose water accelerates by ``a_w`` pushes on the hull with
    the displaced water's mass times ``a_w`` (Morison's inertia term, its C_M = 1 + C_a split into
    this and the added mass, which sees the relative acceleration; Faltinsen 1990, sec. 7.1).  A body
    short against the waves (1.3 m against 56 m at T_p = 6 s) takes it at one point, its centre of
    buoyancy.

    Parameters
    ----------
    p : mapping
        Parameters by flat name.
    centre : tuple
        ``(x_B, y_B, z_B)``, body frame, m.
    a_w : sequence
        The water's local acceleration in the body frame, m/s^2 (3).

    Returns
    -------
    casadi.SX
        6-vector ``[F; r_B x F]`` with ``F = (B / g) a_w``, B the buoyancy of eq. 6 (the displaced
        water's weight; the disturbance's buoyancy offset is not water).
    """
    B, _, _, _, _ = mechanisms.buoyancy(p, p["x_p"])
    mass = B / p["g"]
    F = [mass * a_w[0], mass * a_w[1], mass * a_w[2]]
    x_B, y_B, z_B = centre
    return ca.vertcat(F[0], F[1], F[2], y_B * F[2] - z_B * F[1], z_B * F[0] - x_B * F[2], x_B * F[1] - y_B * F[0])
