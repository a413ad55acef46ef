"""Open-loop runs of the 6-DOF plant: RK4 of eqs. 1-3 with a prescribed input.

Used by the open-loop demo (``auvdepth sim --open-loop``) and by the model
tests.  The whole run is one CasADi ``mapaccum`` call over an RK4 step, so the
loop runs inside CasADi's virtual machine, not in Python.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ...errors import InputError, positive_seconds
from ...files import atomic_savetxt
from ...model.dynamics import STATE_NAMES, STATE_UNITS
from ...model.integrators import MAX_RK4_STEP, rk4_step_function
from ...model.schema import PARAM_NAMES

#: Most steps of one open-loop run (the states are kept: 96 bytes a step).
MAX_OPEN_LOOP_STEPS = 10_000_000
#: The demo's input profile: propeller at n0, counterweight stepped at this time (s).
DEMO_STEP_TIME_S = 10.0


def simulate_open_loop(vehicle, u_of_t, t_final: float, dt: float = 0.01, *, x0=None,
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
    t_final, dt = positive_seconds(t_final, "--t-final"), positive_seconds(dt, "--dt")
    if dt > MAX_RK4_STEP:
        raise InputError(f"--dt {dt:g} s is beyond the stable step of RK4 for this model (use dt <= {MAX_RK4_STEP:g} s)")
    steps = t_final / dt
    if not steps <= MAX_OPEN_LOOP_STEPS:          # 1e308 / 0.01 is inf: refuse before rounding it
        raise InputError(f"--t-final {t_final:g} s at --dt {dt:g} s is {steps:.3g} steps; use 1 to "
                         f"{MAX_OPEN_LOOP_STEPS} steps")
    n = round(steps)
    if not 1 <= n <= MAX_OPEN_LOOP_STEPS:
        raise InputError(f"--t-final {t_final:g} s at --dt {dt:g} s is {n} steps; use 1 to {MAX_OPEN_LOOP_STEPS} steps")
    t = np.arange(n + 1) * dt
    U = np.asarray(u_of_t(t[:-1]), dtype=float).reshape(n, 2)
    p = dict(vehicle.params, **(params or {}))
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
    header = (["t [s]"] + [f"{n} [{u}]" for n, u in zip(STATE_NAMES, STATE_UNITS, strict=True)] + ["x_m [m]", "n [rev/s]"])
    atomic_savetxt(path, np.column_stack([t, X, np.vstack([U, U[-1]])]), header=",".join(header))


def demo_input_profile(vehicle, step_x_m: float):
    """The open-loop demo's input: propeller at n0, counterweight stepped to ``step_x_m`` at 10 s.

    Parameters
    ----------
    vehicle : Vehicle
    step_x_m : float
        Counterweight position after the step, m (inside the travel).

    Returns
    -------
    callable
        ``u_of_t`` for :func:`simulate_open_loop`.

    Raises
    ------
    InputError
        If ``step_x_m`` is outside the travel.
    """
    if not (vehicle["x_m_min"] <= step_x_m <= vehicle["x_m_max"]):
        raise InputError(f"--step-x-m {step_x_m:g} m is outside the travel [{vehicle['x_m_min']:g}, "
                         f"{vehicle['x_m_max']:g}] m")
    n0 = vehicle["n0"]
    return lambda t: np.column_stack([np.where(t >= DEMO_STEP_TIME_S, step_x_m, 0.0), np.full_like(t, n0)])
