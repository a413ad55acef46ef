"""Causal nonlinear MPC of the depth (issue 23's ``nmpc`` law): reference preview, shifter rate and travel.

One SX graph, no solver call, a fixed amount of work per control period (so a deterministic worst case):

1. **Prediction model**: the project's 6-DOF equations (:func:`auvdepth.model.dynamics.state_derivative`)
   with the measured turn held (:data:`TURN`, :func:`full_state`; or the vertical plane, phi = v = p = r
   = 0, with the switch ``hold_turn`` off), state :data:`PREDICTION_STATES` = (z, theta, u, w, q, x_m) with
   ``x_m_dot = v_m``; x, y, psi absent (no other rate depends on them).  RK4,
   one step per interval of :data:`INTERVAL_S` (without the nearly undamped roll mode at 4.9 rad/s an
   RK4 step of 0.5 s is stable: the pitch/heave modes are below 1 rad/s).
2. **Disturbance**: the NDO's d_hat (eq. 14) is the disturbance of the depth-plane model (eq. 12); the
   prediction model already contains what eq. 12 leaves out at the current state, so only the rest,
   ``d_hat - (q_dot_model - f_q - g_q x_G)``, is added to q_dot, held constant over the horizon.
   Nothing of the plant's future enters.
3. **Reference preview**: z_d at the horizon's nodes, from the run's reference table at ``t + k DT``
   (:func:`auvdepth.control.reference.reference_function`).
4. **Gauss-Newton passes**: :data:`GN_PASSES` passes, each a nonlinear rollout from the measured state
   under the current plan, and the condensed QP in the normalised rate sequence ``nu = v_m / R``:
   the depth's sensitivity to the plan is the interval map linearised at the present state by AD (its
   Markov parameters) in the first pass, and along the rollout of the plan before in the later ones
   (:func:`trajectory_sensitivity`; switch ``along_rollout``; the third pass's step is switch
   ``third_pass``), the speed limit ``|nu_k| <= 1`` is an exact box, solved by
   :data:`QP_ITERATIONS` primal-dual active-set steps (one unrolled Cholesky factorisation each), and
   the travel (the shifter's limits and a trust region of :data:`TRUST_TRAVEL_M` around the present
   position) is a penalty on the nodes beyond it.  The first pass starts from the plan that holds the
   shifter.
5. **Command**: the plan's first rate over this control period, ``x_m = x_m_prev + dt R nu_0``,
   returned as x_G (eq. 7); the closed loop's rate and travel limits then act on a command that
   already respects them.

Cost (per node k = 1..N): ``(z_k - z_ref,k)^2 + rho v_{k-1}^2 + rho_change (v_{k-1} - v_{k-2})^2``, plus ``w_terminal`` times the last
node's error (holds the unstable pitch/heave mode at the horizon's end), plus ``w_slope`` times the change of
the error between nodes; ``z_ref`` is the previewed
reference limited to a glide path from the present depth (:func:`reachable_reference`).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..model import mechanisms
from ..model.dynamics import IX, state_derivative
from ..model.integrators import rk4
from . import nmpc_current
from .reference import reference_function

#: The prediction model's state.
PREDICTION_STATES = ("z", "theta", "u", "w", "q", "x_m")
#: Its index by name.
IP = {n: i for i, n in enumerate(PREDICTION_STATES)}
N_P = len(PREDICTION_STATES)
#: The measured turn the prediction holds over the horizon: roll, sway speed and the earth-frame turn
#: rate psi_dot (the composite is flown as the paper flew it, rudder at zero, in a circle of r ~ -0.09
#: rad/s; in the vertical plane that turn's r sin(phi), v and p terms were a 1 cm offset on the ramp).
TURN = ("phi", "v", "psi_dot")
N_TURN = len(TURN)
#: Intervals of the horizon (N) and their length (DT): 10 s, longer than the optimum's 5-6.5 s anticipation.
HORIZON_STEPS = 20
INTERVAL_S = 0.5
#: RK4 steps per interval of the prediction.  Pitch damping is quadratic (M_qq |q| q): its eigenvalue is
#: -2 |M_qq| |q| / (I_yy - M_qdot), about -45 |q| 1/s on AUV2000, and one RK4 step of 0.5 s diverges beyond
#: |q| = 2.785 / (0.5 * 45) = 0.12 rad/s, a pitch rate a fast shifter reaches (0.13-0.27 rad/s on the
#: composite at 0.5 m/s, where the rollouts went to NaN and the plan to the aft stop).  Four steps of
#: 0.125 s hold to 0.5 rad/s.
PREDICTION_SUBSTEPS = 4
#: Gauss-Newton passes (rollout, sensitivity, QP) per control period.
GN_PASSES = 3
#: Active-set steps per QP.
QP_ITERATIONS = 4
#: The reference the plan tracks stays within REACH_M + k DT U_GLIDE of the present depth (m, m/s):
#: about a 15 deg glide at 1.3 m/s (:func:`reachable_reference`).
REACH_M, U_GLIDE = 0.5, 0.33
#: The plan moves the shifter at most this far from where it is (m): the trust region of the Gauss-Newton
#: passes, whose first linearisation (the shifter held) is poor far from it (the optimum of the composite
#: stays within +-6 cm of travel, issue 23).
TRUST_TRAVEL_M = 0.08
#: Weight of the travel beyond the trust region (m^2 of depth error per m^2 of travel).
TRAVEL_WEIGHT = 100.0


def prediction_rates(p) -> ca.Function:
    """The prediction model's right-hand side: ``(s, v_m, delta_q, x_m_low, x_m_high, turn) -> s_dot``.

    Parameters
    ----------
    p : mapping
        The controller's (nominal) vehicle parameters; the propeller at n0.

    Returns
    -------
    casadi.Function
        ``s`` (:data:`PREDICTION_STATES`), ``v_m`` (m/s), ``delta_q`` (rad/s^2, added to q_dot), the travel
        the counterweight acts within (a plan beyond it moves the counterweight no further, as the
        shifter's end stops do), the held turn (:data:`TURN`) and the current (along and across the
        heading, m/s; :mod:`.nmpc_current`): the state's u, w are over ground, the hydrodynamics water-relative.
    """
    s, v_m, delta_q = ca.SX.sym("s", N_P), ca.SX.sym("v_m"), ca.SX.sym("delta_q")
    low, high, turn = ca.SX.sym("x_m_low"), ca.SX.sym("x_m_high"), ca.SX.sym("turn", N_TURN)
    c_hat = ca.SX.sym("current", 2)
    x_m = ca.fmin(ca.fmax(s[IP["x_m"]], low), high)
    x = full_state(s, turn)
    current = nmpc_current.water_motion(x, c_hat)                  # hydrodynamics at nu_r = nu - J1^T V_c
    xdot = state_derivative(x, ca.vertcat(x_m, p["n0"], 0), p, current=current)
    s_dot = ca.vertcat(*[xdot[IX[n]] for n in PREDICTION_STATES[:-1]], v_m) + delta_q * _unit(IP["q"])
    return ca.Function("nmpc_rates", [s, v_m, delta_q, low, high, turn, c_hat], [s_dot],
                       ["s", "v_m", "delta_q", "x_m_low", "x_m_high", "turn", "current"], ["s_dot"])


def prediction_step(p) -> ca.Function:
    """One interval of the prediction model: ``(s, v_m, delta_q, x_m_low, x_m_high, turn) -> s_next`` (RK4 over DT).

    The inputs are those of :func:`prediction_rates`, ``v_m`` constant over the interval.
    """
    f = prediction_rates(p)
    s, v_m, delta_q = ca.SX.sym("s", N_P), ca.SX.sym("v_m"), ca.SX.sym("delta_q")
    low, high, turn = ca.SX.sym("x_m_low"), ca.SX.sym("x_m_high"), ca.SX.sym("turn", N_TURN)
    c_hat = ca.SX.sym("current", 2)
    s_next = rk4(lambda s_: f(s_, v_m, delta_q, low, high, turn, c_hat), s, INTERVAL_S, PREDICTION_SUBSTEPS)
    return ca.Function("nmpc_interval", [s, v_m, delta_q, low, high, turn, c_hat], [s_next],
                       ["s", "v_m", "delta_q", "x_m_low", "x_m_high", "turn", "current"], ["s_next"])


def _unit(i):
    e = ca.DM.zeros(N_P)
    e[i] = 1
    return e


def full_state(s, turn):
    """The 6-DOF state (12) of a prediction state in a steady turn; x, y, psi 0 (no rate depends on them).

    The turn (phi, v, psi_dot) is held: phi_dot = 0, so the body rates are those of a turn at psi_dot
    about the vertical (eq. 1's Euler-angle kinematics solved for p, r given q):
    ``p = -psi_dot sin(theta)``, ``theta_dot = (q - psi_dot cos(theta) sin(phi)) / cos(phi)``,
    ``r = psi_dot cos(theta) cos(phi) - theta_dot sin(phi)``.  With ``turn = 0`` this is the vertical plane.
    """
    phi, v, psi_dot = (turn[i] for i in range(N_TURN))
    theta, q = s[IP["theta"]], s[IP["q"]]
    theta_dot = (q - psi_dot * ca.cos(theta) * ca.sin(phi)) / ca.cos(phi)
    x = ca.SX.zeros(12)
    for n in PREDICTION_STATES[:-1]:
        x[IX[n]] = s[IP[n]]
    x[IX["phi"]], x[IX["v"]] = phi, v
    x[IX["p"]] = -psi_dot * ca.sin(theta)
    x[IX["r"]] = psi_dot * ca.cos(theta) * ca.cos(phi) - theta_dot * ca.sin(phi)
    return x


def measured_turn(x):
    """The turn the prediction holds (:data:`TURN`) from the measured 6-DOF state (psi_dot of eq. 1)."""
    phi, theta = x[IX["phi"]], x[IX["theta"]]
    psi_dot = (x[IX["q"]] * ca.sin(phi) + x[IX["r"]] * ca.cos(phi)) / ca.cos(theta)
    return ca.vertcat(phi, x[IX["v"]], psi_dot)


def model_q_dot(x, x_m, p, c_hat=(0, 0)):
    """q_dot of the prediction model at the measured state (its turn held, in the current ``c_hat``)."""
    s = ca.vertcat(*[x[IX[n]] for n in PREDICTION_STATES[:-1]], x_m)
    return prediction_rates(p)(s, 0, 0, x_m, x_m, measured_turn(x), ca.vertcat(*c_hat))[IP["q"]]


def _rollout(step, s0, v_m, delta_q, travel, held):
    """Predicted depths z_1..z_N of the plan ``v_m`` (N, m/s) from ``s0`` (the nonlinear model)."""
    return ca.vertcat(*[s[IP["z"]] for s in _rollout_states(step, s0, v_m, delta_q, travel, held)[1:]])


def _rollout_states(step, s0, v_m, delta_q, travel, held):
    """The prediction states s_0..s_N of the plan ``v_m`` from ``s0``."""
    states = [s0]
    for k in range(HORIZON_STEPS):
        states.append(step(states[-1], v_m[k], delta_q, *travel, *held))
    return states


def markov_sensitivity(step, s0, delta_q, rate, travel, held):
    """dz_k/dnu_j (N x N, lower-triangular Toeplitz): the interval map linearised at the present state by AD.

    ``nu = v_m / R``.  One Jacobian (A, B of one interval) instead of one per interval along the rollout:
    the rollout itself stays nonlinear, the linearisation only sets the direction of each pass, and the
    generated code is about 20 times smaller.
    """
    s, v, d = ca.SX.sym("s", N_P), ca.SX.sym("v"), ca.SX.sym("d")
    low, high, w, c = ca.SX.sym("low"), ca.SX.sym("high"), ca.SX.sym("turn", N_TURN), ca.SX.sym("current", 2)
    jac = ca.Function("nmpc_jac", [s, v, d, low, high, w, c],
                      [ca.jacobian(step(s, v, d, low, high, w, c), ca.vertcat(s, v))])
    J = jac(s0, 0, delta_q, *travel, *held)
    A, col = J[:, :N_P], J[:, N_P] * rate
    h = []
    for _ in range(HORIZON_STEPS):
        h.append(col[IP["z"]])                          # h_i = e_z' A^i B R
        col = ca.mtimes(A, col)
    return ca.vertcat(*[ca.horzcat(*[h[k - j] if k >= j else ca.SX(0) for j in range(HORIZON_STEPS)])
                        for k in range(HORIZON_STEPS)])


def trajectory_sensitivity(rates, states, delta_q, rate, travel, held):
    """dz_k/dnu_j (N x N, lower-triangular) along a rollout: each interval's map linearised at its midpoint.

    Interval k maps ``s_k`` to ``s_k+1``; with ``J_k`` the rates' Jacobian at the interval's midpoint state,
    its transition ``A_k`` and input column ``R b_k`` are the third-order series of :func:`interval_transition`
    (per RK4 step of the rollout, composed over the interval).  Then ``dz_k+1/dnu_j = e_z' A_k ... A_j+1 b_j``.
    Unlike :func:`markov_sensitivity` (one linearisation at the present state) it follows the state where
    the plan takes it: across a kink the pitch changes by 0.3-0.6 rad within the horizon, and there the
    present-state sensitivity gave plans that move the shifter the wrong way first (issue 23, h23m).
    """
    s, d = ca.SX.sym("s", N_P), ca.SX.sym("d")
    low, high, w, c = ca.SX.sym("low"), ca.SX.sym("high"), ca.SX.sym("turn", N_TURN), ca.SX.sym("current", 2)
    jac = ca.Function("nmpc_rates_jac", [s, d, low, high, w, c], [ca.jacobian(rates(s, 0, d, low, high, w, c), s)])
    A, b = [], []
    for k in range(HORIZON_STEPS):
        A_k, b_k = interval_transition(jac((states[k] + states[k + 1]) / 2, delta_q, *travel, *held))
        A.append(A_k)
        b.append(rate * b_k)
    rows = []
    for k in range(HORIZON_STEPS):
        row, entries = _unit(IP["z"]).T, [ca.SX(0)] * HORIZON_STEPS
        for j in range(k, -1, -1):
            entries[j] = ca.mtimes(row, b[j])
            row = ca.mtimes(row, A[j])
        rows.append(ca.horzcat(*entries))
    return ca.vertcat(*rows)


def interval_transition(J):
    """``(A, b)`` of one interval of the linear model ``s_dot = J s + e_x_m v``: the third-order series of each
    of the :data:`PREDICTION_SUBSTEPS` steps, ``A_h = I + h J + h^2 J^2/2 + h^3 J^3/6`` and ``b_h = (h + h^2
    J/2 + h^3 J^2/6) e_x_m``, composed over the interval (one series over 0.5 s is unstable where the rollout's
    RK4 step is: :data:`PREDICTION_SUBSTEPS`)."""
    h, e_x_m = INTERVAL_S / PREDICTION_SUBSTEPS, _unit(IP["x_m"])
    J2 = ca.mtimes(J, J)
    A_h = ca.DM.eye(N_P) + h * J + h**2 / 2 * J2 + h**3 / 6 * ca.mtimes(J2, J)
    b_h = h * e_x_m + h**2 / 2 * ca.mtimes(J, e_x_m) + h**3 / 6 * ca.mtimes(J2, e_x_m)
    A, b = A_h, b_h
    for _ in range(PREDICTION_SUBSTEPS - 1):
        A, b = ca.mtimes(A_h, A), ca.mtimes(A_h, b) + b_h
    return A, b


def cholesky_solve(K, b):
    """``K^-1 b`` for a symmetric positive definite ``K`` (SX, n x n), by an unrolled Cholesky factorisation."""
    n = K.shape[0]
    Lf = [[ca.SX(0)] * n for _ in range(n)]
    for i in range(n):
        for j in range(i + 1):
            acc = K[i, j] - sum((Lf[i][m] * Lf[j][m] for m in range(j)), ca.SX(0))
            Lf[i][j] = ca.sqrt(acc) if i == j else acc / Lf[j][j]
    y = [None] * n
    for i in range(n):
        y[i] = (b[i] - sum((Lf[i][m] * y[m] for m in range(i)), ca.SX(0))) / Lf[i][i]
    x = [None] * n
    for i in reversed(range(n)):
        x[i] = (y[i] - sum((Lf[m][i] * x[m] for m in range(i + 1, n)), ca.SX(0))) / Lf[i][i]
    return ca.vertcat(*x)


def box_qp(P, q, lower, upper, nu0, iterations):
    """``min 1/2 nu' P nu + q' nu`` s.t. ``lower <= nu <= upper``: a fixed number of primal-dual active-set steps.

    The primal-dual active-set method (Hintermueller, Ito, Kunisch 2003): from the multipliers mu and the
    plan, predict the bounds that are active, solve the equality-constrained QP on the others (one
    Cholesky factorisation of the masked Hessian), set mu = -(P nu + q) on the active bounds.  Exact
    once the active set repeats; the result is clipped to the box whatever the iteration count, and a result
    that is not finite gives ``nu0`` back.

    Parameters
    ----------
    P, q : casadi.SX
        Hessian (N x N, positive definite) and gradient.
    lower, upper : casadi.SX
        The box (N).
    nu0 : casadi.SX
        Starting plan (N).
    iterations : int
        Active-set steps (:data:`QP_ITERATIONS` in the law).

    Returns
    -------
    casadi.SX
        The plan (N).
    """
    n = P.shape[0]
    c = ca.trace(P) / n                                 # the multipliers' scale against the plan's
    nu, mu = nu0, ca.SX.zeros(n)
    for _ in range(iterations):
        at_upper = mu + c * (nu - upper) > 0
        at_lower = mu + c * (nu - lower) < 0
        fixed = ca.fmax(at_upper, at_lower)
        free = 1 - fixed
        value = ca.if_else(at_upper, upper, ca.if_else(at_lower, lower, 0))
        K = ca.diag(free) @ P @ ca.diag(free) + ca.diag(fixed)
        rhs = fixed * value + free * (-q - ca.mtimes(P, fixed * value))
        nu = cholesky_solve(K, rhs)
        mu = fixed * -(ca.mtimes(P, nu) + q)
    # A plan that is not finite (a diverged rollout gives NaN, which the clipping would turn into a full-rate
    # plan to one stop) keeps the starting plan.
    return ca.if_else(_finite(nu), ca.fmin(ca.fmax(nu, lower), upper), nu0)


def _finite(v):
    """SX: 1 if every element of ``v`` is finite (|v_i| <= the largest double is false for NaN and inf)."""
    big = float(np.finfo(float).max)
    ok = ca.SX(1)
    for i in range(v.numel()):
        ok = ca.logic_and(ok, ca.fabs(v[i]) <= big)
    return ok


def _travel_terms(nu, x_m_prev, rate, x_m_low, x_m_high):
    """Hessian and gradient (at nu' = 0) of the travel penalty, linearised at the plan ``nu``.

    x_m at node k is ``x_m_prev + R DT sum_{j<=k} nu_j``; the nodes beyond [x_m_low, x_m_high] under
    ``nu`` are pulled back with weight :data:`TRAVEL_WEIGHT`.
    """
    n = HORIZON_STEPS
    Jt = rate * INTERVAL_S * ca.DM(np.tril(np.ones((n, n))))
    x_m = x_m_prev + ca.mtimes(Jt, nu)
    excess = x_m - ca.fmin(ca.fmax(x_m, x_m_low), x_m_high)
    MJ = ca.diag(ca.fabs(excess) > 0) @ Jt
    return (TRAVEL_WEIGHT * ca.mtimes(Jt.T, MJ),
            TRAVEL_WEIGHT * ca.mtimes(MJ.T, excess - ca.mtimes(Jt, nu)))


def nmpc_plan(x, x_m_prev, t, table, d_hat_rest, rate, weights, p, passes=None, iterations=None, c_hat=(0, 0)):
    """The plan of shifter rates (N, m/s) from the measured state.

    Parameters
    ----------
    x : casadi.SX
        Measured 6-DOF state (12).
    x_m_prev : casadi.SX
        Applied counterweight position, m.
    t, table : casadi.SX
        Time and reference table (the preview).
    d_hat_rest : casadi.SX
        The disturbance estimate the prediction model adds to q_dot, rad/s^2.
    rate : casadi.SX
        Shifter speed limit R, m/s.
    weights : tuple
        ``(rho, w_terminal, rho_change, w_slope, hold_turn, along_rollout, third_pass)``: rate weight
        (s^2), the terminal node's extra weight, the weight of the rate's changes within the plan (s^2), the
        weight of the predicted error's change between nodes, and three switches (0 off, else on): hold the
        measured turn (else the vertical plane), linearise the passes after the first along the rollout
        (else at the present state), and take the third pass's step.
    p : mapping
        The controller's vehicle parameters (travel limits, the model).
    passes, iterations : int, optional
        Gauss-Newton passes and active-set steps (default :data:`GN_PASSES`, :data:`QP_ITERATIONS`).
    c_hat : casadi.SX, optional
        The estimated current along and across the heading (m/s; :mod:`.nmpc_current`) the prediction holds.

    Returns
    -------
    tuple
        ``(v_m plan (N), predicted z at the nodes (N))``; the prediction is the last pass's rollout (before
        its QP).
    """
    rho, w_terminal, rho_change, w_slope, hold_turn, along_rollout, third_pass = weights
    step = prediction_step(p)
    s0 = ca.vertcat(*[x[IX[n]] for n in PREDICTION_STATES[:-1]], x_m_prev)
    z_ref = previewed_reference(x, t, table)
    travel = x_m_low, x_m_high = trusted_travel(x_m_prev, p)
    held = held_over_horizon(x, c_hat, hold_turn)
    S_present = markov_sensitivity(step, s0, d_hat_rest, rate, travel, held)
    S = S_present
    W, P_rate = cost_weights(rho, w_terminal, rho_change, w_slope, rate)
    ones = ca.DM.ones(HORIZON_STEPS)
    nu = ca.SX.zeros(HORIZON_STEPS)
    rates = prediction_rates(p)
    for k in range(GN_PASSES if passes is None else passes):
        states = _rollout_states(step, s0, rate * nu, d_hat_rest, travel, held)
        z_pred = ca.vertcat(*[s_[IP["z"]] for s_ in states[1:]])
        if k > 0:      # the first pass's plan sets the trajectory the later passes linearise along
            S = ca.if_else(along_rollout != 0, trajectory_sensitivity(rates, states, d_hat_rest, rate, travel, held),
                           S_present)
        P_depth = ca.mtimes(S.T, W @ S) + P_rate
        H_travel, g_travel = _travel_terms(nu, x_m_prev, rate, x_m_low, x_m_high)
        # e(nu') ~ e(nu) + S (nu' - nu): the gradient at nu' = 0 of the linearised cost.
        q = ca.mtimes(S.T, W @ (z_pred - z_ref - ca.mtimes(S, nu))) + g_travel
        nu_next = box_qp(P_depth + H_travel, q, -ones, ones, nu, QP_ITERATIONS if iterations is None else iterations)
        nu = ca.if_else(third_pass != 0, nu_next, nu) if k == 2 else nu_next       # pass 3 (k = 2) is optional
    return rate * nu, z_pred


def previewed_reference(x, t, table):
    """The reference at the horizon's nodes t + k INTERVAL_S (k = 1..N), limited to a glide path from the
    measured depth (:func:`reachable_reference`)."""
    z_d_of = reference_function()
    z_d = ca.vertcat(*[z_d_of(t + (k + 1) * INTERVAL_S, table)[0] for k in range(HORIZON_STEPS)])
    return reachable_reference(x[IX["z"]], z_d)


def held_over_horizon(x, c_hat, hold_turn):
    """What the prediction holds over the horizon, ``(turn, current)``: the measured turn (zeros in the vertical
    plane) and the estimated current, its cross part only with the turn: in the vertical plane the sway over
    ground is 0, so the vehicle's drift with the cross current is not modelled either."""
    turn = ca.if_else(hold_turn != 0, measured_turn(x), ca.DM.zeros(N_TURN))
    return turn, ca.vertcat(c_hat[0], ca.if_else(hold_turn != 0, c_hat[1], 0))


def trusted_travel(x_m_prev, p):
    """The counterweight positions a plan may reach, ``(x_m_low, x_m_high)``: within TRUST_TRAVEL_M of the
    applied one (the linearisation's trust region) and within the travel limits, never excluding x_m_prev."""
    x_m_low = ca.fmin(ca.fmax(p["x_m_min"], x_m_prev - TRUST_TRAVEL_M), x_m_prev)
    x_m_high = ca.fmax(ca.fmin(p["x_m_max"], x_m_prev + TRUST_TRAVEL_M), x_m_prev)
    return x_m_low, x_m_high


def cost_weights(rho, w_terminal, rho_change, w_slope, rate):
    """The plan's quadratic weights ``(W, P_rate)``: W on the predicted depth errors (the terminal node's extra
    weight, the slope between nodes), P_rate on the normalised rates nu (their size and their changes, times R^2)."""
    change = ca.DM(np.eye(HORIZON_STEPS)[1:] - np.eye(HORIZON_STEPS)[:-1])        # v_k - v_{k-1}, e_k - e_{k-1}
    W = ca.diag(ca.DM.ones(HORIZON_STEPS) + w_terminal * _last(HORIZON_STEPS)) + w_slope * change.T @ change
    P_rate = rate**2 * (rho * ca.DM.eye(HORIZON_STEPS) + rho_change * change.T @ change)
    return W, P_rate


def reachable_reference(z, z_d):
    """The previewed reference, limited to a glide path from the current depth.

    Within REACH_M + k DT U_GLIDE of the present depth z at node k: a large error (a start from the
    surface, a reference step) asks for a dive at a moderate glide angle, not for whatever pitch makes the
    quadratic cost smallest; a small error (the tracking this law is for) is untouched.
    """
    reach = REACH_M + U_GLIDE * INTERVAL_S * ca.DM(np.arange(1, HORIZON_STEPS + 1))
    return z + ca.fmin(ca.fmax(z_d - z, -reach), reach)


def _last(n):
    e = ca.DM.zeros(n)
    e[n - 1] = 1
    return e


def nmpc_x_G(x, x_m_prev, t, table, d_hat_rest, rate, dt, weights, p, c_hat=(0, 0)):
    """Desired x_G of the ``nmpc`` law: the plan's first rate over this control period (eq. 7).

    Returns
    -------
    tuple
        ``(x_G, v_m_0)``.
    """
    plan, _ = nmpc_plan(x, x_m_prev, t, table, d_hat_rest, rate, weights, p, c_hat=c_hat)
    x_m_cmd = x_m_prev + dt * plan[0]
    return mechanisms.centre_of_gravity(p, x_m_cmd)[0], plan[0]             # x_G of x_m, eq. 7
