"""The symbolic 6-DOF model of the hybrid AUV (eqs. 1-3, 7-8), in CasADi SX.

The model is written once, in residual form

    R(x, nu_dot, u) = LHS of eq. 2  -  RHS of eq. 3  = 0,

so that the mass matrix is ``M = dR/d nu_dot`` (by AD, exact because R is
affine in ``nu_dot``) and the accelerations are ``nu_dot = M^-1 (-R(x, 0, u))``
solved symbolically for every counterweight position (x_G is an input, not a
constant).  The depth-plane model of ``auvdepth.control.depth_plane`` takes the
pitch row of the same residual.

State ``x`` (12): x, y, z (earth frame, z down), phi, theta, psi, u, v, w, p, q, r
(body frame).  Input ``u`` (3): counterweight position x_m (m), propeller
speed n (rev/s), rudder angle delta_r (rad); a 2-vector ``u`` is the paper's
model, rudder at zero (exactly: the rudder terms are then not in the graph).
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from . import mechanisms, waves
from .schema import PARAM_NAMES
from .water import body_current, body_to_earth, body_water, euler_rotations, froude_krylov

STATE_NAMES = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
STATE_UNITS = ("m", "m", "m", "rad", "rad", "rad", "m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s")
INPUT_NAMES = ("x_m", "n", "delta_r")
#: Disturbances the plant accepts beyond the paper's model: an unmodelled
#: constant pitch moment (N m) and a buoyancy offset B - W (N).
DISTURBANCE_NAMES = ("pitch_torque", "buoyancy_offset")
IX = {n: i for i, n in enumerate(STATE_NAMES)}


def symbolic_parameters():
    """Return ``(p_sym, p_dict)``: an SX vector of all parameters and a name -> element dict.

    Returns
    -------
    tuple
        ``p_sym`` (SX, len(PARAM_NAMES)) and the dict used by the model builders.
    """
    p_sym = ca.SX.sym("p", len(PARAM_NAMES))
    return p_sym, {n: p_sym[i] for i, n in enumerate(PARAM_NAMES)}


def kinematics(x):
    """Eq. 1: earth-frame rates of position and Euler angles from body velocities.

    Parameters
    ----------
    x : casadi.SX
        State (12).

    Returns
    -------
    casadi.SX
        ``[x_dot, y_dot, z_dot, phi_dot, theta_dot, psi_dot]`` = ``[J1 nu1; J2 nu2]``.
    """
    nu1, nu2 = x[6:9], x[9:12]
    J1, J2 = euler_rotations(x)
    return ca.vertcat(ca.mtimes(J1, nu1), ca.mtimes(J2, nu2))


def counterweight_inertias(p, x_m):
    """Pitch and yaw inertias about the origin with the counterweight at ``x_m``.

    Parameters
    ----------
    p : mapping
        Parameters by flat name (floats or SX).
    x_m : float or casadi.SX
        Counterweight position, m.

    Returns
    -------
    tuple
        ``(I_yy, I_zz)``: the file's values when ``counterweight_inertia`` is 0 (the paper's model: I_yy
        constant), else ``I_yy + m_m x_m**2`` and ``I_zz + m_m x_m**2`` (parallel axis, the counterweight
        as a point mass on the x axis; the file's I_yy, I_zz are those at x_m = 0).

    Notes
    -----
    The rate term dI_yy/dt q = 2 m_m x_m x_m_dot q, and the shifter's reaction, are left out, as the paper
    leaves out every x_m_dot term.  A numeric 0 switch returns the file's values untouched, so the default
    vehicle's expressions (and results) are exactly those without the option.
    """
    on = p["counterweight_inertia"]
    if not isinstance(on, ca.SX) and on == 0:
        return p["I_yy"], p["I_zz"]
    extra = on * p["m_m"] * x_m**2
    return p["I_yy"] + extra, p["I_zz"] + extra


def rudder_angle(u):
    """The rudder angle of an input vector: ``u[2]``, or exactly 0 for the paper's 2-vector ``(x_m, n)``."""
    size = u.numel() if hasattr(u, "numel") else len(u)
    return u[2] if size > 2 else 0


def rudder_force_moment(p, u_r, delta_r):
    """The rudder's side force and yaw moment (eqs. 3b, 3f: Y_rud, N_rud), Prestero's fin lift.

    Parameters
    ----------
    p : mapping
        Parameters (``Y_uudr``, ``N_uudr``).
    u_r : casadi.SX
        Surge speed relative to the water, m/s.
    delta_r : casadi.SX or 0
        Rudder angle, rad (positive: tail force to starboard, bow to port).

    Returns
    -------
    tuple
        ``(Y_rud, N_rud) = (Y_uudr u_r^2 delta_r, N_uudr u_r^2 delta_r)``; a numeric 0 angle gives
        numeric zeros, so the paper's expressions (rudder at zero) are left untouched.
    """
    if not isinstance(delta_r, ca.SX) and delta_r == 0:
        return 0, 0
    lift = u_r * u_r * delta_r
    return p["Y_uudr"] * lift, p["N_uudr"] * lift


def dynamics_residual(x, nu_dot, u, p, dist=(0.0, 0.0), current=None):
    """Residual of the dynamics, eq. 2 (LHS) minus eq. 3 (RHS), all six rows.

    Parameters
    ----------
    x, nu_dot, u : casadi.SX
        State (12); body accelerations ``[u_dot, v_dot, w_dot, p_dot, q_dot, r_dot]``; input
        ``[x_m, n, delta_r]`` (or ``[x_m, n]``: rudder at zero, the paper's model).
    p, dist : mapping, sequence
        Parameters by flat name (floats or SX); ``(pitch_torque, buoyancy_offset)``: unmodelled pitch
        moment (N m) added to eq. 3e and buoyancy offset (N) added to B.
    current : tuple, optional
        ``(nu_c, nu_c_dot)``: the water's body-frame linear velocity (3) and its rate (3); the
        hydrodynamic terms of eq. 3 then take ``nu_r = nu - nu_c``.  None: still water (the paper's).
        ``(nu_c, nu_c_dot, a_w)`` adds the Froude-Krylov force of a sea whose water accelerates by
        ``a_w`` (body frame, 3): :func:`froude_krylov`.

    Returns
    -------
    casadi.SX
        6-vector; zero along any trajectory of the model.

    Notes
    -----
    Corrections to the printed eq. 3 (docs/reference/seed-notes.md): in 3e
    the v p term is ``-Y_rdot v p`` (printed ``-Y_vdot``) and the lift is
    ``(M_uwl + M_uwf) u w``; Prestero's fin lift terms ``Y_uvf u v``, ``Y_urf u r``, ``N_uvf u v``,
    ``N_urf u r`` are in 3b and 3f, and so are the rudder's Y_rud, N_rud (:func:`rudder_force_moment`),
    which the paper sets to zero. The Munk/added-mass cross terms use the added-mass coefficients as
    the paper does (X_wq = Z_wdot, ...).
    """
    uu, v, w, pp, q, r = (x[i] for i in range(6, 12))
    phi, th = x[3], x[4]
    ud, vd, wd, pd, qd, rd = (nu_dot[i] for i in range(6))
    x_m, n, delta_r = u[0], u[1], rudder_angle(u)
    pitch_torque, buoyancy_offset = dist
    m, W = mechanisms.mass_and_weight(p)
    x_G, y_G, z_G = mechanisms.centre_of_gravity(p, x_m)                      # eq. 7
    B, x_B, y_B, z_B, _ = mechanisms.buoyancy(p, p["x_p"])                     # eqs. 4-6
    B = B + buoyancy_offset
    X_prop, K_prop = mechanisms.propeller(p, n)
    cf, sf, ct, st = ca.cos(phi), ca.sin(phi), ca.cos(th), ca.sin(th)
    relative = _relative_to_water((uu, v, w), (ud, vd, wd), current)
    fk = None if current is None or len(current) < 3 else froude_krylov(p, (x_B, y_B, z_B), current[2])
    I_yy, I_zz = counterweight_inertias(p, x_m)
    lhs = _rigid_body(m, (x_G, y_G, z_G), (p["I_xx"], I_yy, I_zz), (uu, v, w, pp, q, r), (ud, vd, wd, pd, qd, rd))
    hX, hY, hZ, hK, hM, hN = _hydrodynamic(p, relative, (pp, q, r, pd, qd, rd))
    # eq. 3a-3f: the hydrodynamic terms, then hydrostatics, propeller, disturbance and the rudder's
    # Y_rud, N_rud (3b, 3f, as Prestero's fin lift)
    Y_rud, N_rud = rudder_force_moment(p, relative[0], delta_r)
    X = hX - (W - B) * st + X_prop                                                                  # 3a
    Y = hY + (W - B) * ct * sf + Y_rud                                                              # 3b
    Z = hZ + (W - B) * ct * cf                                                                      # 3c
    K = hK + (y_G * W - y_B * B) * ct * cf - (z_G * W - z_B * B) * ct * sf + K_prop                 # 3d
    M = hM - (z_G * W - z_B * B) * st - (x_G * W - x_B * B) * ct * cf + pitch_torque                # 3e
    N = hN + (x_G * W - x_B * B) * ct * sf + (y_G * W - y_B * B) * st + N_rud                       # 3f
    rhs = ca.vertcat(X, Y, Z, K, M, N)
    return lhs - (rhs if fk is None else rhs + fk)


def _relative_to_water(nu1, nu1_dot, current):
    """``(u_r, v_r, w_r, u_r_dot, v_r_dot, w_r_dot)``: the linear velocity relative to the water and its rate.

    Hydrodynamic (damping, lift, added-mass) terms see the velocity relative to the water,
    nu_r = nu - nu_c (Fossen 2011, relative-velocity form); rigid body, hydrostatics and propeller see nu.
    Without a current the very same symbols are used, so the expression graph is the still-water one.
    """
    if current is None:
        return (*nu1, *nu1_dot)
    (uc, vc, wc), (ucd, vcd, wcd) = current[:2]
    (uu, v, w), (ud, vd, wd) = nu1, nu1_dot
    return (uu - uc, v - vc, w - wc, ud - ucd, vd - vcd, wd - wcd)


def _rigid_body(m, cog, inertia, nu, nu_dot):
    """Eq. 2a-2f, the left-hand sides: rigid-body mass, Coriolis and centre-of-gravity terms.

    ``cog`` is ``(x_G, y_G, z_G)`` (eq. 7), ``inertia`` ``(I_xx, I_yy, I_zz)``, ``nu`` the body
    velocities ``(u, v, w, p, q, r)`` and ``nu_dot`` their rates.
    """
    x_G, y_G, z_G = cog
    I_xx, I_yy, I_zz = inertia
    uu, v, w, pp, q, r = nu
    ud, vd, wd, pd, qd, rd = nu_dot
    return ca.vertcat(
        m * (ud - v * r + w * q - x_G * (q**2 + r**2) + y_G * (pp * q - rd) + z_G * (pp * r + qd)),
        m * (vd - w * pp + uu * r - y_G * (r**2 + pp**2) + z_G * (q * r - pd) + x_G * (q * pp + rd)),
        m * (wd - uu * q + v * pp - z_G * (pp**2 + q**2) + x_G * (r * pp - qd) + y_G * (r * q + pd)),
        I_xx * pd + (I_zz - I_yy) * q * r
        + m * (y_G * (wd - uu * q + v * pp) - z_G * (vd - w * pp + uu * r)),
        I_yy * qd + (I_xx - I_zz) * r * pp
        + m * (z_G * (ud - v * r + w * q) - x_G * (wd - uu * q + v * pp)),
        I_zz * rd + (I_yy - I_xx) * pp * q
        + m * (x_G * (vd - w * pp + uu * r) - y_G * (ud - v * r + w * q)))


def _hydrodynamic(p, relative, rates):
    """The hydrodynamic (damping, lift, added-mass) parts of eq. 3a-3f, each row's leading terms.

    ``relative`` is ``(u_r, v_r, w_r, u_r_dot, v_r_dot, w_r_dot)``, the linear velocity relative
    to the water and its rate; ``rates`` ``(p, q, r, p_dot, q_dot, r_dot)``.
    """
    ur, vr, wr, udr, vdr, wdr = relative
    pp, q, r, pd, qd, rd = rates
    a = ca.fabs
    Xu, Yv, Zw = p["X_udot"], p["Y_vdot"], p["Z_wdot"]
    Mw, Nv, Mq, Nr, Kp = p["M_wdot"], p["N_vdot"], p["M_qdot"], p["N_rdot"], p["K_pdot"]
    Yrd, Zqd = p["Y_rdot"], p["Z_qdot"]            # the mass matrix's own entries (Y_rdot r_dot, Z_qdot q_dot)
    # The Munk / added-mass Coriolis terms below are Fossen's C_A(nu) (2011, eq. 6.43), built from the
    # symmetric part of M_A: Y_rdot pairs with N_vdot and Z_qdot with M_wdot.  The reason is Kirchhoff's:
    # the fluid's kinetic energy T_A = nu' M_A nu / 2 sees only sym(M_A) (the skew part cancels in the
    # quadratic form), and C_A comes from T_A, so only sym(M_A) may enter it.  (Skew-symmetry of C_A is
    # not the reason: Fossen's formula is skew for an asymmetric M_A too.)  For a symmetric file
    # (Prestero's, the default) (a + a)/2 == a exactly, so nothing changes.
    Yr, Zq = (Yrd + Nv) / 2, (Zqd + Mw) / 2
    X = Xu * udr + Zw * wr * q + Zq * q**2 - Yv * vr * r - Yr * r**2 + p["X_uu"] * ur * a(ur)      # 3a
    Y = (Yv * vdr + Yrd * rd + Xu * ur * r - Zw * wr * pp - Zq * pp * q + p["Y_vv"] * vr * a(vr)
         + p["Y_rr"] * r * a(r) + (p["Y_uvl"] + p["Y_uvf"]) * ur * vr + p["Y_urf"] * ur * r)       # 3b
    Z = (Zw * wdr + Zqd * qd - Xu * ur * q + Yv * vr * pp + Yr * r * pp + p["Z_ww"] * wr * a(wr)
         + p["Z_qq"] * q * a(q) + (p["Z_uwl"] + p["Z_uwf"]) * ur * wr + p["Z_uqf"] * ur * q)       # 3c
    K = (Kp * pd + (Zw - Yv) * wr * vr + (Zq + Yr) * vr * q - (Zq + Yr) * wr * r + (Nr - Mq) * q * r
         + p["K_pp"] * pp * a(pp))                                                                 # 3d
    M = (Mw * wdr + Mq * qd - (Zw - Xu) * ur * wr - Yr * vr * pp + (Kp - Nr) * r * pp - Zq * ur * q
         + p["M_ww"] * wr * a(wr) + p["M_qq"] * q * a(q) + (p["M_uwl"] + p["M_uwf"]) * ur * wr
         + p["M_uqf"] * ur * q)                                                                    # 3e
    N = (Nv * vdr + Nr * rd - (Xu - Yv) * ur * vr + Zq * wr * pp - (Kp - Mq) * pp * q + Yr * ur * r
         + p["N_vv"] * vr * a(vr) + p["N_rr"] * r * a(r) + (p["N_uvl"] + p["N_uvf"]) * ur * vr
         + p["N_urf"] * ur * r)                                                                    # 3f
    return X, Y, Z, K, M, N


def mass_matrix_and_forcing(x, u, p, dist=(0.0, 0.0), current=None):
    """Split the residual of eqs. 2-3 into ``M(x_G) nu_dot = f(x, u)`` (M: eq. 2's accelerations, by AD).

    Parameters
    ----------
    x, u, p, dist
        As for :func:`dynamics_residual`.

    Returns
    -------
    tuple
        ``(M, f)``: the 6x6 mass matrix (rigid body plus added mass, a function
        of x_G through the counterweight input) and the 6-vector of all other
        forces, both SX.
    """
    nu_dot = ca.SX.sym("nu_dot", 6)
    R = dynamics_residual(x, nu_dot, u, p, dist, current)
    M = ca.jacobian(R, nu_dot)
    f = -ca.substitute(R, nu_dot, ca.DM.zeros(6))
    return ca.substitute(M, nu_dot, ca.DM.zeros(6)), f


@functools.lru_cache(maxsize=1)
def mass_matrix_function() -> ca.Function:
    """``mass_matrix(x_m, p) -> M``: the 6x6 mass matrix for a counterweight position and parameter vector.

    Returns
    -------
    casadi.Function
        ``p`` in :data:`auvdepth.model.parameters.PARAM_NAMES` order.
    """
    x_m = ca.SX.sym("x_m")
    p_sym, p = symbolic_parameters()
    M, _ = mass_matrix_and_forcing(ca.SX.zeros(12), ca.vertcat(x_m, 0), p)
    return ca.Function("mass_matrix", [x_m, p_sym], [M], ["x_m", "p"], ["M"])


def mass_matrix_min_eigenvalue(p_vector, x_m_values) -> float:
    """Smallest eigenvalue of the symmetric part of M over the given counterweight positions.

    Parameters
    ----------
    p_vector : array_like
        Parameters in PARAM_NAMES order.
    x_m_values : iterable of float
        Counterweight positions; M is affine in x_m, so the two ends of the
        travel cover the whole travel.

    Returns
    -------
    float
        Positive for a physical vehicle (positive definite mass matrix).
    """
    p_vector = np.asarray(p_vector, dtype=float)
    x_m = np.asarray(list(x_m_values), dtype=float)
    return float(_min_eigenvalues(np.tile(p_vector, (len(x_m), 1)), x_m).min())


def mass_matrix_min_eigenvalues(P) -> np.ndarray:
    """:func:`mass_matrix_min_eigenvalue` of many parameter vectors at once, over each one's travel.

    Parameters
    ----------
    P : array_like
        (n, len(PARAM_NAMES)) parameter vectors; each is checked at its own x_m_min and x_m_max.

    Returns
    -------
    numpy.ndarray
        (n,) smallest eigenvalue of the symmetric part of M per vector (one mapped CasADi call).
    """
    P = np.atleast_2d(np.asarray(P, dtype=float))
    ends = P[:, [PARAM_NAMES.index("x_m_min"), PARAM_NAMES.index("x_m_max")]]
    lows = _min_eigenvalues(np.repeat(P, 2, axis=0), ends.ravel())
    return lows.reshape(-1, 2).min(axis=1)


def _min_eigenvalues(P: np.ndarray, x_m: np.ndarray) -> np.ndarray:
    """Smallest eigenvalue of sym(M(x_m[i], P[i])) for every i, in one mapped evaluation."""
    P = P.copy()
    # With the switch off: the counterweight's inertia adds m_m x_m^2 >= 0 on the diagonal, so the affine
    # part's smallest eigenvalue (at the ends of the travel) bounds the whole travel from below.
    P[:, PARAM_NAMES.index("counterweight_inertia")] = 0.0
    n = len(x_m)
    M = np.array(mass_matrix_function().map(n)(x_m[None, :], P.T))        # (6, 6 n): the n matrices side by side
    M = M.reshape(6, n, 6).transpose(1, 0, 2)
    return np.linalg.eigvalsh((M + M.transpose(0, 2, 1)) / 2)[:, 0]


def state_derivative(x, u, p, dist=(0.0, 0.0), current=None):
    """Right-hand side of the 6-DOF model: eq. 1 and eq. 2 solved for the accelerations.

    Parameters
    ----------
    x, u, p, dist, current
        As for :func:`dynamics_residual`.

    Returns
    -------
    casadi.SX
        ``x_dot`` (12).
    """
    M, f = mass_matrix_and_forcing(x, u, p, dist, current)
    return ca.vertcat(kinematics(x), solve_mass_matrix(M, f))


def solve_mass_matrix(M, f):
    """Solve ``M nu_dot = f`` symbolically by Gaussian elimination on M's sparsity, without pivoting.

    Parameters
    ----------
    M : casadi.SX
        The 6x6 mass matrix (rigid body plus added mass).
    f : casadi.SX
        Right-hand side (6).

    Returns
    -------
    casadi.SX
        ``nu_dot``.

    Notes
    -----
    M is positive definite for a physical vehicle (rigid-body inertia plus the
    added mass of eq. 3, both positive definite), so elimination needs no
    pivoting.  The factorization depends only on the parameters and the
    counterweight position, so within one RK4 step (counterweight held) it is
    shared by the four stages after CSE, and each stage costs only the two
    triangular sweeps, with the pivots' reciprocals precomputed (multiplications,
    no divisions: cheaper than ``casadi.solve``'s QR in the generated loop).
    """
    n = M.size1()
    sp = M.sparsity()
    A = [[M[i, j] if sp.has_nz(i, j) else None for j in range(n)] for i in range(n)]
    L = [[None] * n for _ in range(n)]
    inv_pivot = []
    for k in range(n):
        inv = 1 / A[k][k]
        inv_pivot.append(inv)
        for i in range(k + 1, n):
            if A[i][k] is None:
                continue
            L[i][k] = A[i][k] * inv
            for j in range(k + 1, n):
                if A[k][j] is not None:
                    A[i][j] = (0 if A[i][j] is None else A[i][j]) - L[i][k] * A[k][j]
    y = [f[i] for i in range(n)]
    for i in range(n):                                   # L y = f
        for k in range(i):
            if L[i][k] is not None:
                y[i] = y[i] - L[i][k] * y[k]
    x = [None] * n
    for i in reversed(range(n)):                         # U x = y
        acc = y[i]
        for j in range(i + 1, n):
            if A[i][j] is not None:
                acc = acc - A[i][j] * x[j]
        x[i] = acc * inv_pivot[i]
    return ca.vertcat(*x)


def plant_ode(vehicle) -> ca.Function:
    """The 6-DOF plant as a CasADi function with the vehicle's parameters baked in.

    Parameters
    ----------
    vehicle : Vehicle
        From :func:`auvdepth.model.load_vehicle`.

    Returns
    -------
    casadi.Function
        ``plant_ode(x[12], u[2]) -> xdot[12]`` (the paper's two inputs, rudder at zero); names and order are fixed
        (``x``: x, y, z, phi, theta, psi, u, v, w, p, q, r; ``u``: x_m in m,
        n in rev/s).
    """
    x = ca.SX.sym("x", 12)
    u = ca.SX.sym("u", 2)
    return ca.Function("plant_ode", [x, u], [state_derivative(x, u, vehicle.params)],
                       ["x", "u"], ["xdot"])


def plant_ode_parametric() -> ca.Function:
    """The 6-DOF plant with parameters and disturbances as inputs.

    Returns
    -------
    casadi.Function
        ``plant_ode_p(x[12], u[3], p[n_params], dist[2]) -> xdot[12]`` with ``u`` = (x_m, n, delta_r),
        ``p`` in :data:`auvdepth.model.parameters.PARAM_NAMES` order and
        ``dist`` = (pitch_torque, buoyancy_offset).  Used by the generated
        closed loop, so that Monte Carlo over plant parameters never recompiles.
    """
    x = ca.SX.sym("x", 12)
    u = ca.SX.sym("u", 3)
    dist = ca.SX.sym("dist", 2)
    p_sym, p = symbolic_parameters()
    return ca.Function("plant_ode_p", [x, u, p_sym, dist],
                       [state_derivative(x, u, p, (dist[0], dist[1]))],
                       ["x", "u", "p", "dist"], ["xdot"])


def plant_ode_current(n_waves: int = 0) -> ca.Function:
    """The 6-DOF plant in a current: :func:`plant_ode_parametric` plus the current's inputs.

    Parameters
    ----------
    n_waves : int
        Wave components (:mod:`.waves`); 0: no waves, and the function is exactly the one without them.

    Returns
    -------
    casadi.Function
        ``plant_ode_c(x[12], u[3], p, dist[2], V_c[3], shear[3]) -> xdot[12]``; the
        hydrodynamic terms take the velocity relative to the water (see
        :func:`body_current`).  With ``V_c = shear = 0`` it gives the still-water
        plant's numbers (a test checks this to the bit).  With waves, ``plant_ode_w`` takes two more
        inputs, ``t`` (s) and ``sea`` (the table of :func:`auvdepth.model.waves.orbital_kinematics`), and
        adds the orbital velocity to the current, its rate to nu_c_dot and the Froude-Krylov force
        (:func:`body_water`).
    """
    x = ca.SX.sym("x", 12)
    u = ca.SX.sym("u", 3)
    dist = ca.SX.sym("dist", 2)
    V_c = ca.SX.sym("V_c", 3)
    shear = ca.SX.sym("shear", 3)
    p_sym, p = symbolic_parameters()
    if n_waves == 0:
        nu_c, nu_c_dot = body_current(x, V_c, shear)
        xdot = state_derivative(x, u, p, (dist[0], dist[1]), (ca.vertsplit(nu_c), ca.vertsplit(nu_c_dot)))
        return ca.Function("plant_ode_c", [x, u, p_sym, dist, V_c, shear], [xdot],
                           ["x", "u", "p", "dist", "V_c", "shear"], ["xdot"])
    t = ca.SX.sym("t")
    sea = ca.SX.sym("sea", waves.wave_table_size(n_waves))
    position_rate = ca.mtimes(body_to_earth(x), x[6:9])                       # eq. 1
    kin = waves.orbital_kinematics(x[0:3], position_rate, t, sea, p["g"], n_waves)
    water = [ca.vertsplit(v) for v in body_water(x, V_c, shear, kin)]
    xdot = state_derivative(x, u, p, (dist[0], dist[1]), tuple(water))
    return ca.Function("plant_ode_w", [x, u, p_sym, dist, V_c, shear, t, sea], [xdot],
                       ["x", "u", "p", "dist", "V_c", "shear", "t", "sea"], ["xdot"])
