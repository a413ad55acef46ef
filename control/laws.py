"""Depth control laws as CasADi expressions: NDO + backstepping (eqs. 14-26) and three baselines.

Every law maps the measured 6-DOF state, the controller state, the time and
the reference table to a desired centre-of-gravity position ``x_G`` (the
paper's control, eq. 26); the closed loop (:mod:`auvdepth.control.closed_loop`)
turns it into a counterweight position with eq. 7, applies the actuator
limits and feeds the *applied* x_G back to the NDO.

``backstepping-ndo-rate`` is a rate-aware variant of the paper's law for a
real (slow) counterweight shifter: the same NDO (eq. 14) and eq. 26, with a
bounded desired pitch about the reference's previewed path angle, and a q_d
without the u e cross term (see :func:`rate_aware_law`, :func:`rate_theta_d`
and docs/rate_aware_law.md).

Controller state ``xc`` (6): ``F_hat`` (NDO, eq. 14), ``x_m`` applied (m),
two integrator states used by the baselines, and the heading autopilot's two
(:mod:`.heading`: the applied rudder angle and the integrated heading error).
"""

from __future__ import annotations

import dataclasses
import functools

import casadi as ca

from ..model import mechanisms
from ..model.dynamics import IX, kinematics
from . import los_smc, nmpc, nmpc_current
from .depth_plane import depth_plane_terms
from .reference import reference_depth, reference_expressions
from .registry import LAWS, Gain, Law

#: The rate-aware law for a real (slow) shifter, issue 10 (its own gain family).
RATE_LAW = "backstepping-ndo-rate"
#: backstepping-ndo-u (eq. 18b with the measured surge speed u in place of U0; the paper chose U0 "for a
#: smoother signal") floors u at U_FLOOR_FRAC U0 so that theta_d stays finite from rest.
U_FLOOR_FRAC = 0.25
#: The rate-aware law's feed-forward of the reference's path angle is clipped at this fraction of theta_max
#: (its desired pitch stays below theta_max, and the feedback keeps some room on both sides).
FF_FRACTION = 0.9

#: Controller state ``xc`` layout: the NDO state F_hat (eq. 14), the applied counterweight
#: position x_m (m, the rate limiter's memory), and two integrator states of the baselines;
#: slots 4 and 5 are the heading autopilot's (heading.XC_DELTA_R, heading.XC_PSI_INT).
XC_F_HAT, XC_X_M, XC_INTEGRATORS = 0, 1, slice(2, 4)
N_XC = 6          # slots of xc (see XC_*)
#: Names of the law's diagnostic outputs (same for every law; unused ones are 0).
LAW_OUTPUTS = ("z_d", "z_d_dot", "e", "theta_d", "theta_d_dot", "alpha", "beta", "q_d", "q_d_dot",
               "f_q", "g_q", "d_hat", "guard")


def assumed_state_derivative(x):
    """State derivative used to differentiate theta_d and q_d along the model.

    Parameters
    ----------
    x : casadi.SX
        Measured 6-DOF state.

    Returns
    -------
    casadi.SX
        Kinematics (eq. 1) exact from the measured state; body accelerations
        u_dot = v_dot = w_dot = 0 by the paper's assumptions of eq. 11.

    Notes
    -----
    theta_d depends on (z, t) and q_d on (z, theta, phi, u, v, w, t), so their
    derivatives need z_dot, theta_dot, phi_dot (known exactly from the measured
    velocities through eq. 1) and u_dot, v_dot, w_dot.  The latter are taken
    as zero, the assumptions under which f_q and g_q were derived: the nominal
    6-DOF values would couple w_dot to q_dot and hence to x_G through the mass
    matrix, making eq. 26 implicit in its own output.  What this drops is part
    of d, which the NDO estimates.
    """
    return ca.vertcat(kinematics(x), ca.SX.zeros(6))


def ndo_estimate(F_hat, q, L):
    """NDO output, eq. 14 first line: ``d_hat = F_hat + L q``."""
    return F_hat + L * q


def ndo_state_for(d_hat, q, L):
    """The NDO state that gives estimate ``d_hat`` at pitch rate ``q`` (eq. 14 solved for F_hat).

    ``ndo_state_for(0, q0, L)`` starts the observer with d_hat(0) = 0.
    """
    return d_hat - L * q


def ndo_rate(f_q, g_q, x_G, d_hat, L):
    """NDO state rate, eq. 14 second line (with x_G, see seed-notes): ``F_hat_dot = -L (f_q + g_q x_G + d_hat)``."""
    return -L * (f_q + g_q * x_G + d_hat)


def guard_g_q(g_q, g_q_min):
    """Keep |g_q| >= g_q_min with g_q's nominal (negative) sign, so eq. 26 stays finite.

    Returns
    -------
    tuple
        ``(g_q_used, guard_active)``.
    """
    active = g_q > -g_q_min
    return ca.if_else(active, -g_q_min, g_q), active


@dataclasses.dataclass(frozen=True)
class LawInputs:
    """What a law's builder (:attr:`auvdepth.control.registry.Law.build`) is given, as computed in :func:`law`."""

    #: Measured 6-DOF state (12).
    x: ca.SX
    #: Controller state (:data:`N_XC`): F_hat, applied x_m, two integrators.
    xc: ca.SX
    #: Time, s.
    t: ca.SX
    #: Depth error z - z_d (eq. 16).
    e: ca.SX
    #: Reference rate z_d_dot.
    z_d_dot: ca.SX
    #: The controller's depth-plane model (eq. 12, with the model error applied); g_q already guarded.
    f_q: ca.SX
    g_q: ca.SX
    #: Gain vector (the law's gains first, in :attr:`Law.gain_names` order).
    gains: ca.SX
    #: 1 to feed d_hat into eq. 26, 0 for the paper's "without NDO" case.
    use_ndo: ca.SX
    #: Reference table (:mod:`auvdepth.control.reference`): a law with preview reads z_d ahead from it.
    table: ca.SX
    #: Control period (s) and shifter speed limit (m/s) of the run, for a law that plans the shifter's motion.
    dt: ca.SX = None
    x_m_rate_max: ca.SX = None
    #: The controller's vehicle parameters (its model).
    p: object = None


@dataclasses.dataclass(frozen=True)
class LawCall:
    """What a depth law is evaluated on (:func:`law`): the signals, the reference and the controller's model.

    Attributes
    ----------
    x : casadi.SX
        Measured 6-DOF state (12).
    xc : casadi.SX
        Controller state (:data:`N_XC`): F_hat, applied x_m, two integrators, the heading slots.
    t : casadi.SX
        Time, s.
    table : casadi.SX
        Reference table (see :mod:`auvdepth.control.reference`).
    gains : casadi.SX
        Gain vector (:data:`auvdepth.control.gains.N_GAINS` slots, the law's names first).
    unc : casadi.SX
        ``(fq_scale, gq_scale)``: the controller's f_q and g_q are the nominal ones times these (model
        uncertainty, Fig. 9-10).
    p : mapping
        Nominal vehicle parameters (the controller's model).
    g_q_min : casadi.SX
        Guard on |g_q|.
    use_ndo : casadi.SX
        1 to feed d_hat into eq. 26, 0 for the paper's "without NDO" case.
    dt, x_m_rate_max : casadi.SX
        Control period (s) and shifter speed limit (m/s): the ``opts`` of the run (a law that plans the
        shifter's motion reads them; the defaults are ``auvdepth sim``'s).
    """

    x: object
    xc: object
    t: object
    table: object
    gains: object
    unc: object
    p: object
    g_q_min: object = 1e-12
    use_ndo: object = 1
    dt: object = 0.01
    x_m_rate_max: object = 0.5


def law(controller, call: LawCall):
    """Desired x_G of a depth law, and its diagnostics.

    Parameters
    ----------
    controller : str
        A registered law (:data:`.registry.LAWS`).
    call : LawCall
        The signals, reference and model it is evaluated on.

    Returns
    -------
    tuple
        ``(x_G_cmd, integrator_rates (2), diag dict with LAW_OUTPUTS)``.
    """
    x, xc, t, table, gains, unc, p, g_q_min, use_ndo = (call.x, call.xc, call.t, call.table, call.gains, call.unc,
                                                         call.p, call.g_q_min, call.use_ndo)
    spec = LAWS.get(controller)
    z = x[IX["z"]]
    z_d, z_d_dot, _, _ = reference_expressions(t, table)
    e = z - z_d                                                     # eq. 16
    f_q0, g_q0 = depth_plane_terms(x, p)
    f_q, g_q_raw = unc[0] * f_q0, unc[1] * g_q0                     # controller's model (eq. 12)
    g_q, guard = guard_g_q(g_q_raw, g_q_min)
    zero = ca.SX(0)
    diag = dict.fromkeys(LAW_OUTPUTS, zero)
    diag.update(z_d=z_d, z_d_dot=z_d_dot, e=e, f_q=f_q, g_q=g_q, guard=guard)

    inputs = LawInputs(x=x, xc=xc, t=t, e=e, z_d_dot=z_d_dot, f_q=f_q, g_q=g_q, gains=gains, use_ndo=use_ndo,
                       table=table, dt=call.dt, x_m_rate_max=call.x_m_rate_max, p=p)
    x_G, integrator_rates, terms = spec.build(inputs)
    diag.update(terms)
    return x_G, integrator_rates, diag


def _backstepping(inputs: LawInputs, measured_speed=False):
    """NDO + backstepping (eqs. 14, 16-26).

    ``measured_speed``: eq. 18b with the measured u (floored at U_FLOOR_FRAC U0) instead of U0, the
    ``backstepping-ndo-u`` study variant.
    """
    x, xc, t, e, z_d_dot, f_q, g_q, gains, use_ndo = (inputs.x, inputs.xc, inputs.t, inputs.e, inputs.z_d_dot,
                                                      inputs.f_q, inputs.g_q, inputs.gains, inputs.use_ndo)
    th, u, q = x[IX["theta"]], x[IX["u"]], x[IX["q"]]
    k1, k2, k3, L, U0 = (gains[i] for i in range(5))
    s = ca.vertcat(x, t)
    s_dot = ca.vertcat(assumed_state_derivative(x), 1)
    speed = ca.fmax(u, U_FLOOR_FRAC * U0) if measured_speed else U0
    theta_d = (k1 * e - z_d_dot) / speed                        # eq. 18b (U0; u for the variant)
    alpha = th - theta_d                                        # eq. 18a
    theta_d_dot = ca.jtimes(theta_d, s, s_dot)                  # by AD along the model
    q_d = -k2 * alpha + theta_d_dot + u * e                     # eq. 22b (theta_d_dot, seed-notes)
    q_d_dot = ca.jtimes(q_d, s, s_dot)
    beta = q - q_d                                              # eq. 22a
    d_hat = ndo_estimate(xc[XC_F_HAT], q, L)                    # eq. 14
    x_G = (-k3 * beta - f_q + q_d_dot - alpha - use_ndo * d_hat) / g_q   # eq. 26
    terms = dict(theta_d=theta_d, theta_d_dot=theta_d_dot, alpha=alpha, beta=beta, q_d=q_d, q_d_dot=q_d_dot,
                 d_hat=d_hat)
    return x_G, ca.vertcat(0, 0), terms


def _los_smc(inputs: LawInputs):
    """The paper's comparison (reconstruction, :mod:`.los_smc`)."""
    x, s = inputs.x, ca.vertcat(inputs.x, inputs.t)
    x_G, smc = los_smc.los_smc_x_G(x, inputs.e, s, ca.vertcat(assumed_state_derivative(x), 1), inputs.f_q,
                                   inputs.g_q, inputs.gains)
    return x_G, ca.vertcat(0, 0), smc


def _pitch_loop(inputs: LawInputs, theta_d, th_max, Kp, Ki, Kd, depth_int_rate):
    """The baselines' pitch loop: theta_d clipped to +-th_max, then a PID on x_G."""
    th, q = inputs.x[IX["theta"]], inputs.x[IX["q"]]
    integrator = inputs.xc[XC_INTEGRATORS]
    theta_d = ca.fmin(ca.fmax(theta_d, -th_max), th_max)
    alpha = th - theta_d
    x_G = Kp * alpha + Ki * integrator[1] + Kd * q                  # pitch loop -> x_G (nose down for x_G > 0)
    return x_G, ca.vertcat(depth_int_rate, alpha), dict(theta_d=theta_d, alpha=alpha)


def _los_pid(inputs: LawInputs):
    """LOS + PID baseline (reconstruction, see README): line-of-sight pitch, PID pitch loop."""
    Kp, Ki, Kd, lookahead, th_max = (inputs.gains[i] for i in range(5))
    theta_d = ca.atan(inputs.e / lookahead)                         # vertical-plane line of sight
    return _pitch_loop(inputs, theta_d, th_max, Kp, Ki, Kd, ca.SX(0))


def _pid(inputs: LawInputs):
    """Cascaded PID baseline: depth loop -> desired pitch, PID pitch loop."""
    Kz, Kzi, Kzd, Kp, Ki, Kd, th_max = (inputs.gains[i] for i in range(7))
    e = inputs.e
    e_dot = kinematics(inputs.x)[IX["z"]] - inputs.z_d_dot
    theta_d = Kz * e + Kzi * inputs.xc[XC_INTEGRATORS][0] + Kzd * e_dot
    return _pitch_loop(inputs, theta_d, th_max, Kp, Ki, Kd, e)


def _rate_aware(inputs: LawInputs):
    """Builder of ``backstepping-ndo-rate`` (:func:`rate_aware_law`)."""
    sink_rate = previewed_sink_rate(inputs.t, inputs.table, inputs.gains[RATE_PREVIEW_SLOT])
    x_G, terms = rate_aware_law(inputs.x, inputs.xc, inputs.t, inputs.e, sink_rate, inputs.f_q, inputs.g_q,
                                inputs.gains)
    return x_G, ca.vertcat(0, 0), terms


def previewed_sink_rate(t, table, preview_s):
    """The reference's mean sink rate over the preview window: ``(z_d(t + T/2) - z_d(t - T/2)) / T``.

    The rate-aware law's feed-forward (:func:`rate_theta_d`).  On a smooth reference it is z_d_dot to
    O(T^2 z_d_dddot) (on the composite's cosine a relative 1 - sinc(omega T / 2) = 1.5e-3 at T = 12 s); a
    kink of z_d (a step of z_d_dot) becomes a ramp over [t_k - T/2, t_k + T/2], so the pitch starts to turn
    T/2 before the kink, as the optimal-control bound does (docs/guide/optimal-bound.md), instead of
    stepping at it.  The depth plan is known in advance on a mission: the table is an input of every
    generated step, so the law reads it ahead.
    """
    return (reference_depth(t + preview_s / 2, table) - reference_depth(t - preview_s / 2, table)) / preview_s


def rate_theta_d(e, z_d_dot, th, u, w, k1, theta_max, u_min):
    """Desired pitch of the rate-aware law: the reference's path angle plus a bounded feedback.

    With ``u_eff = max(u, u_min)``, the path angle ``theta_ff = asin(clip(-z_d_dot / u_eff, +-sin(0.9
    theta_max)))``, ``r = theta_ff / theta_max`` and the small-angle feedback ``a = (k1 e + w cos(theta)) /
    (u_eff cos(theta_ff))``::

        theta_d = theta_max tanh(atanh(r) + a / (theta_max (1 - r^2)))

    Parameters
    ----------
    e, z_d_dot : casadi.SX or float
        Depth error (eq. 16) and the sink rate to fly (the law passes the previewed one,
        :func:`previewed_sink_rate`).
    th, u, w : casadi.SX or float
        Measured pitch, surge and heave speeds.
    k1, theta_max, u_min : casadi.SX or float
        Gains.

    Notes
    -----
    From eq. 1 with phi = 0, ``z_dot = -u sin(theta) + w cos(theta)``; ``e_dot = -k1 e`` asks for
    ``u sin(theta_d) = k1 e - z_d_dot + w cos(theta)`` (eq. 18b's idea, with the heave term kept and the
    measured u instead of U0; max(u, u_min) keeps it finite at rest).  theta_ff flies the reference's sink
    rate exactly; a is the angle that makes ``e_dot = -k1 e`` about it (``sin(theta_ff + a) = sin(theta_ff) +
    a cos(theta_ff) + O(a^2)``).  The tanh, taken in the atanh coordinate of theta_ff, keeps theta_d inside
    +-theta_max, equals theta_ff at a = 0 and has slope 1 in a there: a large error never asks for a
    full-stroke counterweight step.

    Before issue 23 theta_d was ``theta_max tanh((k1 e - z_d_dot + w cos(theta)) / (u_eff theta_max))``: the
    feed-forward inside the tanh was compressed, and on the composite's cosine (a path angle of 0.25 rad)
    the pitch fell 19 mrad short, a lag of 5.5 cm (docs/rate_aware_law.md, section 5).  At z_d_dot = 0
    (theta_ff = r = 0) the expression is that one, operation by operation (CasADi folds the constants), so
    the Lyapunov analysis and the certified region of the constant-depth reference (section 4) hold as before.
    """
    u_eff = ca.fmax(u, u_min)
    # the path angle of the reference, kept strictly inside the pitch bound (atanh below)
    sin_ff_max = ca.sin(FF_FRACTION * theta_max)
    theta_ff = ca.asin(ca.fmin(ca.fmax(-z_d_dot / u_eff, -sin_ff_max), sin_ff_max))
    ratio = theta_ff / theta_max
    # written so that at z_d_dot = 0 the graph is issue 10's operation by operation (a test checks the region's)
    return theta_max * ca.tanh(ca.atanh(ratio) + (k1 * e + w * ca.cos(th))
                               / (u_eff * ca.cos(theta_ff) * theta_max * (1 - ratio ** 2)))


def rate_aware_law(x, xc, t, e, z_d_dot, f_q, g_q, gains):
    """Desired x_G of ``backstepping-ndo-rate`` (eq. 26 with the NDO, bounded theta_d, Euler-consistent q_d).

    Parameters
    ----------
    x, xc, t : casadi.SX
        Measured state, controller state and time (as for :func:`law`).
    e, z_d_dot : casadi.SX
        Depth error (eq. 16) and the sink rate the feed-forward flies (the law passes the previewed mean,
        :func:`previewed_sink_rate`; a function of t, so theta_d_dot carries its rate).
    f_q, g_q : casadi.SX
        The controller's depth-plane model (eq. 12), g_q already guarded.
    gains : casadi.SX
        ``k1, k2, k3, L, theta_max, u_min, T_preview`` (:data:`auvdepth.control.gains.GAIN_NAMES` of
        ``RATE_LAW``; T_preview is used by the caller).

    Returns
    -------
    tuple
        ``(x_G, diag)`` with theta_d, theta_d_dot, alpha, beta, q_d, q_d_dot, d_hat.

    Notes
    -----
    q_d = (-k2 alpha + theta_d_dot + r sin(phi)) / cos(phi): eq. 22b without the
    u e cross term (which asks for a full-stroke step when e is large), written
    so that theta_dot = q cos(phi) - r sin(phi) (eq. 1) gives alpha_dot = -k2 alpha
    + beta cos(phi) exactly in the slow turn the vehicle flies without a heading
    loop (issue 23: the old q_d = -k2 alpha + theta_d_dot left a pitch offset
    -r sin(phi)/k2, 5.5 mm on the 20 m dive).  theta_d_dot and q_d_dot by AD
    along the model (:func:`assumed_state_derivative`), as for the paper's law.
    L = 0 gives d_hat = 0 (no NDO).
    """
    k1, k2, k3, L, theta_max, u_min = (gains[i] for i in range(6))
    th, u, w, q = x[IX["theta"]], x[IX["u"]], x[IX["w"]], x[IX["q"]]
    s = ca.vertcat(x, t)
    s_dot = ca.vertcat(assumed_state_derivative(x), 1)
    theta_d = rate_theta_d(e, z_d_dot, th, u, w, k1, theta_max, u_min)
    alpha = th - theta_d                                            # eq. 18a
    theta_d_dot = ca.jtimes(theta_d, s, s_dot)
    phi, r = x[IX["phi"]], x[IX["r"]]
    q_d = (-k2 * alpha + theta_d_dot + r * ca.sin(phi)) / ca.cos(phi)     # eq. 22b without u e, Euler-consistent
    q_d_dot = ca.jtimes(q_d, s, s_dot)
    beta = q - q_d                                                  # eq. 22a
    d_hat = ndo_estimate(xc[XC_F_HAT], q, L)                               # eq. 14
    x_G = (-k3 * beta - f_q + q_d_dot - alpha - d_hat) / g_q        # eq. 26
    return x_G, dict(theta_d=theta_d, theta_d_dot=theta_d_dot, alpha=alpha, beta=beta, q_d=q_d,
                     q_d_dot=q_d_dot, d_hat=d_hat)


#: The NDO gain (eq. 14) of every law that carries the observer.
_L = Gain("L", 5.0, "1/s")
#: The paper's gains (Section 4); U0 is the vehicle file's operating speed in a run.
_BACKSTEPPING = (Gain("k1", 3.0, "1/s"), Gain("k2", 7.5, "1/s"), Gain("k3", 0.15, "1/s"), _L,
                 Gain("U0", 1.28, "m/s", vehicle_default="U0"))
_PAPER_LAW = frozenset({"embed", "eq34", "paper-figures"})
# Plot styles: the paper draws the proposed law blue, its comparison red.  The proposed law is drawn first,
# wide and translucent, so the thinner lines of the others stay visible on top of it where they coincide
# (its "without NDO" variant is dashed on top).
LAWS.register(Law("backstepping-ndo", "backstepping + NDO (proposed)", "backstepping", _BACKSTEPPING, _backstepping,
                  carries_ndo=True, uses_ndo=True, ndo_from_measurement=True, supports=_PAPER_LAW,
                  style=dict(color="tab:blue", lw=2.6, alpha=0.55, zorder=2)))
# The paper's "without NDO" case: the observer still runs (its state is recorded), d_hat is not fed back.
LAWS.register(Law("backstepping", "backstepping without NDO", "backstepping", _BACKSTEPPING, _backstepping,
                  carries_ndo=True, ndo_from_measurement=True, supports=_PAPER_LAW,
                  style=dict(color="tab:red", lw=1.2, ls="--", zorder=5)))
# Baselines: the tuning recorded by `auvdepth tune` (grid search on the constant 20 m case,
# auvdepth.scripts.studies.design.tuning and the README); los-smc as in auvdepth.control.los_smc.
LAWS.register(Law("los-smc", los_smc.LABEL, "los-smc",
                  (Gain("lambda", 0.5, "1/s"), Gain("K", 1.0, "rad/s^2"), Gain("Phi", 1.0, "rad/s"),
                   Gain("lookahead", 2.0, "m"), Gain("theta_max", 1.2, "rad")), _los_smc,
                  supports=frozenset({"paper-figures"}), style=dict(color="tab:orange", lw=1.2, zorder=4)))
LAWS.register(Law("los-pid", "LOS + PID (baseline, this project's reconstruction)", "los-pid",
                  (Gain("Kp", 0.48, "m/rad"), Gain("Ki", 0.16, "m/(rad s)", zero_ok=True),
                   Gain("Kd", 0.1, "m s/rad", zero_ok=True), Gain("lookahead", 2.0, "m"), Gain("theta_max", 1.2, "rad")),
                  _los_pid, supports=frozenset({"paper-figures"}), style=dict(color="tab:green", lw=1.1, zorder=4)))
LAWS.register(Law("pid", "cascaded PID (baseline)", "pid",
                  (Gain("Kz", 0.5, "rad/m"), Gain("Kzi", 0.0, "rad/(m s)", zero_ok=True),
                   Gain("Kzd", 0.5, "rad s/m", zero_ok=True), Gain("Kp", 0.12, "m/rad"),
                   Gain("Ki", 0.04, "m/(rad s)", zero_ok=True), Gain("Kd", 0.05, "m s/rad", zero_ok=True),
                   Gain("theta_max", 1.1, "rad")),
                  _pid, supports=frozenset({"paper-figures"}), style=dict(color="tab:purple", lw=1.1, ls="-.", zorder=4)))
# Study variants (not in the paper's figures); their names are their labels, as before.
LAWS.register(Law("backstepping-ndo-u", "backstepping-ndo-u", "backstepping", _BACKSTEPPING,
                  functools.partial(_backstepping, measured_speed=True), carries_ndo=True, uses_ndo=True,
                  ndo_from_measurement=True, supports=frozenset({"eq34"}),
                  style=dict(color="tab:gray", lw=1.1, ls=":", zorder=4)))
# Designed for real shifters of 2-5 cm/s: `auvdepth design-gains --rate 0.02,0.05` (seed 1, commit a7d2d01; the
# search starts from the prototype set of issue 10, gain_design.PROTOTYPE_GAINS). L and u_min are not designed.
# The Monte Carlo subset of the cost changed with issue 15's per-run streams; rerun now, the local search
# ends at a set of higher cost than these (docs/rate_aware_law.md, section 3).  L = 0 switches the NDO off.
# T_preview (issue 23) is not designed either: chosen by measurement over 0.01-0.5 m/s (docs/rate_aware_law.md).
_RATE_GAINS = (Gain("k1", 0.4299, "1/s"), Gain("k2", 0.1154, "1/s"), Gain("k3", 2.961, "1/s"),
               Gain("L", 5.0, "1/s", zero_ok=True), Gain("theta_max", 0.5707, "rad"), Gain("u_min", 0.5, "m/s"),
               Gain("T_preview", 12.0, "s"))
#: Slot of the rate-aware law's preview window in its gain vector.
RATE_PREVIEW_SLOT = [g.name for g in _RATE_GAINS].index("T_preview")
#: The rate-aware law's gains in a run with a state estimator (every environment but calm, unless
#: ``--estimator none``): designed on AUV2000 with the `realistic` sensors, the timing and the estimator in
#: the loop by ``python -m auvdepth.scripts.studies.robustness.estimator_gains --candidates 60`` (issue 20,
#: the first of its finalists: every requirement of issue 20 at 0.05 m/s met on seeds 1-20 and by the
#: 1000-run Monte Carlo, and the 0.02 m/s seed rows; docs/guide/estimator.md, "Gains designed with the
#: estimator in the loop").  u_min and T_preview keep their defaults; `--gains` overrides any of them.
RATE_ESTIMATED_GAINS = {"k1": 0.1731, "k2": 0.1117, "k3": 1.4465, "L": 3.3676, "theta_max": 0.7179}
#: The fastest shifter, m/s, that flies :data:`RATE_SLOW_SHIFTER_GAINS` under an estimator; the set above flies
#: from 0.03 m/s up (at 0.05 m/s unchanged).  Measured with ``slow_gains.evaluate`` at each speed (seeds 1-20
#: and ``montecarlo -n 1000 --environment realistic``, docs/guide/estimator.md): at 0.025 m/s the slow set
#: leaves 8 plants over 0.15 m RMS against the fast set's 32; at 0.03 m/s 4 against 7, where the fast set's
#: p95 is lower (0.087 against 0.109 m).
SLOW_SHIFTER_MAX_M_S = 0.025
#: The rate law's gains under an estimator on a slow shifter (a schedule on the shifter speed): designed at
#: 0.02 m/s with the requirement's 1000-run Monte Carlo in the ranking by ``python -m
#: auvdepth.scripts.studies.robustness.slow_gains`` (its first-ranked set when chosen; second since issue 24's
#: ulps, by 0.3 points of margin: docs/guide/estimator.md, "A slow shifter's gains").  A faster NDO
#: (L 3.37 -> 4.2) holds the plants a 2 cm/s shifter lost with the set above; smaller k1, k2, k3 give back the
#: shifter time at its limit that the gyro noise through L costs.
RATE_SLOW_SHIFTER_GAINS = {"k1": 0.1, "k2": 0.08, "k3": 1.1, "L": 4.2, "theta_max": 0.7179}
LAWS.register(Law(RATE_LAW, RATE_LAW, RATE_LAW, _RATE_GAINS, _rate_aware, carries_ndo=True, uses_ndo=True,
                  supports=frozenset({"embed", "rate-lyapunov"}), estimated_defaults=RATE_ESTIMATED_GAINS,
                  slow_shifter_defaults=RATE_SLOW_SHIFTER_GAINS, slow_shifter_max_m_s=SLOW_SHIFTER_MAX_M_S,
                  ndo_from_measurement=True,     # issue 20: else the exported C (init from what it reads) differs
                  # its own colour: los-smc is orange (issue 26: one colour per law in every figure)
                  style=dict(color="tab:cyan", lw=1.6, zorder=5)))


def _nmpc(inputs: LawInputs):
    """Builder of ``nmpc`` (:mod:`.nmpc`): the plan's first rate, the NDO's d_hat as its disturbance."""
    x, xc, p = inputs.x, inputs.xc, inputs.p
    L, *weights = (inputs.gains[i] for i in range(8))      # weights: rho .. third_pass (nmpc_plan)
    x_m_prev = xc[XC_X_M]
    d_hat = ndo_estimate(xc[XC_F_HAT], x[IX["q"]], L)                       # eq. 14
    # d_hat is the disturbance of eq. 12; the prediction model already holds what eq. 12 leaves out.
    x_G_prev = mechanisms.centre_of_gravity(p, x_m_prev)[0]                # x_G of x_m, eq. 7
    # What the prediction model's q_dot holds beyond eq. 12's f_q + g_q x_G at the present state.
    # The current (nmpc_current): its observer state is in the integrator slots, used only with the NDO.
    c_hat, xi_dot = nmpc_current.current_observer(x, xc[XC_INTEGRATORS], x_m_prev, p)
    # The first period (t = 0) sets xi to what makes c_hat 0 whatever the start's velocity, and uses no current.
    first = inputs.t < 0.5 * inputs.dt
    xi_dot = ca.if_else(first, -c_hat / inputs.dt, xi_dot)
    c_hat = ca.if_else(first, 0, inputs.use_ndo) * nmpc_current.heading_frame(c_hat, x[IX["psi"]])  # prediction's frame
    model_rest = nmpc.model_q_dot(x, x_m_prev, p, (c_hat[0], c_hat[1])) - inputs.f_q - inputs.g_q * x_G_prev
    x_G, _ = nmpc.nmpc_x_G(x, x_m_prev, inputs.t, inputs.table, inputs.use_ndo * (d_hat - model_rest),
                           inputs.x_m_rate_max, inputs.dt, tuple(weights), p, c_hat=(c_hat[0], c_hat[1]))
    return x_G, xi_dot, dict(d_hat=d_hat)


# Causal NMPC with reference preview (issue 23, :mod:`.nmpc`): rho weights the shifter rate (s^2: m^2 of
# depth error per (m/s)^2), w_slope the change of the predicted error between nodes, w_terminal the
# horizon's last node; hold_turn, along_rollout and third_pass switch (0 off, else on) the prediction's held
# turn, the later passes' linearisation along the rollout, and the third Gauss-Newton pass.  The defaults
# (rho 10, w_slope 5, all three on) were chosen on the nominal composite at 0.01-0.5 m/s (3.9-4.0 mm at all
# five; docs/guide/nmpc.md lists the neighbours that limit-cycle).  They are the one setting, with or
# without a state estimator (issue 23): once the prediction's RK4 step was stable at fast pitch rates, the
# set that had broached in a current flies it and `realistic` (docs/guide/nmpc.md, "One setting").
# Horizon, intervals and iterations are the module's constants (they fix the generated code's size and time).
NMPC_LAW = "nmpc"
LAWS.register(Law(NMPC_LAW, "NMPC with reference preview", "nmpc",
                  (_L, Gain("rho", 10.0, "s^2", zero_ok=True), Gain("w_terminal", 5.0, "-", zero_ok=True),
                   Gain("rho_change", 0.0, "s^2", zero_ok=True), Gain("w_slope", 5.0, "-", zero_ok=True),
                   Gain("hold_turn", 1.0, "-", zero_ok=True), Gain("along_rollout", 1.0, "-", zero_ok=True),
                   Gain("third_pass", 1.0, "-", zero_ok=True)),
                  _nmpc, carries_ndo=True, uses_ndo=True, ndo_from_measurement=True,
                  lane_math="exact",            # its solver amplifies libmvec's ulps (docs/simd.md)
                  integrators_anti_windup=False,   # its integrator slots hold the current observer's xi
                  style=dict(color="darkgoldenrod", lw=1.4, zorder=5)))
