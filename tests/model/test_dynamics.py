"""Physical checks of the symbolic 6-DOF model, the mechanisms and trim (issue 2)."""

import math

import casadi as ca
import numpy as np
import pytest
from auvdepth.errors import VehicleError
from auvdepth.model import PARAM_NAMES, STATE_NAMES, mechanisms, parse_vehicle, plant_ode, plant_ode_parametric
from auvdepth.model.dynamics import IX, dynamics_residual, mass_matrix_and_forcing, mass_matrix_function
from auvdepth.model.trim import level_trim, pitch_range
from auvdepth.scripts.simulation.open_loop import simulate_open_loop
from numpy.testing import assert_allclose


@pytest.fixture(scope="module")
def no_roll_offset(vehicle):
    """The default vehicle with y_G = 0 (no hydrostatic roll moment without propeller)."""
    return vehicle.replace(l_hy=0.0)


def _x_m_balanced(v):
    """Counterweight position with x_G W = x_B B (no hydrostatic pitch moment at rest)."""
    d = v.derived()
    return mechanisms.counterweight_for_x_G(v.params, d["x_B"] * d["B"] / d["W"])


def test_plant_ode_interface(vehicle):
    f = plant_ode(vehicle)
    assert f.name() == "plant_ode"
    assert f.name_in() == ["x", "u"] and f.name_out() == ["xdot"]
    assert (f.size1_in(0), f.size1_in(1), f.size1_out(0)) == (12, 2, 12)
    assert STATE_NAMES == ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")


def test_neutral_buoyancy_at_rest_stays_at_rest(no_roll_offset):
    v = no_roll_offset
    xm = _x_m_balanced(v)
    xdot = np.array(plant_ode(v)(np.zeros(12), [xm, 0.0])).ravel()
    assert_allclose(xdot, 0.0, atol=1e-12)
    _t, X, _ = simulate_open_loop(v, lambda t: np.column_stack([np.full_like(t, xm), 0 * t]), 60.0, 0.05)
    assert np.max(np.abs(X[-1])) < 1e-9


def test_offcentre_counterweight_settles_at_hydrostatic_pitch(no_roll_offset):
    v = no_roll_offset
    x_m = 0.05
    d = v.derived(x_m)
    # eq. 3e at rest: -(z_G W) sin(theta) - (x_G W - x_B B) cos(theta) = 0
    theta_pred = math.atan2(-(d["x_G"] * d["W"] - d["x_B"] * d["B"]), d["z_G"] * d["W"])
    t, X, _ = simulate_open_loop(v, lambda t: np.column_stack([np.full_like(t, x_m), 0 * t]), 400.0, 0.05)
    assert theta_pred < -0.1                       # forward mass pitches the nose down
    assert abs(X[-1, IX["theta"]] - theta_pred) < math.radians(0.5)
    assert np.max(np.abs(X[t > 350, IX["q"]])) < 0.01


def test_steady_speed_matches_thrust_balance(vehicle):
    # Without propeller torque and y_G the motion stays in the vertical plane (the hull is directionally
    # unstable without a rudder loop, so any lateral excitation would start a turn and bleed speed), and
    # a bottom-heavy variant (z_G = 0.17 m) keeps the open-loop pitch stable: REMUS's own hydrostatic
    # moment is weaker than its Munk moment at speed, so its open-loop pitch oscillates. (Moving the CG
    # down by z_G adds m z_G^2 to the roll and pitch inertias about the origin: parallel-axis theorem.)
    v = vehicle.replace(l_hy=0.0, K_Q=0.0, l_hz=0.2, I_xx=1.1, I_yy=4.4)
    trim = level_trim(v)
    n = v["n0"]
    X_prop, _ = mechanisms.propeller(v.params, n)
    u_pred = math.sqrt(X_prop / -v["X_uu"])
    _t, X, _ = simulate_open_loop(v, lambda t: np.column_stack([np.full_like(t, trim.x_m), np.full_like(t, n)]),
                                 200.0, 0.05)
    assert abs(X[-1, IX["u"]] - u_pred) < 2e-3
    assert abs(u_pred - v["U0"]) < 1e-3            # the propeller is calibrated to U0 at n0


def _second_derivative(row, a, b, vehicle, x_m=0.0):
    x = ca.SX.sym("x", 12)
    R = dynamics_residual(x, ca.DM.zeros(6), ca.vertcat(x_m, 0.0), vehicle.params)[row]
    H = ca.hessian(R, x)[0]
    return float(ca.Function("h", [x], [H[IX[a], IX[b]]])(np.zeros(12)))


def test_prestero_combined_lift_totals(vehicle):
    # Prestero Table B.1 combined coefficients (remus100-prestero.md), from the split terms of the model.
    m = vehicle.derived()["m"]
    Z_uw = -_second_derivative(2, "u", "w", vehicle)
    Z_uq = -_second_derivative(2, "u", "q", vehicle) - m     # eq. 2c's rigid-body -m u q removed
    M_uw = -_second_derivative(4, "u", "w", vehicle)
    M_uq = -_second_derivative(4, "u", "q", vehicle)          # x_G = 0 at x_m = 0: no rigid-body term
    assert_allclose([Z_uw, Z_uq, M_uw, M_uq], [-28.6, -5.22, 24.0, -2.00], atol=0.06)


def test_pure_pitch_no_lateral_coupling_and_roll_couples(no_roll_offset):
    f = plant_ode(no_roll_offset)
    x = np.zeros(12)
    x[IX["u"]], x[IX["w"]], x[IX["theta"]], x[IX["q"]] = 1.2, 0.1, -0.4, 0.2
    xd = np.array(f(x, [0.05, 0.0])).ravel()
    for name in ("v", "p", "r"):
        assert abs(xd[IX[name]]) < 1e-12, name
    assert abs(xd[IX["q"]]) > 1e-3
    x_rolled = x.copy()
    x_rolled[IX["phi"]] = 0.3
    xr = np.array(f(x_rolled, [0.05, 0.0])).ravel()
    assert abs(xr[IX["r"]]) > 1e-3                 # roll couples into yaw
    assert abs(xr[IX["q"]] - xd[IX["q"]]) > 1e-3   # ... and into pitch


def test_mass_matrix_symbolic_in_x_G_equals_numeric(vehicle):
    p = vehicle.params
    x = ca.SX.sym("x", 12)
    x_m = ca.SX.sym("x_m")
    M, _ = mass_matrix_and_forcing(x, ca.vertcat(x_m, 0), p)
    M_fun = ca.Function("M", [x_m], [M])
    m = p["m_h"] + p["m_m"]
    for xm in (-0.2, 0.0, 0.07, 0.2):
        xG, yG, zG = mechanisms.centre_of_gravity(p, xm)
        # Fossen's rigid-body mass matrix about the body origin, minus the added mass.
        M_RB = np.array([
            [m, 0, 0, 0, m * zG, -m * yG],
            [0, m, 0, -m * zG, 0, m * xG],
            [0, 0, m, m * yG, -m * xG, 0],
            [0, -m * zG, m * yG, p["I_xx"], 0, 0],
            [m * zG, 0, -m * xG, 0, p["I_yy"], 0],
            [-m * yG, m * xG, 0, 0, 0, p["I_zz"]]])
        M_A = np.zeros((6, 6))
        M_A[0, 0] = p["X_udot"]
        M_A[1, 1], M_A[1, 5] = p["Y_vdot"], p["Y_rdot"]
        M_A[2, 2], M_A[2, 4] = p["Z_wdot"], p["Z_qdot"]
        M_A[3, 3] = p["K_pdot"]
        M_A[4, 2], M_A[4, 4] = p["M_wdot"], p["M_qdot"]
        M_A[5, 1], M_A[5, 5] = p["N_vdot"], p["N_rdot"]
        assert_allclose(np.array(M_fun(xm)), M_RB - M_A, rtol=1e-12, atol=1e-12)


def test_accelerations_solve_the_residual(vehicle):
    """nu_dot from the symbolic solve makes the eq. 2 - eq. 3 residual vanish at random states."""
    rng = np.random.default_rng(1)
    f = plant_ode(vehicle)
    x, nd, u = ca.SX.sym("x", 12), ca.SX.sym("nd", 6), ca.SX.sym("u", 2)
    R = ca.Function("R", [x, nd, u], [dynamics_residual(x, nd, u, vehicle.params)])
    for _ in range(50):
        xs = rng.uniform(-1, 1, 12) * np.array([10, 10, 10, 0.5, 1.0, 3, 1.5, 0.3, 0.3, 0.5, 0.5, 0.5])
        us = [rng.uniform(-0.2, 0.2), rng.uniform(0, 30)]
        xdot = np.array(f(xs, us)).ravel()
        assert_allclose(np.array(R(xs, xdot[6:], us)).ravel(), 0.0, atol=1e-9)


def test_parametric_plant_equals_baked(vehicle):
    rng = np.random.default_rng(2)
    f, fp = plant_ode(vehicle), plant_ode_parametric()
    for _ in range(10):
        xs = rng.normal(size=12) * 0.3
        xs[IX["u"]] += 1.2
        us = [rng.uniform(-0.2, 0.2), 25.0]
        assert_allclose(np.array(fp(xs, [*us, 0.0], vehicle.vector(), [0, 0])), np.array(f(xs, us)), rtol=1e-12,
                        atol=1e-14)
    assert fp.size1_in(2) == len(PARAM_NAMES)


def test_buoyancy_offset_and_pitch_torque_act_on_plant(no_roll_offset):
    v = no_roll_offset
    fp = plant_ode_parametric()
    xm = _x_m_balanced(v)
    xd0 = np.array(fp(np.zeros(12), [xm, 0, 0], v.vector(), [0, 0])).ravel()
    xd_b = np.array(fp(np.zeros(12), [xm, 0, 0], v.vector(), [0, 5.0])).ravel()
    xd_m = np.array(fp(np.zeros(12), [xm, 0, 0], v.vector(), [2.0, 0])).ravel()
    assert xd_b[IX["w"]] < -1e-3 and abs(xd0[IX["w"]]) < 1e-12     # positive buoyancy: rises (z down)
    assert xd_m[IX["q"]] > 1e-3                                    # nose-up moment


def test_ballast_solves_neutral_buoyancy(vehicle):
    d = vehicle.derived()
    assert vehicle.x_p_neutral
    assert_allclose(d["B"], d["W"], rtol=1e-12)
    assert 0 <= vehicle["x_p"] <= vehicle["l_c"]
    # eq. 5: the emitted water sits between x_p and l_c, forward of the origin here
    assert 0 < d["x_B"] < vehicle["l_c"]


def test_trim_level_flight(vehicle):
    t = level_trim(vehicle)
    assert t.residual < 1e-10
    assert_allclose(t.speed, vehicle["U0"])
    assert abs(t.theta) < 1e-6 and abs(t.w) < 1e-6
    _, K_prop = mechanisms.propeller(vehicle.params, t.n)
    # Remark 2: y_G W cos(theta) + K_prop = 0 at phi = 0
    assert_allclose(t.y_G_cancel * vehicle.derived()["W"] * math.cos(t.theta), -K_prop, rtol=1e-8)
    # the file's l_hy is chosen to cancel the torque: roll at trim is ~0
    assert abs(t.phi) < 1e-5


def test_trim_with_uncancelled_torque_rolls(vehicle):
    t = level_trim(vehicle.replace(l_hy=0.0))
    d = vehicle.derived()
    _, K_prop = mechanisms.propeller(vehicle.params, t.n)
    # small angle: K_prop = z_G W sin(phi)  (eq. 3d with y_G = 0)
    assert_allclose(math.sin(t.phi), K_prop / (d["z_G"] * d["W"]), rtol=1e-3)


def test_counterweight_pitch_authority(vehicle):
    r = pitch_range(vehicle)
    assert r["residual"] < 1e-10
    assert -70 < r["theta_at_x_m_max_deg"] < -50     # enough for the paper's dives, inside its 70 deg
    assert 50 < r["theta_at_x_m_min_deg"] < 70


def test_replace_retrims_the_piston_when_the_file_asks_for_neutral(vehicle):
    heavier = vehicle.replace(m_m=5.1)
    d = heavier.derived()
    assert heavier.x_p_neutral and heavier["x_p"] < vehicle["x_p"]      # more water pushed out
    assert_allclose(d["B"], d["W"], rtol=1e-12)
    fixed = vehicle.replace(x_p=vehicle["x_p"]).replace(m_m=5.1)          # a numeric piston stays put
    assert not fixed.x_p_neutral and fixed["x_p"] == vehicle["x_p"]
    assert fixed.derived()["W"] > fixed.derived()["B"]


def test_sparse_elimination_equals_dense_solve_for_perturbed_vehicles(vehicle):
    """solve_mass_matrix (no pivoting, shared pivots) against numpy's LU with pivoting, over parameters
    perturbed by +-40 % and counterweight positions across the travel."""
    from auvdepth.model.dynamics import solve_mass_matrix, symbolic_parameters
    x, u = ca.SX.sym("x", 12), ca.SX.sym("u", 2)
    ps, p = symbolic_parameters()
    M, f = mass_matrix_and_forcing(x, u, p)
    fun = ca.Function("s", [x, u, ps], [M, f, solve_mass_matrix(M, f)])
    rng = np.random.default_rng(3)
    nominal = np.array(vehicle.vector())
    for _ in range(50):
        pv = nominal * (1 + 0.4 * rng.uniform(-1, 1, nominal.size))
        xs = rng.normal(size=12) * 0.5
        us = [rng.uniform(-0.2, 0.2), rng.uniform(0, 30)]
        Mn, fn, nd = (np.array(v) for v in fun(xs, us, pv))
        assert_allclose(nd.ravel(), np.linalg.solve(Mn, fn).ravel(), rtol=1e-10, atol=1e-12)


def test_loader_rejects_a_mass_matrix_that_is_not_positive_definite(vehicle):
    """A CG far below the origin with the original inertias: the rigid-body inertia about the CG would be
    negative (I_xx < m z_G^2), so the mass matrix is indefinite."""
    from auvdepth.errors import VehicleError
    with pytest.raises(VehicleError, match="not positive definite"):
        vehicle.replace(l_hz=0.2)
    from auvdepth.model.dynamics import mass_matrix_min_eigenvalue
    assert mass_matrix_min_eigenvalue(vehicle.vector(), (vehicle["x_m_min"], vehicle["x_m_max"])) > 0


def _fossen_C_A(M_A, nu):
    """Fossen's (2011, eq. 6.43) added-mass Coriolis matrix for a symmetric M_A."""
    def S(a):
        return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    a1 = M_A[:3, :3] @ nu[:3] + M_A[:3, 3:] @ nu[3:]
    a2 = M_A[3:, :3] @ nu[:3] + M_A[3:, 3:] @ nu[3:]
    return np.block([[np.zeros((3, 3)), -S(a1)], [-S(a1), -S(a2)]])


def test_added_mass_coriolis_is_fossens_from_the_symmetric_part(vehicle):
    """A file with M_wdot != Z_qdot and N_vdot != Y_rdot: the model's Munk terms (its residual minus the
    same residual with every added-mass coefficient zero) equal Fossen's C_A(nu) nu built from the
    symmetric part of M_A, and do no work (nu' C_A nu = 0)."""
    names = ("X_udot", "Y_vdot", "Z_wdot", "Y_rdot", "Z_qdot", "M_wdot", "N_vdot", "M_qdot", "N_rdot", "K_pdot")
    asym = vehicle.replace(M_wdot=-3.5, N_vdot=0.8, Z_qdot=-1.2, Y_rdot=2.6, M_qdot=-5.5)
    p = asym.params
    A = np.zeros((6, 6))                   # Fossen's M_A = -(the coefficients)
    A[0, 0], A[1, 1], A[2, 2], A[3, 3], A[4, 4], A[5, 5] = (
        p["X_udot"], p["Y_vdot"], p["Z_wdot"], p["K_pdot"], p["M_qdot"], p["N_rdot"])
    A[1, 5], A[5, 1], A[2, 4], A[4, 2] = p["Y_rdot"], p["N_vdot"], p["Z_qdot"], p["M_wdot"]
    M_A = -(A + A.T) / 2
    x, u = ca.SX.sym("x", 12), ca.vertcat(0.03, 20.0)
    no_added = dict(p, **dict.fromkeys(names, 0.0))
    munk = ca.Function("munk", [x], [dynamics_residual(x, ca.DM.zeros(6), u, p)
                                     - dynamics_residual(x, ca.DM.zeros(6), u, no_added)])
    rng = np.random.default_rng(7)
    worst_unsym = 0.0
    for _ in range(100):
        xs = rng.normal(size=12) * 0.5
        nu = xs[6:]
        C_A = _fossen_C_A(M_A, nu)
        assert_allclose(np.array(munk(xs)).ravel(), C_A @ nu, rtol=1e-10, atol=1e-12)
        assert abs(nu @ C_A @ nu) < 1e-12
        worst_unsym = max(worst_unsym, np.abs(_fossen_C_A(-A, nu) @ nu - C_A @ nu).max())
    assert worst_unsym > 1e-2               # the asymmetric M_A would have given other terms


def test_counterweight_inertia_option(vehicle):
    """Off by default (the paper's constant I_yy); on, the mass matrix's pitch and yaw inertias grow by
    m_m x_m^2 (parallel axis), and the accelerations change."""
    assert vehicle["counterweight_inertia"] == 0.0
    on = vehicle.replace(counterweight_inertia=1.0)
    f = mass_matrix_function()
    for xm in (-0.2, 0.1, 0.2):
        M_off, M_on = np.array(f(xm, vehicle.vector())), np.array(f(xm, on.vector()))
        extra = np.zeros((6, 6))
        extra[4, 4] = extra[5, 5] = vehicle["m_m"] * xm**2
        assert_allclose(M_on - M_off, extra, rtol=1e-12, atol=1e-15)
    assert 0.05 < vehicle["m_m"] * 0.2**2 / vehicle["I_yy"] < 0.07          # about 6 % at the end of travel
    x = np.zeros(12)
    x[IX["u"]], x[IX["q"]], x[IX["theta"]] = 1.2, 0.1, -0.3
    q_off, q_on = (float(plant_ode(v)(x, [0.2, 25.0])[IX["q"]]) for v in (vehicle, on))
    assert abs(q_on - q_off) > 1e-3 and abs(q_on) < abs(q_off)
    text = vehicle.source.read_text()
    assert "counterweight_inertia = false" in text
    assert parse_vehicle(text.replace("counterweight_inertia = false", "counterweight_inertia = true"))[
        "counterweight_inertia"] == 1.0
    assert parse_vehicle(text.replace("counterweight_inertia = false\n", ""))["counterweight_inertia"] == 0.0
    with pytest.raises(VehicleError, match="counterweight_inertia' must be true or false"):
        parse_vehicle(text.replace("counterweight_inertia = false", "counterweight_inertia = 2"))
