"""AUV2000's hybrid mechanisms: piston ballast (eqs. 4-6), counterweight (eqs. 7-8), propeller.

Every function here uses arithmetic only, so it works on floats and on CasADi
symbols alike: the symbolic 6-DOF model and the numeric parameter report use
the same code.
"""

from __future__ import annotations

import casadi as ca


def mass_and_weight(p):
    """Total mass and weight, eq. 8: ``m = m_h + m_m``, ``W = m g``.

    Parameters
    ----------
    p : mapping
        Parameters by flat name (floats or CasADi symbols).

    Returns
    -------
    tuple
        ``(m, W)``.
    """
    m = p["m_h"] + p["m_m"]
    return m, m * p["g"]


def centre_of_gravity(p, x_m):
    """Centre of gravity for counterweight position ``x_m``, eq. 7.

    Parameters
    ----------
    p : mapping
        Parameters by flat name.
    x_m : float or casadi.SX
        Counterweight position along body x, m.

    Returns
    -------
    tuple
        ``(x_G, y_G, z_G)``; only ``x_G`` depends on ``x_m`` (Remark 1).
    """
    m = p["m_h"] + p["m_m"]
    return ((p["m_h"] * p["l_hx"] + p["m_m"] * x_m) / m,
            p["m_h"] * p["l_hy"] / m,
            p["m_h"] * p["l_hz"] / m)


def counterweight_for_x_G(p, x_G):
    """Counterweight position that gives ``x_G`` (eq. 7 solved for ``x_m``).

    Parameters
    ----------
    p : mapping
        Parameters by flat name.
    x_G : float or casadi.SX
        Desired x coordinate of the centre of gravity, m.

    Returns
    -------
    float or casadi.SX
        ``x_m = (m x_G - m_h l_hx) / m_m``.
    """
    m = p["m_h"] + p["m_m"]
    return (m * x_G - p["m_h"] * p["l_hx"]) / p["m_m"]


def buoyancy(p, x_p):
    """Buoyancy and centre of buoyancy for piston position ``x_p``, eqs. 4-6.

    Parameters
    ----------
    p : mapping
        Parameters by flat name.
    x_p : float or casadi.SX
        Piston position along body x, m (0 <= x_p <= l_c).

    Returns
    -------
    tuple
        ``(B, x_B, y_B, z_B, V_var)``: eq. 6, eq. 5 (y_B = z_B = 0), eq. 4.
    """
    V_var = p["S_c"] * (p["l_c"] - x_p)                                         # eq. 4
    x_B = (V_var * (p["l_c"] + x_p) / 2 + p["V_fix"] * p["l_fix"]) / (V_var + p["V_fix"])  # eq. 5
    B = p["rho"] * p["g"] * (p["V_fix"] + V_var)                                # eq. 6
    return B, x_B, 0.0 * x_p, 0.0 * x_p, V_var


def piston_for_neutral_buoyancy(p):
    """Piston position for B = W, from eqs. 4, 6 and 8.

    Parameters
    ----------
    p : mapping
        Parameters by flat name (numeric).

    Returns
    -------
    float
        ``x_p = l_c - (W/(rho g) - V_fix) / S_c``; NaN when ``S_c``, ``rho``
        or ``g`` is not positive (the validator then reports that key).
    """
    if p["S_c"] <= 0 or p["rho"] <= 0 or p["g"] <= 0:
        return float("nan")
    _, W = mass_and_weight(p)
    return p["l_c"] - (W / (p["rho"] * p["g"]) - p["V_fix"]) / p["S_c"]


def propeller(p, n):
    """Propeller thrust and roll torque at speed ``n`` (rev/s): X_prop of eq. 3a and K_prop of eq. 3d.

    Parameters
    ----------
    p : mapping
        Parameters by flat name.
    n : float or casadi.SX
        Propeller speed, rev/s.

    Returns
    -------
    tuple
        ``(X_prop, K_prop) = (K_T n|n|, K_Q n|n|)``: the torque scales with the
        thrust, which is the propeller torque's roll effect of the paper's title.
    """
    nn = n * abs(n) if isinstance(n, (int, float)) else n * _fabs(n)
    return p["K_T"] * nn, p["K_Q"] * nn


def _fabs(x):
    return ca.fabs(x)
