"""Trim of the 6-DOF model: level flight, the y_G of Remark 2, and the steady pitch range.

Solved with CasADi's Newton root finder on the symbolic model of
:mod:`auvdepth.model.dynamics`; every result carries the residual norm.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from ..errors import AuvdepthError
from . import mechanisms
from .dynamics import IX, state_derivative
from .parameters import Vehicle


@dataclasses.dataclass(frozen=True)
class LevelTrim:
    """Level flight at constant speed (all derivatives zero, z constant).

    Attributes
    ----------
    speed : float
        Surge speed u, m/s.
    n : float
        Propeller speed, rev/s.
    x_m : float
        Counterweight position, m.
    theta : float
        Pitch, rad.
    w : float
        Heave velocity, m/s.
    phi : float
        Roll that balances the propeller torque with the vehicle's own y_G, rad.
    y_G_cancel : float
        y_G that cancels the propeller roll torque at phi = 0 (Remark 2), m.
    l_hy_cancel : float
        Hull CG offset l_hy that gives ``y_G_cancel`` (eq. 7), m.
    x_p_neutral : float
        Piston position for B = W (eqs. 4, 6, 8), m.
    residual : float
        Infinity norm of the trim equations at the solution.
    """

    speed: float
    n: float
    x_m: float
    theta: float
    w: float
    phi: float
    y_G_cancel: float
    l_hy_cancel: float
    x_p_neutral: float
    residual: float


def _newton(residual_fn, guess, what):
    z = ca.SX.sym("z", guess.size)
    r = ca.Function("r", [z], [residual_fn(z)])
    solver = ca.rootfinder("trim", "newton", r, {"abstol": 1e-12, "max_iter": 100, "error_on_fail": False})
    sol = np.array(solver(guess)).ravel()
    res = float(np.max(np.abs(np.array(r(sol)).ravel())))
    if not np.all(np.isfinite(sol)) or res > 1e-8:
        raise AuvdepthError(f"no {what} found (residual {res:.3g}); the vehicle may not be able to "
                            f"hold this condition - check the counterweight travel and propeller calibration")
    return sol, res


def _state(u, v, w, phi, theta):
    x = ca.SX.zeros(12)
    x[IX["u"]], x[IX["v"]], x[IX["w"]], x[IX["phi"]], x[IX["theta"]] = u, v, w, phi, theta
    return x


def level_trim(vehicle: Vehicle, speed: float | None = None) -> LevelTrim:
    """Solve level flight at ``speed`` (default U0).

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle.
    speed : float, optional
        Surge speed in m/s; ``vehicle['U0']`` when None.

    Returns
    -------
    LevelTrim

    Notes
    -----
    Unknowns (n, x_m, theta, w, phi) solve u_dot = w_dot = q_dot = p_dot = 0
    and z_dot = 0 with v = p = q = r = 0.  Then, with phi = 0, l_hy is solved
    so that the hydrostatic roll moment y_G W cos(theta) cancels K_prop
    (Remark 2).
    """
    U = float(vehicle["U0"] if speed is None else speed)
    if not (U > 0 and math.isfinite(U)):
        raise AuvdepthError(f"--speed must be a positive number of m/s, got {speed}")
    p = vehicle.params
    n_guess = math.sqrt(max(-p["X_uu"] * U * U / p["K_T"], 1e-9))

    def eqs(z, params, phi=None):
        n, x_m, th, w = z[0], z[1], z[2], z[3]
        ph = z[4] if phi is None else phi
        x = _state(U, 0.0, w, ph, th)
        xd = state_derivative(x, ca.vertcat(x_m, n), params)
        return ca.vertcat(xd[IX["u"]], xd[IX["w"]], xd[IX["q"]], xd[IX["p"]], xd[IX["z"]])

    sol, res = _newton(lambda z: eqs(z, p), np.array([n_guess, 0.0, 0.0, 0.0, 0.0]), "level trim")

    # Remark 2: the l_hy (hence y_G) that cancels the propeller torque at phi = 0.
    def eqs_cancel(z):
        params = dict(p, l_hy=z[4])
        return eqs(z, params, phi=0.0)

    sol_c, res_c = _newton(eqs_cancel, np.array([sol[0], sol[1], sol[2], sol[3], p["l_hy"]]), "roll-free trim")
    y_G_cancel = float(mechanisms.centre_of_gravity(dict(p, l_hy=sol_c[4]), 0.0)[1])
    return LevelTrim(speed=U, n=float(sol[0]), x_m=float(sol[1]), theta=float(sol[2]), w=float(sol[3]),
                     phi=float(sol[4]), y_G_cancel=y_G_cancel, l_hy_cancel=float(sol_c[4]),
                     x_p_neutral=float(mechanisms.piston_for_neutral_buoyancy(p)), residual=max(res, res_c))


def steady_pitch(vehicle: Vehicle, x_m: float, speed: float | None = None) -> tuple[float, float]:
    """Steady pitch held by counterweight position ``x_m`` at surge speed ``speed``.

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle.
    x_m : float
        Counterweight position, m.
    speed : float, optional
        Surge speed, m/s (default U0).

    Returns
    -------
    tuple
        ``(theta, residual)``: the pitch in rad of the steady straight climb or
        dive (u_dot = w_dot = q_dot = 0, q = 0, phi = 0; the propeller speed
        and heave velocity are unknowns), and the residual.
    """
    U = float(vehicle["U0"] if speed is None else speed)
    p = vehicle.params

    def eqs(z):
        n, w, th = z[0], z[1], z[2]
        xd = state_derivative(_state(U, 0.0, w, 0.0, th), ca.vertcat(x_m, n), p)
        return ca.vertcat(xd[IX["u"]], xd[IX["w"]], xd[IX["q"]])

    guess_th = -math.copysign(0.8, x_m) if x_m else 0.0
    sol, res = _newton(eqs, np.array([vehicle["n0"], 0.0, guess_th]), "steady pitch")
    return float(sol[2]), res


def pitch_range(vehicle: Vehicle, speed: float | None = None) -> dict:
    """Steady pitch range that the counterweight travel gives at ``speed`` (default U0).

    Parameters
    ----------
    vehicle : Vehicle
    speed : float, optional

    Returns
    -------
    dict
        ``theta_at_x_m_max_deg`` (nose down, negative), ``theta_at_x_m_min_deg``
        (nose up), and the residual.
    """
    th_max, r1 = steady_pitch(vehicle, vehicle["x_m_max"], speed)
    th_min, r2 = steady_pitch(vehicle, vehicle["x_m_min"], speed)
    return {"theta_at_x_m_max_deg": math.degrees(th_max), "theta_at_x_m_min_deg": math.degrees(th_min),
            "residual": max(r1, r2)}


__all__ = ["LevelTrim", "level_trim", "pitch_range", "steady_pitch"]
