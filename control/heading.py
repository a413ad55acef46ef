"""The heading autopilot on the rudder: PID on the heading error with yaw-rate damping.

The paper sets the rudder to zero (after eq. 3), and the model's sway/yaw mode is unstable
(about +0.85 1/s at U0, ``auvdepth modes``), so every run without a heading autopilot settles
into a steady turn.  This law flies a constant heading psi_d with the rudder of eqs. 3b, 3f
(:func:`auvdepth.model.dynamics.rudder_force_moment`):

    e_psi   = ssa(psi - psi_d)                  (smallest signed angle, in (-pi, pi])
    delta_c = K_psi e_psi + K_r r + K_i int e_psi dt

With Prestero's signs (N_uudr < 0) a positive rudder turns the bow to port, so every gain is
positive.  The rudder servo moves at most ``delta_r_rate_max`` dt per control period within
``+-delta_r_max`` (the vehicle file's [rudder] table); the integrator is frozen while the rudder
is limited (conditional integration, as the depth baselines do).  The law reads the measured
heading and yaw rate (the AHRS and the gyro in an environment run), as the depth law reads its
channels.

The autopilot is switched and tuned at run time by the ``opts`` entries of :data:`HEADING_OPTS`
(``heading_on`` = 0: the rudder stays at exactly 0, the paper's vehicle).  The gains were chosen
by measurement (docs/guide/straight-and-safe.md): the closed-loop sway/yaw modes of
:func:`heading_modes` and the straight-flight runs of the composite under ``realistic``.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from ..errors import InputError
from ..model.dynamics import IX, STATE_NAMES, state_derivative
from ..model.modes import linearise, modes_of
from ..model.parameters import Vehicle
from .reference import MAX_SEGMENTS, UNUSED
from .registry import Registry

#: opts entries of the heading schedule: the start time (s) and heading (rad) of reference segments 2, 3, ...
#: that give one (segment 1's heading is psi_d); unused ones start at reference.UNUSED (never).
SEGMENT_HEADING_OPTS = tuple(n for i in range(2, MAX_SEGMENTS + 1) for n in (f"t_psi_{i}", f"psi_d_{i}"))
#: opts entries of the autopilot: on/off switch, desired heading (rad), the PID gains
#: (rad rudder per rad of heading error, per rad/s of yaw rate, per rad s of integrated error), the turn rate of
#: the heading command between segments (rad/s; 0: a step) and the later segments' headings.
HEADING_OPTS = ("heading_on", "psi_d", "K_psi", "K_r", "K_psi_i", "turn_rate", *SEGMENT_HEADING_OPTS)
#: Diagnostic outputs of the autopilot (appended to the closed loop's).
HEADING_OUTPUTS = ("psi_err", "delta_r_cmd", "delta_r")
HEADING_UNITS = {"psi_err": "rad", "delta_r_cmd": "rad", "delta_r": "rad"}
#: Slots of the controller state ``xc`` the autopilot owns: the applied rudder angle (the rate
#: limiter's memory) and the integrated heading error.
XC_DELTA_R, XC_PSI_INT = 4, 5


#: Default turn rate of the heading command between segments, rad/s (see :class:`HeadingGains`).
TURN_RATE = 0.0


@dataclasses.dataclass(frozen=True)
class HeadingGains:
    """Gains of the heading autopilot (defaults chosen by measurement, see the module docstring).

    Attributes
    ----------
    K_psi : float
        Rudder per heading error, rad/rad.
    K_r : float
        Rudder per yaw rate, rad/(rad/s): the damping that stabilises the sway/yaw mode.
    K_psi_i : float
        Rudder per integrated heading error, rad/(rad s): removes the steady offset of the
        propeller torque's roll and the current.
    turn_rate : float
        Rate of the heading command when a reference segment changes the heading, rad/s (0: a step).
        Chosen by measurement (docs/guide/straight-and-safe.md, "A heading per segment").
    """

    K_psi: float = 4.0
    K_r: float = 8.0
    K_psi_i: float = 0.1
    turn_rate: float = TURN_RATE

    def opts(self, psi_d: float, on: bool = True, schedule=()) -> dict:
        """The ``opts`` entries (:data:`HEADING_OPTS`) of this autopilot holding ``psi_d`` (rad).

        ``schedule``: ``(t_start, psi_d)`` pairs (s, rad) of the later headings, in time order (at most
        ``MAX_SEGMENTS - 1``); the last one is held after its start.
        """
        pairs = [(float(t), float(v)) for t, v in schedule]
        if len(pairs) > MAX_SEGMENTS - 1:
            raise InputError(f"{len(pairs) + 1} headings in a schedule; at most {MAX_SEGMENTS} are supported")
        last = pairs[-1][1] if pairs else float(psi_d)
        pairs += [(UNUSED, last)] * (MAX_SEGMENTS - 1 - len(pairs))
        flat = [v for pair in pairs for v in pair]
        return {"heading_on": 1.0 if on else 0.0, "psi_d": float(psi_d), "K_psi": self.K_psi, "K_r": self.K_r,
                "K_psi_i": self.K_psi_i, "turn_rate": self.turn_rate, **dict(zip(SEGMENT_HEADING_OPTS, flat, strict=True))}


#: The heading the vehicle studies (shifter-speed study, robustness, sweeps, Monte Carlo) hold: they fly
#: straight by default; the paper's figures keep its rudder at zero (they fly the paper's circle).
STUDY_HEADING_DEG = 0.0
#: How the studies say so in their outputs.
STUDY_FLIGHT = "straight: heading 0 deg held by the rudder autopilot (control/heading.py)"
CIRCLE_FLIGHT = "rudder at zero (the paper's vehicle): a steady turn"

#: Default heading options of a run: the autopilot off (the paper's rudder at zero).
HEADING_OFF = HeadingGains().opts(0.0, on=False)


def heading_gains(overrides: dict | None = None) -> HeadingGains:
    """The default :class:`HeadingGains` with ``overrides`` by name; unknown or non-finite ones refused."""
    names = [f.name for f in dataclasses.fields(HeadingGains)]
    values = {}
    for k, v in (overrides or {}).items():
        if k not in names:
            raise InputError(f"unknown heading gain '{k}' (valid: {', '.join(names)})")
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise InputError(f"heading gain {k} = {v!r} must be a finite number >= 0")
        values[k] = float(v)
    return HeadingGains(**values)


def smallest_signed_angle(a):
    """``a`` wrapped to (-pi, pi] (Fossen's ssa), as an SX expression."""
    return ca.atan2(ca.sin(a), ca.cos(a))


def scheduled_heading(t, opt):
    """psi_d(t) of a reference with a heading per segment, as an SX expression.

    Heading i holds from its start ``t_psi_i`` (opts; the first, ``psi_d``, from t = 0).  At each start the
    command turns from the previous heading to the new one the short way round (smallest signed angle) at
    ``turn_rate`` rad/s, or steps when it is 0.  A heading that starts before the previous turn ended turns
    from the previous target (the command jumps to it first).
    """
    rate = opt("turn_rate")
    psi_prev = opt("psi_d")
    psi_d = psi_prev
    for i in range(2, MAX_SEGMENTS + 1):
        t_start, psi_i = opt(f"t_psi_{i}"), opt(f"psi_d_{i}")
        turn = smallest_signed_angle(psi_i - psi_prev)
        reach = rate * ca.fmax(t - t_start, 0)
        turn = ca.if_else(rate > 0, ca.fmin(ca.fmax(turn, -reach), reach), turn)
        psi_d = ca.if_else(t >= t_start, psi_prev + turn, psi_d)
        psi_prev = psi_i
    return psi_d


def scheduled_options(opt, t):
    """``opt`` (``opt(name)`` -> opts entry) with ``psi_d`` replaced by :func:`scheduled_heading`'s psi_d(t)."""
    psi_d = scheduled_heading(t, opt)
    return lambda name: psi_d if name == "psi_d" else opt(name)


def heading_rudder(m, xc, opt, dt, p_nom):
    """The autopilot's rudder for one control period.

    Parameters
    ----------
    m : casadi.SX
        Measured state (12): psi and r are read.
    xc : casadi.SX
        Controller state; :data:`XC_DELTA_R` and :data:`XC_PSI_INT` are read.
    opt : callable
        ``opt(name)`` -> the opts entry ``name`` (:data:`HEADING_OPTS`).
    dt : casadi.SX
        Control period, s.
    p_nom : mapping
        The controller's vehicle: ``delta_r_max`` (rad), ``delta_r_rate_max`` (rad/s).

    Returns
    -------
    tuple
        ``(delta_r, (delta_r_next, psi_int_next), diag)``: the applied rudder angle, the next values of
        the autopilot's two xc slots and the :data:`HEADING_OUTPUTS`.  With ``heading_on`` = 0 all are 0.
    """
    on = opt("heading_on")
    e_psi = smallest_signed_angle(m[IX["psi"]] - opt("psi_d"))
    psi_int = xc[XC_PSI_INT]
    delta_cmd = opt("K_psi") * e_psi + opt("K_r") * m[IX["r"]] + opt("K_psi_i") * psi_int
    prev = xc[XC_DELTA_R]
    rate = p_nom["delta_r_rate_max"] * dt
    delta = prev + ca.fmin(ca.fmax(delta_cmd - prev, -rate), rate)                            # servo rate
    delta = ca.fmin(ca.fmax(delta, -p_nom["delta_r_max"]), p_nom["delta_r_max"])              # travel
    limited = ca.fabs(delta - delta_cmd) > 1e-9
    psi_int_next = psi_int + ca.if_else(limited, 0, dt * e_psi)                               # anti-windup
    # Off: exactly 0 everywhere (if_else does not multiply), so the plant sees the paper's rudder.
    delta, delta_cmd = ca.if_else(on, delta, 0), ca.if_else(on, delta_cmd, 0)
    e_psi, psi_int_next = ca.if_else(on, e_psi, 0), ca.if_else(on, psi_int_next, 0)
    diag = {"psi_err": e_psi, "delta_r_cmd": delta_cmd, "delta_r": delta}
    return delta, (delta, psi_int_next), diag


def degrees_to_psi_d(heading_deg: float) -> float:
    """A compass heading in degrees as psi_d in rad (the model's psi: 0 = north, clockwise positive)."""
    return math.radians(heading_deg)


#: Names of the closed-loop linearisation's states: the plant's and the heading integrator's.
CLOSED_LOOP_STATES = (*STATE_NAMES, "psi_int")


def closed_loop_modes(vehicle: Vehicle, gains: HeadingGains | None = None, speed: float | None = None) -> tuple:
    """Modes of the plant at level trim with the heading autopilot closed (ideal rudder), by AD.

    Parameters
    ----------
    vehicle : Vehicle
    gains : HeadingGains, optional
        Default: the autopilot's defaults.
    speed : float, optional
        Trim speed, m/s (default U0).

    Returns
    -------
    tuple
        ``(linearisation, modes)``: the open-loop :class:`auvdepth.model.modes.Linearisation` and the
        closed loop's :class:`~auvdepth.model.modes.Mode` tuple over :data:`CLOSED_LOOP_STATES`.  The
        counterweight is held, as in ``auvdepth modes`` (the depth law's loop stays open), the rudder
        follows ``K_psi psi + K_r r + K_psi_i int psi`` without its limits (small signals at trim).
    """
    g = gains or HeadingGains()
    lin = linearise(vehicle, speed)
    x, delta = ca.SX.sym("x", 12), ca.SX.sym("delta_r")
    f = state_derivative(x, ca.vertcat(lin.x_m_trim, lin.n_trim, delta), vehicle.params)
    b = np.array(ca.Function("b", [x, delta], [ca.jacobian(f, delta)])(lin.x_trim, 0.0)).ravel()
    feedback = np.zeros(12)
    feedback[IX["psi"]], feedback[IX["r"]] = g.K_psi, g.K_r
    A = np.zeros((13, 13))
    A[:12, :12] = lin.A + np.outer(b, feedback)
    A[:12, 12] = b * g.K_psi_i
    A[12, IX["psi"]] = 1.0                                  # d/dt int psi = psi (psi_d = 0 at trim)
    return lin, modes_of(A, CLOSED_LOOP_STATES, ("x", "y", "z"))


@dataclasses.dataclass(frozen=True)
class HeadingLaw:
    """A heading law: its name, what it is, and its rudder function (the signature of :func:`heading_rudder`).

    Attributes
    ----------
    name : str
    description : str
    rudder : callable
        ``rudder(m, xc, opt, dt, p_nom) -> (delta_r, (delta_r_next, psi_int_next), diag)``.
    gains : type
        Its gains' dataclass (with an ``opts(psi_d, on)`` method).
    """

    name: str
    description: str
    rudder: object
    gains: type


#: The heading laws, registered like the depth laws (control/registry.py).
HEADING_LAWS: Registry[HeadingLaw] = Registry("heading law")
HEADING_LAWS.register(HeadingLaw("pid-yaw-damping", "PID on the heading error with yaw-rate damping, rate- and "
                                 "travel-limited rudder (chosen by measurement: docs/guide/straight-and-safe.md)",
                                 heading_rudder, HeadingGains))
#: The law every generated path flies.
DEFAULT_HEADING_LAW = "pid-yaw-damping"
