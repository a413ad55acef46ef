"""Experiment: command-filtered backstepping (Farrell, Polycarpou, Sharma and Dong 2009) on a slow shifter.

The candidate issue 10 names besides the bounded-θ_d law.  It is not a shipped
controller: it needs seven controller states (two second-order command
filters and three compensation states), and it lost to ``backstepping-ndo-rate``
on the issue's requirements (docs/rate_aware_law.md, section 5).  It is kept so
that the comparison can be rerun::

    python -m auvdepth.scripts.studies.design.command_filtered

The design, with the same NDO (eq. 14) and the same structure as eq. 26:

- θ_d⁰ = (k1 e − ż_d + w cos θ)/max(u, u_min), filtered to θ_c, θ̇_c with magnitude θ_max
  and rate q_max;
- q_d⁰ = −k2 (θ − θ_c) + θ̇_c + u ē, filtered to q_c, q̇_c with magnitude q_max and rate q̇_max;
- x_G = (−k3 (q − q_c) − f_q + q̇_c − ᾱ − d̂)/g_q, then eq. 7, the rate and the travel limits;
- compensated errors ē = e − ξ1, ᾱ = (θ − θ_c) − ξ2, with
  ξ̇1 = −k1 ξ1 − u (θ_c − θ_d⁰) − u ξ2, ξ̇2 = −k2 ξ2 + (q_c − q_d⁰) + ξ3,
  ξ̇3 = −k3 ξ3 + g_q (x_G,applied − x_G).

Everything is advanced by forward Euler at the control period, and the plant by
RK4, in an interpreted CasADi loop (a few seconds a run).
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np

from ....control import laws
from ....control.depth_plane import depth_plane_terms
from ....control.reference import composite, constant, reference_expressions
from ....model import load_vehicle, mechanisms
from ....model.dynamics import IX, plant_ode_parametric
from ....model.integrators import rk4


@dataclasses.dataclass
class FilteredGains:
    """Gains of the command-filtered law.

    Attributes
    ----------
    k1, k2, k3, L : float
        As for the backstepping laws, 1/s.
    theta_max : float
        Magnitude limit of the pitch command filter, rad.
    u_min : float
        Floor of the surge speed in θ_d⁰, m/s.
    q_max : float
        Rate limit of the pitch filter and magnitude limit of the pitch-rate filter, rad/s.
    q_dot_max : float
        Rate limit of the pitch-rate filter, rad/s².
    wn_theta, wn_q : float
        Natural frequencies of the two filters, rad/s (damping 0.9).
    """

    k1: float = 0.208
    k2: float = 0.439
    k3: float = 7.394
    L: float = 5.0
    theta_max: float = 0.421
    u_min: float = 0.5
    q_max: float = 0.399
    q_dot_max: float = 0.249
    wn_theta: float = 1.232
    wn_q: float = 7.335


def _filter(x_c, xd_c, command, *, magnitude, rate, wn, dt, zeta=0.9):
    """Farrell's magnitude- and rate-limited second-order command filter, one forward-Euler step."""
    command = ca.fmin(ca.fmax(command, -magnitude), magnitude)
    v = ca.fmin(ca.fmax(wn / (2 * zeta) * (command - x_c), -rate), rate)
    return x_c + dt * xd_c, xd_c + dt * 2 * zeta * wn * (v - xd_c)


def step_function(vehicle, g: FilteredGains) -> ca.Function:
    """One closed-loop step ``(x, c[9], t, ref, dt, rate) -> (x_next, c_next, e, x_m, theta)``."""
    p = vehicle.params
    x, c, t = ca.SX.sym("x", 12), ca.SX.sym("c", 9), ca.SX.sym("t")
    table, dt, rate = ca.SX.sym("ref", 48), ca.SX.sym("dt"), ca.SX.sym("rate")
    F_hat, x_m_prev, th_c, thd_c, q_c, qd_c, xi1, xi2, xi3 = (c[i] for i in range(9))
    z, th, u, w, q = (x[IX[n]] for n in ("z", "theta", "u", "w", "q"))
    z_d, z_d_dot, _, _ = reference_expressions(t, table)
    e = z - z_d
    f_q, g_q = depth_plane_terms(x, p)
    g_q = ca.fmin(g_q, -0.1 * (p["m_h"] + p["m_m"]) * p["g"] / (p["I_yy"] - p["M_qdot"]))    # the |g_q| guard
    th_0 = (g.k1 * e - z_d_dot + w * ca.cos(th)) / ca.fmax(u, g.u_min)
    q_0 = -g.k2 * (th - th_c) + thd_c + u * (e - xi1)
    d_hat = laws.ndo_estimate(F_hat, q, g.L)                                                   # eq. 14
    x_G0 = (-g.k3 * (q - q_c) - f_q + qd_c - (th - th_c - xi2) - d_hat) / g_q                 # eq. 26 form
    x_m_cmd = mechanisms.counterweight_for_x_G(p, x_G0)
    x_m = x_m_prev + ca.fmin(ca.fmax(x_m_cmd - x_m_prev, -rate * dt), rate * dt)
    x_m = ca.fmin(ca.fmax(x_m, p["x_m_min"]), p["x_m_max"])
    x_G = mechanisms.centre_of_gravity(p, x_m)[0]
    th_c1, thd_c1 = _filter(th_c, thd_c, th_0, magnitude=g.theta_max, rate=g.q_max, wn=g.wn_theta, dt=dt)
    q_c1, qd_c1 = _filter(q_c, qd_c, q_0, magnitude=g.q_max, rate=g.q_dot_max, wn=g.wn_q, dt=dt)
    xi = ca.vertcat(xi1 + dt * (-g.k1 * xi1 - u * (th_c - th_0) - u * xi2),
                    xi2 + dt * (-g.k2 * xi2 + (q_c - q_0) + xi3),
                    xi3 + dt * (-g.k3 * xi3 + g_q * (x_G - x_G0)))
    F_next = F_hat + dt * laws.ndo_rate(f_q, g_q, x_G, d_hat, g.L)
    plant = plant_ode_parametric()
    params = ca.DM(vehicle.vector())
    x_next = rk4(lambda s: plant(s, ca.vertcat(x_m, p["n0"], 0), params, ca.DM([0.0, 0.0])), x, dt, 1)
    c_next = ca.vertcat(F_next, x_m, th_c1, thd_c1, q_c1, qd_c1, xi)
    return ca.Function("cfb_step", [x, c, t, table, dt, rate], [x_next, c_next, e, x_m, x[IX["theta"]]])


def run(vehicle, g: FilteredGains, ref, t_final: float, rate: float, dt: float = 0.01) -> dict:
    """One run from rest: RMS and max |e| (t >= 60 s), settling (0.1 m band), overshoot, max pitch, rate-limited share."""
    f = step_function(vehicle, g)
    x, c, table = ca.DM.zeros(12), ca.DM.zeros(9), ca.DM(ref.table())
    n = round(t_final / dt)
    e, x_m, th = np.zeros(n), np.zeros(n), np.zeros(n)
    for k in range(n):
        x, c, ek, xmk, thk = f(x, c, k * dt, table, dt, rate)
        e[k], x_m[k], th[k] = float(ek), float(xmk), float(thk)
        if not np.isfinite(e[k]) or abs(th[k]) > 1.4:
            return {"failed_at_s": k * dt}
    t = np.arange(n) * dt
    late, outside = t >= 60.0, np.abs(e) > 0.1
    settle = None if outside[-1] else (float(t[np.nonzero(outside)[0][-1] + 1]) if outside.any() else 0.0)
    moved = np.abs(np.diff(x_m))[t[1:] >= 150.0]
    overshoot = float(max(0.0, np.max(e))) if len(ref.rows) == 1 else None           # past z_d, diving from above
    return {"rms_error_m": float(np.sqrt(np.mean(e[late] ** 2))), "max_abs_error_m": float(np.max(np.abs(e[late]))),
            "settling_time_s": settle, "overshoot_m": overshoot, "max_abs_pitch_deg": float(np.degrees(np.max(np.abs(th)))),
            "rate_limited_fraction": float(np.mean(moved >= 0.999 * rate * dt)) if moved.size else None}


def main() -> None:
    """Print the command-filtered law's composite and 20 m dive metrics at 0.05 and 0.02 m/s."""
    vehicle, g = load_vehicle(), FilteredGains()
    print(f"command-filtered backstepping, gains {dataclasses.asdict(g)}")
    for rate in (0.05, 0.02):
        for name, ref, t_final in (("composite", composite(), 300.0), ("dive 20 m", constant(20.0), 100.0)):
            m = run(vehicle, g, ref, t_final, rate)
            print(f"  {rate:g} m/s {name:10s} " + ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                                                          for k, v in m.items()))


if __name__ == "__main__":
    main()
