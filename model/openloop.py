"""Open-loop runs of the 6-DOF plant: RK4 of eq. 1-3 with a prescribed input.

Used by the open-loop demo (``auvdepth sim --open-loop``) and by the model
tests.  The whole run is one CasADi ``mapaccum`` call over an RK4 step, so the
loop runs inside CasADi's virtual machine, not in Python.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..errors import InputError
from .dynamics import plant_ode_parametric
from .parameters import Vehicle

#: Largest RK4 step accepted anywhere (s): RK4 on this plant is stable to about 0.15-0.2 s (its fast
#: sway/roll modes at high lateral speed; tests/test_numerics.py checks the margin), so 0.05 s is safe.
MAX_RK4_STEP = 0.05
#: Most steps of one open-loop run (the states are kept: 96 bytes a step).
MAX_OPEN_LOOP_STEPS = 10_000_000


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
    """
    k = h / substeps
    for _ in range(substeps):
        k1 = f(x)
        k2 = f(x + k / 2 * k1)
        k3 = f(x + k / 2 * k2)
        k4 = f(x + k * k3)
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
        ``rk4(x[12], u[2], p, dist[2], h) -> x_next``.
    """
    f = plant_ode_parametric()
    x = ca.SX.sym("x", 12)
    u = ca.SX.sym("u", 2)
    p = ca.SX.sym("p", f.size1_in(2))
    dist = ca.SX.sym("dist", 2)
    h = ca.SX.sym("h")
    xn = rk4(lambda s: f(s, u, p, dist), x, h, substeps)
    return ca.Function("rk4", [x, u, p, dist, h], [xn], ["x", "u", "p", "dist", "h"], ["x_next"])


def simulate_open_loop(vehicle: Vehicle, u_of_t, t_final: float, dt: float = 0.01, x0=None,
                       dist=(0.0, 0.0), params=None):
    """Integrate the plant with a prescribed input ``u(t) = (x_m, n)``, zero-order hold per step.

    Parameters
    ----------
    vehicle : Vehicle
    u_of_t : callable
        ``u_of_t(t_array) -> array (n, 2)`` of counterweight position (m) and propeller speed (rev/s).
    t_final : float
        Final time, s.
    dt : float
        RK4 step, s.
    x0 : array_like, optional
        Initial state (12); zero when None.
    dist : tuple
        ``(pitch_torque, buoyancy_offset)``.
    params : dict, optional
        Parameter overrides for the plant.

    Returns
    -------
    tuple
        ``(t, X, U)``: times (n+1), states (n+1, 12), inputs (n, 2).
    """
    for name, v in (("t_final", t_final), ("dt", dt)):
        if not (np.isfinite(v) and v > 0):
            raise InputError(f"--{name.replace('_', '-')} must be a positive number of seconds, got {v:g}")
    if dt > MAX_RK4_STEP:
        raise InputError(f"--dt {dt:g} s is beyond the stable step of RK4 for this model (use dt <= {MAX_RK4_STEP:g} s)")
    n = int(round(t_final / dt))
    if not 1 <= n <= MAX_OPEN_LOOP_STEPS:
        raise InputError(f"--t-final {t_final:g} s at --dt {dt:g} s is {n} steps; use 1 to {MAX_OPEN_LOOP_STEPS} steps")
    t = np.arange(n + 1) * dt
    U = np.asarray(u_of_t(t[:-1]), dtype=float).reshape(n, 2)
    p = dict(vehicle.params, **(params or {}))
    from .parameters import PARAM_NAMES
    pv = np.array([p[k] for k in PARAM_NAMES])
    x0 = np.zeros(12) if x0 is None else np.asarray(x0, dtype=float)
    step = rk4_step_function()
    x = ca.MX.sym("x", 12)
    u = ca.MX.sym("u", 2)
    acc = ca.Function("acc", [x, u], [step(x, u, pv, np.asarray(dist, float), dt)]).mapaccum(n)
    X = np.array(acc(x0, U.T)).T
    return t, np.vstack([x0, X]), U


def write_open_loop_csv(path, t, X, U) -> None:
    """Write an open-loop run as CSV; the header names each column and its unit.

    Parameters
    ----------
    path : str or pathlib.Path
    t, X, U : numpy.ndarray
        As returned by :func:`simulate_open_loop` (the last input is repeated on the final row).
    """
    from .dynamics import STATE_NAMES, STATE_UNITS
    header = (["t [s]"] + [f"{n} [{u}]" for n, u in zip(STATE_NAMES, STATE_UNITS)] + ["x_m [m]", "n [rev/s]"])
    np.savetxt(path, np.column_stack([t, X, np.vstack([U, U[-1]])]), delimiter=",", comments="", fmt="%.10g",
               header=",".join(header))
