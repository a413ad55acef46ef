"""The depth envelope's supervisor: levels the vehicle before it leaves [z_min, z_max].

The depth laws know nothing of the surface: returning from depth to a shallow target
with a slow shifter, the vehicle overshoots and can leave the water (issue 21: 5 of 10
runs from 50 m to 0 under ``realistic`` at 0.02 m/s).  The supervisor sits between the
law and the shifter.  Rising (z_dot < 0), it predicts where the vehicle would stop if the
shifter went to the level-trim position now:

    t_stop = |x_m - x_m_level| / x_m_rate_max + envelope_margin_s
    z_stop = z + rise t_stop / 2                 (the rise rate falls about linearly)

with ``rise = min(z_dot, z_dot - u q t_stop)`` (the pitch keeps swinging at q while the shifter travels)

and if ``z_stop < z_min - band`` (``envelope_band_m``, :data:`DEFAULT_BAND_M`) it forbids any counterweight command nose-up of level
(``x_m_cmd >= x_m_level``): it pitches down.  Mirrored below ``z_max`` (sinking, it
forbids nose-down of level: it pitches up).  Its output ``supervisor`` is +1 while it holds
the vehicle off the surface, -1 off the bottom limit, 0 otherwise, so a run records when it
acted.  Off (``envelope_on`` = 0) the command passes untouched (exactly: ``if_else``).

It is in the closed-loop step (plain driver, lanes), the environment loop (on the measured
depth and velocities) and the embedded export (:mod:`auvdepth.codegen.embed`), as it sits in
:func:`auvdepth.control.closed_loop.controller_outputs`.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..errors import InputError
from ..model import mechanisms
from ..model.dynamics import IX, kinematics

#: opts entries of the supervisor: on/off, the envelope (m, z down) and the prediction's margin (s).
ENVELOPE_OPTS = ("envelope_on", "z_min", "z_max", "envelope_margin_s", "envelope_push", "envelope_band_m")
#: Surface margin of ``--z-max`` given alone, m (about 2.5 hull diameters of the REMUS 100 class).
DEFAULT_Z_MIN = 0.5
#: Default margin added to the shifter's travel time, s.
DEFAULT_MARGIN_S = 2.0
#: Share of the travel beyond level the supervisor pushes the counterweight to (0: level, 1: the end).
DEFAULT_PUSH = 0.0
#: Depth band the predicted stop may pass the envelope by before the supervisor acts, m.  Holding a target at
#: z_min itself (the dive-and-return's), the sensors' noise makes the vehicle "rise past z_min" by centimetres
#: all the time: with no band the supervisor acted in every run and chattered on and off at the hold, and that
#: bang-bang on a slow shifter pumped one run of 1000 out of the water; 0.1 m measured (straight-and-safe.md).
DEFAULT_BAND_M = 0.1
#: Diagnostic output: +1 holding off the surface, -1 off z_max, 0 not acting.
SUPERVISOR_OUTPUTS = ("supervisor",)
SUPERVISOR_UNITS = {"supervisor": "-"}
#: Default opts of a run: the supervisor off (the paper's runs).
ENVELOPE_OFF = {"envelope_on": 0.0, "z_min": 0.0, "z_max": 0.0, "envelope_margin_s": DEFAULT_MARGIN_S,
                "envelope_push": 0.0, "envelope_band_m": DEFAULT_BAND_M}


def envelope_opts(z_min: float, z_max: float, margin_s: float = DEFAULT_MARGIN_S, push: float = DEFAULT_PUSH,
                  band_m: float = DEFAULT_BAND_M) -> dict:
    """The opts entries of a supervisor keeping the vehicle in [z_min, z_max] (m, z positive down)."""
    if not (np.isfinite(band_m) and band_m >= 0):
        raise InputError(f"depth envelope band {band_m!r} m: need a finite band >= 0")
    if not (np.isfinite(z_min) and np.isfinite(z_max) and 0 <= z_min < z_max):
        raise InputError(f"depth envelope [{z_min:g}, {z_max:g}] m: need 0 <= z_min < z_max (z positive down), "
                         f"e.g. --z-min 0.5 --z-max 60")
    return {"envelope_on": 1.0, "z_min": float(z_min), "z_max": float(z_max), "envelope_margin_s": float(margin_s),
            "envelope_push": float(push), "envelope_band_m": float(band_m)}


def level_counterweight(p_nom) -> float:
    """The counterweight position of level trim at rest (x_G W = x_B B, eqs. 3e and 7), m."""
    m = p_nom["m_h"] + p_nom["m_m"]
    W = m * p_nom["g"]
    B, x_B, *_ = mechanisms.buoyancy(p_nom, p_nom["x_p"])
    return float((m * x_B * B / W - p_nom["m_h"] * p_nom["l_hx"]) / p_nom["m_m"])


def supervise(m, x_m_cmd, x_m_prev, rate, opt, p_nom):
    """The supervised counterweight command and the ``supervisor`` flag.

    Parameters
    ----------
    m : casadi.SX
        Measured state (12): z and the velocities give z_dot (eq. 1).
    x_m_cmd : casadi.SX
        The law's counterweight command (eq. 7 inverted), m.
    x_m_prev : casadi.SX
        The applied counterweight position, m.
    rate : casadi.SX
        Shifter speed limit, m/s.
    opt : callable
        ``opt(name)`` -> the opts entry (:data:`ENVELOPE_OPTS`).
    p_nom : mapping
        The controller's vehicle.

    Returns
    -------
    tuple
        ``(x_m_cmd, flag)``.
    """
    on = opt("envelope_on")
    if isinstance(on, ca.SX) and on.is_zero():          # switched off as a constant (the export, states_read)
        return x_m_cmd, ca.SX(0)
    z = m[IX["z"]]
    z_dot = kinematics(m)[IX["z"]]
    x_level = level_counterweight(p_nom)
    t_stop = ca.fabs(x_m_prev - x_level) / rate + opt("envelope_margin_s")
    # The pitch keeps swinging while the shifter travels: the rise rate it heads for, from the pitch rate q
    # (a nose-up q > 0 makes the vehicle rise faster by about u q per second).
    z_dot_ahead = z_dot - m[IX["u"]] * m[IX["q"]] * t_stop
    rise = ca.fmin(z_dot, z_dot_ahead)
    sink = ca.fmax(z_dot, z_dot_ahead)
    band = opt("envelope_band_m")
    shallow = ca.logic_and(on, ca.logic_and(rise < 0, z + 0.5 * rise * t_stop < opt("z_min") - band))
    deep = ca.logic_and(on, ca.logic_and(sink > 0, z + 0.5 * sink * t_stop > opt("z_max") + band))
    push = opt("envelope_push")
    nose_down = x_level + push * (p_nom["x_m_max"] - x_level)
    nose_up = x_level + push * (p_nom["x_m_min"] - x_level)
    cmd = ca.if_else(shallow, ca.fmax(x_m_cmd, nose_down), x_m_cmd)
    cmd = ca.if_else(deep, ca.fmin(cmd, nose_up), cmd)
    flag = ca.if_else(shallow, 1, ca.if_else(deep, -1, 0))
    return cmd, flag
