"""The closed loop on a vehicle as it is: measured state, a control period, real actuators, a current.

Used only when a run has an environment (``--environment``); without one the
step of :mod:`.closed_loop` runs, untouched.  The loop has two CasADi
functions, called by a driver (the C one in ``codegen/env_driver.c``, the
interpreted one in ``auvdepth.scripts.simulation.env_simulate``) that owns
the sensors (sample and hold, noise, bias, quantisation, delay, dropout),
the random numbers and the timing:

``env_ctrl(m, xc, t, ref, gains, unc, opts) -> (x_m_ctrl, xc_next, ylaw)``
    once per control period: the law of :mod:`.laws` on the *measured* state
    ``m`` (12), with the shifter model of :func:`.closed_loop.controller_outputs`
    (rate limit at ``opts`` x_m_rate_max over the control period ``opts`` dt,
    travel limit) and the NDO (eq. 14) fed the commanded x_G.  ``x_m_ctrl`` is
    the command sent to the shifter.

``env_plant(x, a, x_m_ctrl, ylaw, meas, t, ref, unc, p, dist, V_c, opts, eopts, sea) -> (x_next, a_next, y)``
    once per plant step ``h``: the shifter (command on its position grid,
    deadband, speed and acceleration limits, stuck from ``t_stuck``), the
    propeller's first-order lag, and RK4 of the 6-DOF plant in the current
    (:func:`auvdepth.model.dynamics.plant_ode_current`) and, in a library built with waves, the sea
    ``sea`` (:func:`auvdepth.model.waves.orbital_kinematics`; the driver draws its frequencies and
    phases, and without waves ``sea`` is 2 unused numbers).  ``a`` = (x_m, v_m, n)
    is the actuators' state.  ``y`` carries :data:`ENV_OUTPUT_NAMES`: the
    law's diagnostics held from the last control period, with ``e`` the
    *true* depth error (the law's own, measured one is ``e_meas``), the
    actuators, the current and the measurements, and the failure code last.
"""

from __future__ import annotations

import dataclasses
import functools
import json

import casadi as ca

from ..errors import positive_int
from ..layout import Layout
from ..model import mechanisms
from ..model.dynamics import IX, STATE_NAMES, plant_ode_current
from ..model.integrators import rk4, rk4_timed
from ..model.parameters import Vehicle
from ..model.schema import PARAM_NAMES
from ..model.waves import orbital_kinematics, wave_table_size
from . import closed_loop, heading, laws, supervisor
from .chatter import shifter_chatter
from .closed_loop import MAX_SUBSTEPS
from .depth_plane import depth_plane_terms
from .gains import N_GAINS, check_controller
from .reference import reference_expressions

#: Measured channels, in the driver's order: depth sensor, AHRS attitude, IMU rates, DVL velocities.
CHANNELS = ("z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
N_CH = len(CHANNELS)
#: Outputs of env_ctrl's ``ylaw``: the law's diagnostics and the command's, then the heading
#: autopilot's (its ``delta_r`` is the rudder angle the plant holds over the control period).
LAW_Y = (*laws.LAW_OUTPUTS, "x_G_cmd", "x_m_cmd", "saturated", *heading.HEADING_OUTPUTS,
         *supervisor.SUPERVISOR_OUTPUTS)
#: Diagnostics ``y`` of an environment run (the names of closed_loop.OUTPUT_NAMES first, fail last).
ENV_OUTPUT_NAMES = (*closed_loop.OUTPUT_NAMES[:-1],
                    "e_meas", "x_m_ctrl", "v_m", "n", "current_north", "current_east", "current_down",
                    *(f"{c}_meas" for c in CHANNELS), "fail")
ENV_OUTPUT_UNITS = dict(closed_loop.OUTPUT_UNITS, e_meas="m", x_m_ctrl="m", v_m="m/s", n="rev/s",
                        current_north="m/s", current_east="m/s", current_down="m/s",
                        **{f"{c}_meas": u for c, u in zip(CHANNELS, ("m", "rad", "rad", "rad", "m/s", "m/s", "m/s",
                                                                    "rad/s", "rad/s", "rad/s"), strict=True)})
N_ENV_Y = len(ENV_OUTPUT_NAMES)
#: Actuator state ``a``: shifter position (m), shifter speed (m/s), propeller speed (rev/s), direction of
#: the shifter's last move (+1, -1; 0 before the first; it counts the reversals).
ACTUATOR_NAMES = ("x_m", "v_m", "n", "x_m_direction")
#: ``eopts`` layout: plant step h (s); shifter speed (m/s) and acceleration (m/s^2) limits,
#: deadband and position resolution (m), time it sticks (s, inf = never); the propeller's lag
#: factor 1 - exp(-h / tau) and commanded speed (rev/s); the current's shear d V_c / dz (1/s, 3).
EOPT_NAMES = ("h", "rate_max", "accel_max", "deadband", "resolution", "t_stuck", "prop_alpha", "n_cmd",
              "shear_north", "shear_east", "shear_down")


#: The fields of ``eopts`` (read by name: ``EOPTS.view(eopts).h``).
EOPTS = Layout("eopts", EOPT_NAMES)


def measured_state(x_true, meas):
    """The 12-state vector the law reads: the channels from ``meas``; x, y (read by no law) true."""
    m = [x_true[i] for i in range(12)]
    for k, c in enumerate(CHANNELS):
        m[IX[c]] = meas[k]
    return m


def shifter(x_m, v_m, cmd, t, eopts, x_m_min, x_m_max):
    """One plant step of the shifter: grid, deadband, speed and acceleration limits, a stuck fault.

    The speed aimed at is the fastest that still stops on the target under the
    acceleration limit (its discrete braking curve), at most the rate limit and
    |e| / h; the speed then changes by at most a_max h.  At the ends of the
    travel the shifter stops (speed 0).  With a_max = inf, no deadband and
    no grid this is the rate limit of the paper-setting step.

    Returns
    -------
    tuple
        ``(x_m_next, v_m_next)``.
    """
    eo = EOPTS.view(eopts)
    h, res, band, rate, acc = eo.h, eo.resolution, eo.deadband, eo.rate_max, eo.accel_max
    target = ca.if_else(res > 0, res * ca.floor(cmd / ca.fmax(res, 1e-300) + 0.5), cmd)    # position grid
    target = ca.fmin(ca.fmax(target, x_m_min), x_m_max)
    err = target - x_m
    mag = ca.fabs(err)
    # The fastest speed that can still stop on the target decelerating by acc h per step:
    # v h + (v - acc h) h + ... = |e|, i.e. v^2 / (2 acc) + v h / 2 = |e| (inf when acc = inf).
    brake = ca.if_else(acc < 1e300, ca.sqrt(acc * acc * h * h / 4 + 2 * acc * mag) - acc * h / 2, mag / h)
    v_aim = ca.sign(err) * ca.fmin(ca.fmin(rate, brake), mag / h)
    v_aim = ca.if_else(mag > band, v_aim, 0)                                               # deadband
    v_new = v_m + ca.fmin(ca.fmax(v_aim - v_m, -acc * h), acc * h)
    x_new = x_m + v_new * h
    clipped = ca.fmin(ca.fmax(x_new, x_m_min), x_m_max)
    v_new = ca.if_else(clipped == x_new, v_new, 0)
    stuck = t >= eo.t_stuck
    return ca.if_else(stuck, x_m, clipped), ca.if_else(stuck, 0, v_new)


@functools.lru_cache(maxsize=16)
def _functions(vehicle_json, controller, substeps, n_waves):
    p_nom = json.loads(vehicle_json)
    opts = ca.SX.sym("opts", len(closed_loop.OPT_NAMES))
    ref = ca.SX.sym("ref", closed_loop.N_REF)
    unc = ca.SX.sym("unc", 2)
    t = ca.SX.sym("t")
    xc = ca.SX.sym("xc", laws.N_XC)

    m = ca.SX.sym("m", 12)
    gains = ca.SX.sym("gains", N_GAINS)
    x_m_ctrl, xc_next, diag = closed_loop.controller_outputs(controller, m, xc, t, ref, gains, unc, opts, p_nom)
    ylaw = ca.vertcat(*[diag[n] for n in LAW_Y])
    x_m_ctrl, xc_next, ylaw = ca.cse([x_m_ctrl, xc_next, ylaw])
    name = controller.replace("-", "_")
    ctrl = ca.Function("env_ctrl_" + name, [m, xc, t, ref, gains, unc, opts], [x_m_ctrl, xc_next, ylaw],
                       ["m", "xc", "t", "ref", "gains", "unc", "opts"], ["x_m_ctrl", "xc_next", "ylaw"])

    x = ca.SX.sym("x", 12)
    a = ca.SX.sym("a", len(ACTUATOR_NAMES))
    cmd = ca.SX.sym("x_m_ctrl")
    ylaw_in = ca.SX.sym("ylaw", len(LAW_Y))
    meas = ca.SX.sym("meas", N_CH)
    p = ca.SX.sym("p", len(PARAM_NAMES))
    dist = ca.SX.sym("dist", 2)
    V_c = ca.SX.sym("V_c", 3)
    eopts = ca.SX.sym("eopts", EOPTS.size)
    eo = EOPTS.view(eopts)
    x_m, v_m = shifter(a[0], a[1], cmd, t, eopts, p_nom["x_m_min"], p_nom["x_m_max"])
    n = a[2] + eo.prop_alpha * (eo.n_cmd - a[2])     # first-order lag, exact over h
    shear = ca.vertcat(eo.shear_north, eo.shear_east, eo.shear_down)
    sea = ca.SX.sym("sea", wave_table_size(n_waves))
    plant = plant_ode_current(n_waves)
    u = ca.vertcat(x_m, n, ylaw_in[LAW_Y.index("delta_r")])        # the rudder held over the control period
    if n_waves:
        f = lambda s, tau: plant(s, u, p, dist, V_c, shear, tau, sea)
        x_next = rk4_timed(f, x, t, eo.h, substeps)
        V_c_here = V_c + ca.vertcat(*orbital_kinematics(x[0:3], ca.SX.zeros(3), t, sea, p[PARAM_NAMES.index("g")],
                                                        n_waves)[0])
        f_start = lambda s: f(s, t)
    else:
        f = lambda s: plant(s, u, p, dist, V_c, shear)
        x_next = rk4(f, x, eo.h, substeps)
        V_c_here, f_start = V_c, f
    direction, chatter = shifter_chatter(a[0], x_m, a[3], t, eo.rate_max, eo.h)
    y = _outputs(_PlantStep(x=x, x_next=x_next, t=t, ref=ref, unc=unc, opts=opts, ylaw=ylaw_in, meas=meas, cmd=cmd,
                            actuators=(x_m, v_m, n), V_c=V_c_here, shear=shear, chatter=chatter), p_nom, f_start)
    x_next, a_next, y = ca.cse([x_next, ca.vertcat(x_m, v_m, n, direction), y])
    plant_f = ca.Function("env_plant_" + name + ("_waves" if n_waves else ""),
                          [x, a, cmd, ylaw_in, meas, t, ref, unc, p, dist, V_c, opts, eopts, sea], [x_next, a_next, y],
                          ["x", "a", "x_m_ctrl", "ylaw", "meas", "t", "ref", "unc", "p", "dist", "V_c", "opts",
                           "eopts", "sea"], ["x_next", "a_next", "y"])
    return ctrl, plant_f


@dataclasses.dataclass(frozen=True)
class _PlantStep:
    """The symbols of one plant step that its diagnostics are made of."""

    x: ca.SX
    """State at the start of the step (12)."""
    x_next: ca.SX
    """State at its end."""
    t: ca.SX
    """Time, s."""
    ref: ca.SX
    """Reference table."""
    unc: ca.SX
    """The controller's model-error factors ``(fq_scale, gq_scale)``."""
    opts: ca.SX
    """The closed loop's options (closed_loop.OPT_NAMES)."""
    ylaw: ca.SX
    """The law's diagnostics of the last control period (:data:`LAW_Y`)."""
    meas: ca.SX
    """The readings the law got (:data:`CHANNELS`)."""
    cmd: ca.SX
    """The counterweight command applied."""
    actuators: tuple
    """``(x_m, v_m, n)`` after the step: shifter position and speed, propeller speed."""
    V_c: ca.SX
    """Current at the surface, m/s (north, east, down), plus the waves' orbital velocity at the vehicle."""
    shear: ca.SX
    """Its change with depth, 1/s."""
    chatter: dict
    """The step's chatter diagnostics (:func:`shifter_chatter`)."""


def _outputs(step: _PlantStep, p_nom, f):
    """The diagnostics ``y`` (:data:`ENV_OUTPUT_NAMES`) of one plant step (``f``: the plant's ODE)."""
    x, x_next, t, ref, unc, opts = step.x, step.x_next, step.t, step.ref, step.unc, step.opts
    ylaw, meas, cmd, V_c, shear = step.ylaw, step.meas, step.cmd, step.V_c, step.shear
    out = {name: ylaw[i] for i, name in enumerate(LAW_Y)}
    out.update(step.chatter)
    x_m, v_m, n = step.actuators
    z_d, z_d_dot, _, _ = reference_expressions(t, ref)
    x_G = mechanisms.centre_of_gravity(p_nom, x_m)[0]
    # True d as in the paper-setting step (eq. 12), at the true state with the controller's model.
    f_q0, g_q0 = depth_plane_terms(x, p_nom)
    g_q, _ = laws.guard_g_q(unc[1] * g_q0, closed_loop.OPTS.view(opts)["g_q_min"])
    d = f(x)[IX["q"]] - unc[0] * f_q0 - g_q * x_G
    V_here = V_c + shear * x[IX["z"]]
    out.update(e_meas=out["e"], e=x[IX["z"]] - z_d, z_d=z_d, z_d_dot=z_d_dot, x_m=x_m, x_G=x_G, d=d,
               x_m_ctrl=cmd, v_m=v_m, n=n, current_north=V_here[0], current_east=V_here[1],
               current_down=V_here[2])
    command = ca.vertcat(*[ylaw[LAW_Y.index(nm)] for nm in closed_loop.COMMAND_OUTPUTS], cmd)
    out["fail"] = closed_loop.failure_code(x, x_next, command, meas, opts)
    for k, c in enumerate(CHANNELS):
        out[f"{c}_meas"] = meas[k]
    return ca.vertcat(*[out[nm] for nm in ENV_OUTPUT_NAMES])


def environment_functions(vehicle: Vehicle, controller: str, substeps: int = 1, n_waves: int = 0) -> tuple:
    """The two CasADi functions of the environment loop, ``(env_ctrl, env_plant)``.

    Parameters
    ----------
    vehicle : Vehicle
        Its parameters are the controller's nominal model (baked in); the
        plant's are the runtime input ``p``.
    controller : str
        One of :data:`auvdepth.control.gains.CONTROLLERS`.
    substeps : int
        RK4 sub-steps per plant step h.
    n_waves : int
        Wave components of the plant (0: no waves; the plant's ``sea`` input is then unused).

    Returns
    -------
    tuple of casadi.Function
        See the module docstring.
    """
    check_controller(controller)
    return _functions(vehicle.params_json(), controller,
                      positive_int(substeps, "--substeps", MAX_SUBSTEPS), int(n_waves))


def inputs_read(vehicle: Vehicle, controller: str) -> dict:
    """What a law reads: the entries of each input its command and its next state depend on (by AD).

    Parameters
    ----------
    vehicle : Vehicle
    controller : str

    Returns
    -------
    dict
        Input name of ``env_ctrl`` (``m``, ``xc``, ``t``, ``ref``, ``gains``, ``unc``, ``opts``) -> the
        indices read, in order (structurally: an entry whose Jacobian column has no non-zero).
    """
    ctrl, _ = environment_functions(vehicle, controller)
    symbols = [ca.SX.sym(ctrl.name_in(i), ctrl.size_in(i)) for i in range(ctrl.n_in())]
    # The depth law's reads: the heading autopilot and the envelope supervisor off (constant 0 switches,
    # which CasADi folds away) and the law's own slots of the next state.
    args = list(symbols)
    off = heading.HEADING_OPTS + supervisor.ENVELOPE_OPTS
    args[ctrl.index_in("opts")] = ca.vertcat(*[0 if n in off else symbols[ctrl.index_in("opts")][k]
                                               for k, n in enumerate(closed_loop.OPT_NAMES)])
    out = ctrl.call(args)
    command = ca.vertcat(out[0], out[1][:heading.XC_DELTA_R])
    read = {}
    for i, sym in enumerate(symbols):
        J = ca.jacobian(command, sym)
        read[ctrl.name_in(i)] = tuple(j for j in range(sym.numel()) if J[:, j].nnz())
    return read


def states_read(vehicle: Vehicle, controller: str) -> tuple:
    """The states a law reads: those its command and its next state depend on (structurally, by AD).

    Returns
    -------
    tuple of str
        Names of :data:`auvdepth.model.STATE_NAMES`, in that order (see :func:`inputs_read`).
    """
    return tuple(STATE_NAMES[j] for j in inputs_read(vehicle, controller)["m"])


def reads_model_error(vehicle: Vehicle, controller: str) -> bool:
    """True if the law's command or next state depends on the model error (``unc``: its f_q, g_q scales), by AD."""
    return bool(inputs_read(vehicle, controller)["unc"])
