"""One closed-loop step as a CasADi function: law, actuator, NDO update, plant RK4.

``closed_loop_step(vehicle, controller)`` builds

    step(x, xc, t, ref, gains, unc, dist, p, opts) -> (x_next, xc_next, y)

- the law of :mod:`auvdepth.control.laws` gives the desired x_G (eq. 26 or a
  baseline); eq. 7 turns it into the counterweight command x_m;
- the actuator saturates the command at the travel limits and moves at most
  ``x_m_rate_max * dt`` per step (``opts``; a huge rate is the paper's ideal
  actuator);
- the heading autopilot (:mod:`.heading`, off unless ``opts`` heading_on = 1) sets the rudder;
- the NDO (eq. 14) is advanced over dt by forward Euler with the *applied* x_G;
- the 6-DOF plant (:func:`auvdepth.model.plant_ode_parametric`, parameters
  ``p`` at run time) is integrated by RK4 over dt with the counterweight held
  (zero-order hold), in ``substeps`` sub-steps;
- ``y`` carries the diagnostics named by :data:`OUTPUT_NAMES`, the last one a
  failure code (:data:`FAIL_CODES`) computed symbolically, so the interpreted
  and the generated paths detect NaN/inf and envelope exits identically.

The same function is called from Python (interpreted reference path) and
generated to C (:mod:`auvdepth.codegen`).
"""

from __future__ import annotations

import functools
import json
import math

import casadi as ca
import numpy as np

from ..errors import positive_int
from ..layout import Layout
from ..model import mechanisms
from ..model.dynamics import IX, plant_ode_parametric
from ..model.integrators import rk4
from ..model.parameters import Vehicle
from ..model.schema import PARAM_NAMES
from . import chatter, heading, laws, supervisor
from .gains import N_GAINS, check_controller
from .reference import MAX_SEGMENTS, ROW
from .registry import LAWS

#: opts vector layout: control period and RK4 step (s), shifter speed limit (m/s), 1 to feed
#: d_hat into eq. 26, propeller speed (rev/s), the envelope (pitch limit in rad, depth limits
#: in m) and the |g_q| guard (1/(m s^2)); then the heading autopilot's (heading.HEADING_OPTS) and the
#: depth envelope's supervisor's (supervisor.ENVELOPE_OPTS).
OPT_NAMES = ("dt", "x_m_rate_max", "use_ndo", "n_prop", "pitch_limit", "depth_max", "depth_min", "g_q_min",
             *heading.HEADING_OPTS, *supervisor.ENVELOPE_OPTS)
#: The fields of ``opts``, read and packed by name (:class:`auvdepth.layout.Layout`).
OPTS = Layout("opts", OPT_NAMES)
#: Defaults of a run's options (``auvdepth sim`` and the exported controller's config).
DEFAULT_DT = 0.01
DEFAULT_PITCH_LIMIT_DEG = 80.0
DEFAULT_DEPTH_MAX = 100.0
#: Most RK4 sub-steps per control period: the generated step grows with each (100 take two minutes to
#: compile, 1000 exhaust the compiler). For finer integration, use a smaller dt instead.
MAX_SUBSTEPS = 16
#: The shifter speeds a run or an analysis accepts, m/s (``--rate``, a sweep's x_m_rate_max): beyond them
#: the rate limit, the braking curve and the rate law's region over- or underflow.
SHIFTER_SPEED_RANGE = (1e-6, 100.0)
DEFAULT_DEPTH_MIN = -0.1
DEFAULT_G_Q_MIN_FRAC = 0.1
#: ``unc`` of an exact controller model: (fq_scale, gq_scale).
NOMINAL_UNC = (1.0, 1.0)
#: Diagnostic outputs ``y`` (after the law's, the actuator's and the failure code).
OUTPUT_NAMES = (*laws.LAW_OUTPUTS, "x_G_cmd", "x_m_cmd", "x_m", "x_G", "saturated", *heading.HEADING_OUTPUTS,
                *supervisor.SUPERVISOR_OUTPUTS, *chatter.CHATTER_Y, "d", "fail")
OUTPUT_UNITS = {"z_d": "m", "z_d_dot": "m/s", "e": "m", "theta_d": "rad", "theta_d_dot": "rad/s", "alpha": "rad", "beta": "rad/s",
                "q_d": "rad/s", "q_d_dot": "rad/s^2", "f_q": "rad/s^2", "g_q": "1/(m s^2)",
                "d_hat": "rad/s^2", "guard": "-", "x_G_cmd": "m", "x_m_cmd": "m", "x_m": "m", "x_G": "m",
                "saturated": "-", "d": "rad/s^2", "fail": "-", **heading.HEADING_UNITS,
                **supervisor.SUPERVISOR_UNITS, **chatter.CHATTER_UNITS}
#: Failure codes of the ``fail`` output.
FAIL_CODES = {-1: "the generated step function reported an evaluation error", 0: "ok", 1: "NaN or inf in the state",
              2: "pitch beyond the pitch limit",
              3: "depth beyond the depth limit", 4: "broached: the vehicle left the water (z above the surface limit)",
              5: "non-finite control command (NaN or inf in the law's outputs: gains or model far out of range)",
              6: "non-finite measurement (NaN or inf in what the law read: sensor noise, bias or resolution far "
                 "out of range)"}
#: Failure code of a law output (theta_d, alpha, beta, q_d, x_G_cmd, x_m_cmd, ...) that is NaN or inf:
#: the travel clipping (fmin/fmax) would otherwise turn a NaN command into a finite, wrong one.
NONFINITE_COMMAND = 5
#: The law's outputs that :func:`failure_code` checks for NaN/inf (both loops).
COMMAND_OUTPUTS = (*laws.LAW_OUTPUTS, "x_G_cmd", "x_m_cmd")
#: Failure code of a measurement the law read that is NaN or inf (environment runs).
NONFINITE_MEASUREMENT = 6
#: Largest finite double: |v| <= DBL_MAX is false exactly for NaN and +-inf.
DBL_MAX = float(np.finfo(float).max)
N_Y = len(OUTPUT_NAMES)
#: The step's controller state: the law's xc (laws.N_XC), then the direction of the shifter's last move
#: (it counts the reversals, :mod:`.chatter`); the law never reads it.
XC_X_M_DIRECTION = laws.N_XC
N_XC_STEP = laws.N_XC + 1
N_REF = MAX_SEGMENTS * ROW
#: Slot of the failure code in ``y``.
FAIL_INDEX = OUTPUT_NAMES.index("fail")


def _opt(opts, name: str):
    """Entry ``name`` of an options vector (layout :data:`OPTS`)."""
    return OPTS.view(opts)[name]


def options_vector(vehicle: Vehicle, dt: float = DEFAULT_DT, x_m_rate_max: float | None = None,
                   pitch_limit_deg: float = DEFAULT_PITCH_LIMIT_DEG, depth_max: float = DEFAULT_DEPTH_MAX,
                   depth_min: float = DEFAULT_DEPTH_MIN, g_q_min_frac: float = DEFAULT_G_Q_MIN_FRAC,
                   heading_opts: dict | None = None, envelope: dict | None = None) -> np.ndarray:
    """The ``opts`` input of the step (layout :data:`OPT_NAMES`).

    Parameters
    ----------
    vehicle : Vehicle
        Nominal vehicle: its propeller speed n0, its shifter speed (when
        ``x_m_rate_max`` is None) and the scale of the |g_q| guard.
    dt : float
        Control period and RK4 step, s.
    x_m_rate_max : float, optional
        Shifter speed limit, m/s.
    pitch_limit_deg, depth_max, depth_min : float
        The envelope: a run stops beyond it.
    g_q_min_frac : float
        The guard keeps |g_q| >= this fraction of W/(I_yy - M_qdot) (|theta| ~ 84 deg at 0.1).
    heading_opts : dict, optional
        The autopilot's entries (:meth:`.heading.HeadingGains.opts`); default off (rudder at zero).
    envelope : dict, optional
        The supervisor's entries (:func:`.supervisor.envelope_opts`); default off.

    Returns
    -------
    numpy.ndarray
    """
    W = (vehicle["m_h"] + vehicle["m_m"]) * vehicle["g"]
    opts = dict(dt=dt, x_m_rate_max=vehicle["x_m_rate_max"] if x_m_rate_max is None else x_m_rate_max,
                use_ndo=1.0, n_prop=vehicle["n0"], pitch_limit=math.radians(pitch_limit_deg),
                depth_max=depth_max, depth_min=depth_min,
                g_q_min=g_q_min_frac * W / (vehicle["I_yy"] - vehicle["M_qdot"]))
    opts.update(heading.HEADING_OFF if heading_opts is None else heading_opts)
    opts.update(supervisor.ENVELOPE_OFF if envelope is None else envelope)
    return OPTS.pack(opts)


def controller_outputs(controller, x, xc, t, ref, gains, unc, opts, p_nom):
    """Law plus actuator: the applied counterweight and the next controller state.

    Parameters
    ----------
    controller : str
        One of :data:`auvdepth.control.gains.CONTROLLERS`.
    x, xc, t, ref, gains, unc, opts : casadi.SX
        As for :func:`closed_loop_step`.
    p_nom : mapping
        The controller's (nominal) vehicle parameters.

    Returns
    -------
    tuple
        ``(x_m_applied, xc_next, diag)`` where diag holds :data:`OUTPUT_NAMES`
        except ``d`` and ``fail``; the applied rudder angle is ``diag["delta_r"]``.
    """
    spec = LAWS.get(controller)
    dt, rate, use_ndo = _opt(opts, "dt"), _opt(opts, "x_m_rate_max"), _opt(opts, "use_ndo")
    if not spec.uses_ndo:
        use_ndo = 0                                      # e.g. the paper's "without NDO" case
    x_G_cmd, int_rates, diag = laws.law(controller, laws.LawCall(x=x, xc=xc, t=t, table=ref, gains=gains, unc=unc,
                                                                 p=p_nom, g_q_min=_opt(opts, "g_q_min"), use_ndo=use_ndo,
                                                                 dt=dt, x_m_rate_max=rate))
    x_m_cmd = mechanisms.counterweight_for_x_G(p_nom, x_G_cmd)                    # eq. 7 inverted
    x_m_prev = xc[laws.XC_X_M]
    x_m_cmd, acted = supervisor.supervise(x, x_m_cmd, x_m_prev, rate, lambda n: _opt(opts, n), p_nom)
    step = ca.fmin(ca.fmax(x_m_cmd - x_m_prev, -rate * dt), rate * dt)             # rate limit
    x_m = ca.fmin(ca.fmax(x_m_prev + step, p_nom["x_m_min"]), p_nom["x_m_max"])    # travel limit
    x_m = ca.if_else(all_finite(x_m_cmd), x_m, x_m_cmd)     # a NaN/inf command stays visible (no clipping)
    saturated = ca.fabs(x_m - x_m_cmd) > 1e-9
    x_G = mechanisms.centre_of_gravity(p_nom, x_m)[0]
    # NDO update with the applied x_G (eq. 14), forward Euler over dt.
    if spec.carries_ndo:
        L = gains[spec.gain_index("L")]
        F_next = xc[laws.XC_F_HAT] + dt * laws.ndo_rate(diag["f_q"], diag["g_q"], x_G, diag["d_hat"], L)
    else:
        F_next = xc[laws.XC_F_HAT]
    # Baseline integrators: conditional integration (frozen while saturated: anti-windup); an observer's
    # state in those slots is not an integrator of the error and runs on (Law.integrators_anti_windup).
    running = ca.if_else(saturated, 0, 1) if spec.integrators_anti_windup else 1
    ints = xc[laws.XC_INTEGRATORS] + running * dt * int_rates
    autopilot = heading.HEADING_LAWS.get(heading.DEFAULT_HEADING_LAW).rudder
    rudder_opt = heading.scheduled_options(lambda n: _opt(opts, n), t)    # psi_d(t): a heading per segment
    _, rudder_next, rudder_diag = autopilot(x, xc, rudder_opt, dt, p_nom)
    diag.update(x_G_cmd=x_G_cmd, x_m_cmd=x_m_cmd, x_m=x_m, x_G=x_G, saturated=saturated, supervisor=acted,
                **rudder_diag)
    return x_m, ca.vertcat(F_next, x_m, ints, *rudder_next), diag


def all_finite(v):
    """SX: 1 if every element of ``v`` is finite (|v_i| <= DBL_MAX is false for NaN and +-inf), else 0."""
    ok = 1
    for i in range(v.numel()):
        ok = ca.logic_and(ok, ca.fabs(v[i]) <= DBL_MAX)
    return ok


def failure_code(x, x_next, command, measured, opts):
    """Failure code (see :data:`FAIL_CODES`) of one step, as an SX expression: the one definition.

    Every closed loop (the paper-setting step here, the environment loop's plant step in
    :mod:`.environment_loop`) calls this with all of its arguments, so a check added here holds in
    every driver (``codegen/driver.c``, ``codegen/env_driver.c``) and in their interpreted twins.

    Parameters
    ----------
    x : casadi.SX
        The state at the start of the step: if it is already non-finite, the code is 1 (the state is
        the cause), whatever else is wrong.
    x_next : casadi.SX
        State after the step.
    command : casadi.SX
        The law's outputs of the step (:data:`NONFINITE_COMMAND` if one is NaN or inf): the travel
        and rate clipping downstream would otherwise turn a NaN command into a finite, wrong one.
    measured : casadi.SX
        What the law read in place of the state: the measurements of an environment run
        (:data:`NONFINITE_MEASUREMENT` if one is NaN or inf), ``x`` itself in the paper's loop.
    opts : casadi.SX
        Options vector (pitch_limit, depth_max, depth_min used).

    Returns
    -------
    casadi.SX
        Each element is tested (an overflowing sum would call a finite state non-finite); the
        envelope checks are separate.
    """
    z, theta = x_next[IX["z"]], x_next[IX["theta"]]
    code = ca.if_else(z < _opt(opts, "depth_min"), 4, 0)
    code = ca.if_else(z > _opt(opts, "depth_max"), 3, code)
    code = ca.if_else(ca.fabs(theta) > _opt(opts, "pitch_limit"), 2, code)
    code = ca.if_else(all_finite(x_next), code, 1)
    code = ca.if_else(all_finite(command), code, NONFINITE_COMMAND)
    code = ca.if_else(all_finite(measured), code, NONFINITE_MEASUREMENT)
    return ca.if_else(all_finite(x), code, 1)


def state_failure_code(x_next, opts):
    """:func:`failure_code` of a state alone (no law ran: the open loop, a test of the envelope)."""
    return failure_code(x_next, x_next, ca.DM.zeros(1), ca.DM.zeros(1), opts)


@functools.lru_cache(maxsize=32)
def _step_cached(vehicle_json, controller, substeps):
    p_nom = json.loads(vehicle_json)
    x = ca.SX.sym("x", 12)
    xc = ca.SX.sym("xc", N_XC_STEP)
    t = ca.SX.sym("t")
    ref = ca.SX.sym("ref", N_REF)
    gains = ca.SX.sym("gains", N_GAINS)
    unc = ca.SX.sym("unc", 2)
    dist = ca.SX.sym("dist", 2)
    p = ca.SX.sym("p", len(PARAM_NAMES))
    opts = ca.SX.sym("opts", len(OPT_NAMES))

    x_m, xc_next, diag = controller_outputs(controller, x, xc[:laws.N_XC], t, ref, gains, unc, opts, p_nom)
    direction, moves = chatter.shifter_chatter(xc[laws.XC_X_M], x_m, xc[XC_X_M_DIRECTION], t,
                                               _opt(opts, "x_m_rate_max"), _opt(opts, "dt"))
    diag.update(moves)
    xc_next = ca.vertcat(xc_next, direction)
    plant = plant_ode_parametric()
    u = ca.vertcat(x_m, _opt(opts, "n_prop"), diag["delta_r"])
    f = lambda s: plant(s, u, p, dist)
    x_next = rk4(f, x, _opt(opts, "dt"), substeps)
    # True d as the controller sees it: q_dot of the 6-DOF plant minus its model (eq. 12).
    d = f(x)[IX["q"]] - diag["f_q"] - diag["g_q"] * diag["x_G"]
    command = ca.vertcat(*[diag[n] for n in COMMAND_OUTPUTS], diag["delta_r_cmd"])
    diag.update(d=d, fail=failure_code(x, x_next, command, x, opts))
    y = ca.vertcat(*[diag[n] for n in OUTPUT_NAMES])
    # Common subexpressions once (the RK4 stages, the law and d share many): about
    # half the instructions, same operations, so the same results to the bit.
    x_next, xc_next, y = ca.cse([x_next, xc_next, y])
    name = "cl_" + controller.replace("-", "_")
    return ca.Function(name, [x, xc, t, ref, gains, unc, dist, p, opts], [x_next, xc_next, y],
                       ["x", "xc", "t", "ref", "gains", "unc", "dist", "p", "opts"],
                       ["x_next", "xc_next", "y"])


def closed_loop_step(vehicle: Vehicle, controller: str, substeps: int = 1) -> ca.Function:
    """The closed-loop step function of ``controller`` for ``vehicle``.

    Parameters
    ----------
    vehicle : Vehicle
        Its parameters are the controller's nominal model (baked in); the plant's
        parameters are the runtime input ``p`` (normally ``vehicle.vector()``,
        perturbed by Monte Carlo).
    controller : str
        One of :data:`auvdepth.control.gains.CONTROLLERS`.
    substeps : int
        RK4 sub-steps per control period.

    Returns
    -------
    casadi.Function
        ``(x[12], xc[N_XC_STEP], t, ref[48], gains[8], unc[2], dist[2], p[n_params], opts[len(OPT_NAMES)])
        -> (x_next[12], xc_next[N_XC_STEP], y[N_Y])``.
    """
    check_controller(controller)
    return _step_cached(vehicle.params_json(), controller, positive_int(substeps, "--substeps", MAX_SUBSTEPS))
