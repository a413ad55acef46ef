"""Integrators of the 6-DOF plant: classical RK4, symbolic or numeric, and its stable step."""

from __future__ import annotations

import casadi as ca

from .dynamics import plant_ode_parametric

#: Largest RK4 step accepted anywhere (s): RK4 on this plant is stable to about 0.15-0.2 s (its fast
#: sway/roll modes at high lateral speed; tests/test_numerics.py checks the margin), so 0.05 s is safe.
MAX_RK4_STEP = 0.05


def rk4(f, x, h, substeps=1):
    """Classical RK4 of ``x_dot = f(x)`` over ``h`` in ``substeps`` equal steps (symbolic or numeric).

    Parameters
    ----------
    f : callable
        Right-hand side, ``f(x) -> x_dot``.
    x : casadi.SX or casadi.MX or numpy.ndarray
        State at the start.
    h : float or casadi.SX
        Interval length.
    substeps : int
        Number of RK4 steps.

    Returns
    -------
    Same type as ``x``: the state after ``h``.

    Notes
    -----
    :func:`rk4_timed` with a right-hand side that ignores time: the stages are written once (a symbolic
    graph keeps only what the state needs, so the stage times leave no trace in it).
    """
    return rk4_timed(lambda s, _t: f(s), x, 0.0, h, substeps)


def rk4_timed(f, x, t, h, substeps=1):
    """Classical RK4 of ``x_dot = f(x, t)`` over ``[t, t + h]`` in ``substeps`` equal steps.

    As :func:`rk4`, for a right-hand side that depends on time (waves): the stages are taken at
    ``t``, ``t + k / 2`` (twice) and ``t + k``, ``k = h / substeps``.
    """
    k = h / substeps
    for i in range(substeps):
        t0 = t + i * k
        k1 = f(x, t0)
        k2 = f(x + k / 2 * k1, t0 + k / 2)
        k3 = f(x + k / 2 * k2, t0 + k / 2)
        k4 = f(x + k * k3, t0 + k)
        x = x + k / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def rk4_step_function(substeps: int = 1) -> ca.Function:
    """RK4 step of the parametric plant with the input held.

    Parameters
    ----------
    substeps : int
        Sub-steps per call.

    Returns
    -------
    casadi.Function
        ``rk4(x[12], u[2], p, dist[2], h) -> x_next``; ``u`` = (x_m, n), rudder at zero.
    """
    f = plant_ode_parametric()
    x = ca.SX.sym("x", 12)
    u = ca.SX.sym("u", 2)
    p = ca.SX.sym("p", f.size1_in(2))
    dist = ca.SX.sym("dist", 2)
    h = ca.SX.sym("h")
    u_plant = ca.vertcat(u, 0)                            # the rudder at zero (the paper's open loop)
    xn = rk4(lambda s: f(s, u_plant, p, dist), x, h, substeps)
    return ca.Function("rk4", [x, u, p, dist, h], [xn], ["x", "u", "p", "dist", "h"], ["x_next"])
