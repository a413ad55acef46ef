"""Depth-plane model, laws, references and closed loop (issue 3)."""

import math

import casadi as ca
import numpy as np
import pytest
from auvdepth.control import gains, laws
from auvdepth.control import reference as R
from auvdepth.control.closed_loop import OUTPUT_NAMES, closed_loop_step
from auvdepth.control.depth_plane import depth_plane_function, depth_plane_terms
from auvdepth.control.gains import gain_vector
from auvdepth.errors import InputError
from auvdepth.model import mechanisms, plant_ode
from auvdepth.model.dynamics import IX, dynamics_residual
from auvdepth.scripts.simulation import metrics
from auvdepth.scripts.simulation.settings import SimSettings, step_inputs
from auvdepth.scripts.simulation.simulate import simulate
from numpy.testing import assert_allclose


def _eq11(x, p):
    """Eq. 11 typed from the paper (with the seed-notes corrections), divided by I_yy - M_qdot."""
    th, u, w, q = x[IX["theta"]], x[IX["u"]], x[IX["w"]], x[IX["q"]]
    m, W = mechanisms.mass_and_weight(p)
    z_G = mechanisms.centre_of_gravity(p, 0.0)[2]
    B, x_B, *_ = mechanisms.buoyancy(p, p["x_p"])
    den = p["I_yy"] - p["M_qdot"]
    f_q = ((p["M_uwl"] + p["M_uwf"] - p["Z_wdot"] + p["X_udot"]) * u * w + (p["M_uqf"] - p["Z_qdot"]) * u * q
           + p["M_ww"] * w * abs(w) + p["M_qq"] * q * abs(q) - m * z_G * w * q - z_G * W * math.sin(th)
           + x_B * B * math.cos(th)) / den
    g_q = -(m * u * q + W * math.cos(th)) / den
    return f_q, g_q


def test_depth_plane_derived_equals_eq11(vehicle):
    f = depth_plane_function(vehicle)
    rng = np.random.default_rng(0)
    for _ in range(300):
        x = rng.uniform(-1, 1, 12) * np.array([50, 50, 50, 0.5, 1.2, 3, 2, 0.5, 0.5, 1, 1, 1])
        fq, gq = (float(v) for v in f(x))
        fq11, gq11 = _eq11(x, vehicle.params)
        assert_allclose([fq, gq], [fq11, gq11], rtol=1e-10, atol=1e-12)


def _q_dot_depth_plane(x, x_G, p):
    """q_dot of the depth-plane model (eq. 10 with eq. 11's assumptions), solved numerically from the pitch
    row of the 6-DOF residual: R is affine in q_dot, so two evaluations give the root."""
    xa = np.array(x, dtype=float)
    for name in ("phi", "v", "p", "r"):
        xa[IX[name]] = 0.0
    u = [mechanisms.counterweight_for_x_G(p, x_G), 0.0]
    R0, R1 = (float(dynamics_residual(ca.DM(xa), ca.DM([0, 0, 0, 0, qd, 0]), ca.DM(u), p)[4]) for qd in (0, 1))
    return -R0 / (R1 - R0)


def test_depth_plane_affine_in_x_G(vehicle):
    """Eq. 12: the depth-plane q_dot is affine in x_G (zero second difference, and equal to f_q + g_q x_G);
    the full 6-DOF plant's is not, since x_G also enters its mass matrix (the part that goes into d)."""
    p = vehicle.params
    dp, plant = depth_plane_function(vehicle), plant_ode(vehicle)
    rng = np.random.default_rng(4)
    h = 0.01                                                      # m of x_G (the travel gives +-0.033 m)
    worst_plant = 0.0
    for _ in range(50):
        x = rng.uniform(-1, 1, 12) * np.array([5, 5, 20, 0.3, 1.0, 3, 0.3, 0.2, 0.3, 0.3, 0.4, 0.3])
        x[IX["u"]] += 1.2
        q_dp = [_q_dot_depth_plane(x, k * h, p) for k in (-1, 0, 1)]
        slope = (q_dp[2] - q_dp[0]) / (2 * h)
        assert abs(q_dp[0] - 2 * q_dp[1] + q_dp[2]) < 1e-12 * (1 + abs(slope))
        fq, gq = (float(v) for v in dp(x))
        assert_allclose(q_dp, [fq + gq * k * h for k in (-1, 0, 1)], rtol=1e-10, atol=1e-12)
        q_6 = [float(plant(x, [mechanisms.counterweight_for_x_G(p, k * h), 25.0])[IX["q"]]) for k in (-1, 0, 1)]
        second = abs(q_6[0] - 2 * q_6[1] + q_6[2]) / abs(q_6[2] - q_6[0])
        worst_plant = max(worst_plant, second)
    assert worst_plant > 1e-4                                     # the 6-DOF plant is not affine in x_G


def test_true_d_matches_6dof_minus_model(vehicle):
    """y's 'd' is q_dot of the 6-DOF plant minus f_q + g_q x_G (eq. 12), computed independently."""
    s = SimSettings(controller="backstepping-ndo", t_final=20.0)
    r = simulate(vehicle, R.constant(10.0), s, backend="interpreted")
    f, dp = plant_ode(vehicle), depth_plane_function(vehicle)
    for k in range(0, len(r.t), 97):
        x, y = r.x[k], r.y[k]
        x_m = y[OUTPUT_NAMES.index("x_m")]
        q_dot = float(f(x, [x_m, vehicle["n0"]])[IX["q"]])
        fq, gq = (float(v) for v in dp(x))
        x_G = mechanisms.centre_of_gravity(vehicle.params, x_m)[0]
        assert_allclose(y[OUTPUT_NAMES.index("d")], q_dot - fq - gq * x_G, rtol=1e-9, atol=1e-12)


def test_reference_derivatives_by_ad():
    ref = R.composite()
    t = np.array([10.0, 70.0, 150.0, 260.0])
    z, zd, zdd, zddd = ref.evaluate(t)
    w = 0.005 * math.pi
    assert_allclose(z[:2], [5 + 0.3 * 10, 30 - 0.2 * 70])
    assert_allclose(zd[:2], [0.3, -0.2])
    tc = t[2:]
    assert_allclose(z[2:], 30 - 20 * np.cos(w * tc - 0.5 * math.pi))
    assert_allclose(zd[2:], 20 * w * np.sin(w * tc - 0.5 * math.pi))
    assert_allclose(zdd[2:], 20 * w**2 * np.cos(w * tc - 0.5 * math.pi))
    assert_allclose(zddd[2:], -20 * w**3 * np.sin(w * tc - 0.5 * math.pi))
    # continuity of z_d at the segment starts of Fig. 7 (not of z_d_dot)
    zz = ref.evaluate(np.array([50 - 1e-9, 50.0, 100 - 1e-9, 100.0]))[0]
    assert_allclose(zz[0], zz[1], atol=1e-6)
    assert_allclose(zz[2], zz[3], atol=1e-6)


def test_uncertain_reference_matches_fig9():
    z = R.uncertain().evaluate(np.array([0.0, 59.0, 60.0, 80.0, 100.0]))[0]
    assert_allclose(z, [20, 20, 35 - 15, 35 - 20, 30 - 20 * math.cos(0.5 * math.pi - 0.5 * math.pi)], atol=1e-12)


def _write(tmp_path, text):
    p = tmp_path / "ref.toml"
    p.write_text(text)
    return p


def test_user_reference_file(tmp_path):
    p = _write(tmp_path, """
[[segment]]
t_start = 0
t_end = 40
kind = "constant"
depth = 10
[[segment]]
t_start = 40
t_end = 80
kind = "ramp"
depth = 10
rate = 0.25
[[segment]]
t_start = 80
kind = "cosine"
mean = 20
amplitude = 5
omega = 0.05
phase = 0
""")
    ref = R.load_reference(p)
    z, zd = ref.evaluate(np.array([20.0, 60.0, 90.0]))[:2]
    assert_allclose(z, [10, 15, 20 + 5 * math.cos(4.5)])
    assert_allclose(zd, [0, 0.25, -0.25 * math.sin(4.5)])


@pytest.mark.parametrize("body,needle", [
    ('[[segment]]\nt_start = 0\nt_end = 10\nkind = "constant"\ndepth = 5\n'
     '[[segment]]\nt_start = 12\nkind = "constant"\ndepth = 6\n', "gap"),
    ('[[segment]]\nt_start = 0\nt_end = 10\nkind = "constant"\ndepth = 5\n'
     '[[segment]]\nt_start = 8\nkind = "constant"\ndepth = 6\n', "overlaps"),
    ('[[segment]]\nt_start = 0\nkind = "constant"\ndepth = -3\n', "above the surface"),
    ('[[segment]]\nt_start = 0\nkind = "ramp"\ndepth = 1\nrate = -0.5\n', "above the surface"),
    ('[[segment]]\nt_start = 5\nkind = "constant"\ndepth = 5\n', "start at t_start = 0"),
    ('[[segment]]\nt_start = 0\nkind = "spiral"\ndepth = 5\n', "kind must be"),
])
def test_user_reference_errors(tmp_path, body, needle):
    with pytest.raises(InputError, match=needle):
        R.load_reference(_write(tmp_path, body))


def _first_command(vehicle, controller, x, t=0.0, depth=20.0):
    s = SimSettings(controller=controller)
    inp = step_inputs(vehicle, R.constant(depth), s)
    step = closed_loop_step(vehicle, controller)
    _, _, y = step(x, inp["xc0"], t, inp["ref"], inp["gains"], inp["unc"], inp["dist"], inp["p"], inp["opts"])
    return np.array(y).ravel()


@pytest.mark.parametrize("controller", gains.CONTROLLERS)
def test_sign_convention_vehicle_above_target_dives(vehicle, controller):
    x = np.zeros(12)
    x[IX["u"]] = 1.2
    # nmpc plans the shifter's motion directly: it has no desired pitch (its theta_d output stays 0)
    has_theta_d = controller != laws.NMPC_LAW
    y = _first_command(vehicle, controller, x)
    assert y[OUTPUT_NAMES.index("theta_d")] < 0 or not has_theta_d   # nose down wanted (theta positive nose up)
    assert y[OUTPUT_NAMES.index("x_G_cmd")] > 0          # counterweight forward
    # below the target: the opposite
    x[IX["z"]] = 40.0
    y = _first_command(vehicle, controller, x)
    assert (y[OUTPUT_NAMES.index("theta_d")] > 0 or not has_theta_d) and y[OUTPUT_NAMES.index("x_G_cmd")] < 0
    # in closed loop it pitches nose-down and dives
    r = simulate(vehicle, R.constant(20.0), SimSettings(controller=controller, t_final=10.0), backend="interpreted")
    assert r.col("theta")[-1] < -0.2 and r.col("z")[-1] > 1.0 and r.col("w")[-1] > -1


def test_ndo_estimate_converges_at_rate_L(vehicle):
    """With the plant's q_dot exactly f_q + g_q x_G + d (d constant), d_tilde decays as (1 - L dt)^k."""
    L, dt, d = 5.0, 0.01, 0.37
    F = -L * 0.1
    q = 0.1
    fq, gq, xG = -0.2, -30.0, 0.004
    errs = []
    for _ in range(200):
        d_hat = laws.ndo_estimate(F, q, L)
        errs.append(d - d_hat)
        F += dt * laws.ndo_rate(fq, gq, xG, d_hat, L)          # eq. 14
        q += dt * (fq + gq * xG + d)                            # eq. 12, same Euler step
    rate = -math.log(abs(errs[100] / errs[0])) / (100 * dt)
    assert_allclose(rate, -math.log(1 - L * dt) / dt, rtol=1e-9)
    assert abs(rate - L) / L < 0.03                              # the continuous-time rate L of eq. 15


def test_ndo_tracks_constant_pitch_torque_in_6dof(vehicle):
    s = SimSettings(controller="backstepping-ndo", t_final=120.0, pitch_torque=2.0)
    r = simulate(vehicle, R.constant(20.0), s, backend="interpreted")
    late = r.t > 80
    d, d_hat = r.col("d")[late], r.col("d_hat")[late]
    expected = 2.0 / (vehicle["I_yy"] - vehicle["M_qdot"])     # the moment seen through eq. 12
    assert abs(np.mean(d) - expected) < 0.2 * expected
    assert np.max(np.abs(d - d_hat)) < 0.05 * expected


def _depth_plane_closed_loop(vehicle, e0, t_final=30.0, dt=0.005):
    """Depth-plane plant (eq. 13, d = 0, u = U0, v = w = r = phi = 0) under eq. 26, continuous RK4."""
    p = vehicle.params
    g = gain_vector("backstepping-ndo")
    ref = R.constant(10.0).table()
    xs, xcs, t = ca.SX.sym("x", 12), ca.SX.sym("xc", laws.N_XC), ca.SX.sym("t")
    x_G, _, dg = laws.law("backstepping-ndo", laws.LawCall(xs, xcs, t, ref, g, [1, 1], p, g_q_min=1e-6))
    f_q, g_q = depth_plane_terms(xs, p)
    law_fn = ca.Function("law", [xs, xcs, t], [x_G, f_q, g_q, dg["d_hat"], dg["e"], dg["alpha"], dg["beta"]])
    s = ca.SX.sym("s", 4)                       # z, theta, q, F_hat
    x = ca.SX.zeros(12)
    x[IX["z"]], x[IX["theta"]], x[IX["q"]], x[IX["u"]] = s[0], s[1], s[2], g[4]
    x_G, f_q, g_q, d_hat, e, alpha, beta = law_fn(x, ca.vertcat(s[3], ca.SX.zeros(laws.N_XC - 1)), t)
    q_dot = f_q + g_q * x_G
    rhs = ca.vertcat(-g[4] * ca.sin(s[1]), s[2], q_dot, laws.ndo_rate(f_q, g_q, x_G, d_hat, g[3]))
    omega = ca.vertcat(e, alpha, beta, -d_hat)      # d = 0: d_tilde = -d_hat
    F = ca.Function("F", [s, t], [rhs, omega])
    k = ca.Function("k", [s, t], [rhs])
    st = np.array([10.0 + e0, 0.0, 0.0, 0.0])
    ts, om = [], []
    for i in range(int(t_final / dt)):
        ti = i * dt
        om.append(np.linalg.norm(np.array(F(st, ti)[1]).ravel()))
        ts.append(ti)
        k1 = np.array(k(st, ti)).ravel()
        k2 = np.array(k(st + dt / 2 * k1, ti + dt / 2)).ravel()
        k3 = np.array(k(st + dt / 2 * k2, ti + dt / 2)).ravel()
        k4 = np.array(k(st + dt * k3, ti + dt)).ravel()
        st = st + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.array(ts), np.array(om)


def test_backstepping_error_decays_at_least_at_lyapunov_rate(vehicle):
    """Exact model, no saturation: ||Omega(t)|| <= ||Omega(0)|| exp(-rho t) with rho = min(k1, k2, k3).

    With d = 0, u = U0 and phi = v = w = r = 0, eq. 30 reads V4_dot = -k1 e^2 - k2 alpha^2 - k3 beta^2
    - L d_tilde^2 + e U0 (theta - sin theta); for the small pitch of a 0.2 m step the last term is
    negligible, so eq. 36 holds with mu = 0 and rho = min(k1, k2, k3, L) = k3 = 0.15.
    """
    g = gain_vector("backstepping-ndo")
    rho = min(g[0], g[1], g[2], g[3])
    t, om = _depth_plane_closed_loop(vehicle, e0=-0.2)
    bound = om[0] * np.exp(-rho * t)
    assert np.all(om <= bound * (1 + 1e-6) + 1e-12)
    assert om[-1] < 0.05 * om[0]                 # and it really converges


def test_constant_depth_settles_without_overshoot(vehicle):
    r = simulate(vehicle, R.constant(20.0), SimSettings(t_final=100.0, decimate=5), backend="interpreted")
    m = metrics.compute_metrics(r)
    assert m["overshoot_m"] < 0.01               # the paper's "no overshoot" (a 0.2 mm offset remains)
    assert m["settling_time_s"] is not None and m["settling_time_s"] < 50
    assert m["max_abs_pitch_deg"] < 70           # Assumption 3
    assert m["max_abs_roll_deg"] < 10            # bounded roll despite the propeller torque


def test_ndo_removes_steady_state_error_under_model_error(vehicle):
    out = {}
    for ctrl in ("backstepping-ndo", "backstepping"):
        s = SimSettings(controller=ctrl, t_final=120.0, fq_scale=1.35, gq_scale=0.65, pitch_torque=1.0,
                        decimate=5)
        r = simulate(vehicle, R.constant(20.0), s, backend="interpreted")
        out[ctrl] = abs(metrics.compute_metrics(r)["steady_state_error_m"])
    assert out["backstepping"] > 0.01
    assert out["backstepping-ndo"] < out["backstepping"] / 5


def test_equal_scaling_cancels_at_equilibrium(vehicle):
    """f_q and g_q scaled by the same factor: f_q + g_q x_G = 0 either way (seed-notes)."""
    ss = []
    for scale in (1.0, 1.35):
        s = SimSettings(controller="backstepping", t_final=100.0, fq_scale=scale, gq_scale=scale, decimate=5)
        ss.append(metrics.compute_metrics(simulate(vehicle, R.constant(20.0), s, backend="interpreted"))["steady_state_error_m"])
    assert abs(ss[0] - ss[1]) < 1e-4


def test_actuator_limits_respected(vehicle):
    s = SimSettings(t_final=40.0, x_m_rate_max=0.3)
    r = simulate(vehicle, R.constant(20.0), s, backend="interpreted")
    x_m = r.col("x_m")
    assert x_m.max() <= vehicle["x_m_max"] + 1e-12 and x_m.min() >= vehicle["x_m_min"] - 1e-12
    assert np.max(np.abs(np.diff(x_m))) <= 0.3 * s.dt + 1e-12
    assert r.col("saturated").max() == 1.0       # the paper's gains do saturate on a 20 m step
    # the NDO (eq. 14) is fed the applied x_G, not the command: rebuild F_hat = d_hat - L q from the
    # recorded rows and check its forward-Euler update against both
    L = gain_vector("backstepping-ndo")[3]
    F = r.col("d_hat") - L * r.col("q")
    fq, gq, d_hat = r.col("f_q"), r.col("g_q"), r.col("d_hat")
    x_G_applied = mechanisms.centre_of_gravity(vehicle.params, x_m)[0]
    applied = F[:-1] + s.dt * laws.ndo_rate(fq, gq, x_G_applied, d_hat, L)[:-1]
    commanded = F[:-1] + s.dt * laws.ndo_rate(fq, gq, r.col("x_G_cmd"), d_hat, L)[:-1]
    assert_allclose(F[1:], applied, rtol=1e-9, atol=1e-12)
    assert np.max(np.abs(F[1:] - commanded)) > 1.0


def test_slow_shifter_limit_cycles_with_paper_gains(vehicle):
    """Seed-notes: slower than ~0.15 m/s the paper's gains limit-cycle; a lower k1 restores stability."""
    def late_error(**kw):
        s = SimSettings(t_final=200.0, x_m_rate_max=0.05, decimate=10, **kw)
        r = simulate(vehicle, R.constant(20.0), s, backend="interpreted")
        return np.max(np.abs(r.col("e")[r.t > 150]))
    assert late_error() > 0.3
    assert late_error(gains={"k1": 0.5}) < 0.05


def test_gain_overrides_validated():
    with pytest.raises(InputError, match="unknown gain 'k9'"):
        gain_vector("backstepping-ndo", {"k9": 1.0})
    with pytest.raises(InputError, match="positive"):
        gain_vector("backstepping-ndo", {"k1": -1.0})
    assert gain_vector("backstepping-ndo", {"k1": 2.0})[0] == 2.0


_REF_LINES = ['[[segment]]', 't_start = 0', 't_end = 40', 'kind = "constant"', 'depth = 10', '[[segment]]',
              't_start = 40', 'kind = "cosine"', 'mean = 20', 'amplitude = 5', 'omega = 0.05', 'phase = 0']


def test_mutated_reference_files_load_or_raise_input_error(tmp_path):
    """Random and mutated reference files either load or raise InputError, never anything else."""
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st
    values = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), st.integers(-10**9, 10**9).map(str),
                       st.just('"ramp"'), st.just('["constant"]'), st.just("[1, 2]"), st.just("{a = 1}"),
                       st.just("true"), st.just('"\\u00e9"'))
    path = tmp_path / "ref.toml"

    @settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
    @given(st.lists(st.tuples(st.integers(0, len(_REF_LINES) - 1), st.integers(0, 2), values), max_size=4),
           st.binary(max_size=3))
    def check(mutations, junk):
        lines = list(_REF_LINES)
        for idx, kind, value in mutations:
            if kind == 0 and " = " in lines[idx]:
                lines[idx] = lines[idx].split(" = ")[0] + " = " + value
            elif kind == 1:
                lines[idx] = ""
            else:
                lines.insert(idx, "segment = " + value)
        path.write_bytes("\n".join(lines).encode() + junk)
        try:
            ref = R.load_reference(path)
        except InputError as err:
            assert str(path) in str(err)
        else:
            assert 1 <= len(ref.rows) <= R.MAX_SEGMENTS

    check()


def test_surface_check_is_exact_for_a_cosine_dipping_between_samples():
    """z_d = 5 + 5.001 cos(t): just above the surface at each t = (2k+1) pi, never at the 0.1 s grid points."""
    ref = R.Reference("dip", ((0.0, 5.0, 0.0, 5.001, 1.0, 0.0),))
    R.check_below_surface(ref, 3.0)                      # before the first minimum at pi: fine
    with pytest.raises(InputError, match="above the surface"):
        R.check_below_surface(ref, 1e6)                 # long run: found at once, without a 1e7-point grid


def test_x_m0_default_follows_a_travel_without_zero(vehicle):
    """A travel that excludes 0 (hull CG aft, counterweight forward): the run starts at the nearest end."""
    v = vehicle.replace(l_hx=-0.04, x_m_min=0.05, x_m_max=0.45)
    inp = step_inputs(v, R.constant(5.0), SimSettings(t_final=1.0))
    assert inp["xc0"][1] == 0.05
    with pytest.raises(InputError, match="outside the counterweight travel"):
        step_inputs(v, R.constant(5.0), SimSettings(t_final=1.0, x_m0=0.0))


def test_ndo_step_check_only_where_there_is_an_ndo(vehicle):
    with pytest.raises(InputError, match="L dt"):
        step_inputs(vehicle, R.constant(5.0), SimSettings(gains={"L": 150.0}, t_final=1.0))
    step_inputs(vehicle, R.constant(5.0), SimSettings(controller="backstepping", gains={"L": 150.0}, t_final=1.0))


def test_vehicle_u0_is_the_law_u0(vehicle):
    v = vehicle.replace(U0=1.1)
    g = step_inputs(v, R.constant(5.0), SimSettings(t_final=1.0))["gains"]
    assert g[gains.GAIN_NAMES["backstepping"].index("U0")] == 1.1
    g = step_inputs(v, R.constant(5.0), SimSettings(t_final=1.0, gains={"U0": 1.3}))["gains"]
    assert g[gains.GAIN_NAMES["backstepping"].index("U0")] == 1.3


def test_reference_times_are_bounded(tmp_path):
    p = tmp_path / "long.toml"
    p.write_text('[[segment]]\nt_start = 0\nt_end = 1e12\nkind = "cosine"\nmean = 20\namplitude = 5\n'
                 'omega = 1\nphase = 0\n')
    with pytest.raises(InputError, match="must be between 0 and"):
        R.load_reference(p)


def test_los_smc_reaches_the_sliding_law_on_the_depth_plane(vehicle):
    """LOS + SMC: theta_d = atan(e / Delta) with its rate from eq. 1 (written out here), and on the
    depth-plane model (d = 0, phi = r = 0) the command gives s_dot = -K sat(s / Phi) exactly."""
    p = vehicle.params
    g = gain_vector("los-smc")
    lam, K, Phi, Delta = g[0], g[1], g[2], g[3]
    xs, t = ca.SX.sym("x", 12), ca.SX.sym("t")
    ref = R.composite()
    x_G, _, dg = laws.law("los-smc", laws.LawCall(xs, ca.SX.zeros(4), t, ref.table(), g, [1, 1], p, g_q_min=1e-6))
    fn = ca.Function("l", [xs, t], [x_G, dg["theta_d"], dg["theta_d_dot"], dg["q_d_dot"], dg["beta"],
                                    dg["f_q"], dg["g_q"], dg["z_d"], dg["z_d_dot"]])
    rng = np.random.default_rng(5)
    n_saturated = 0
    for _ in range(100):
        x = np.zeros(12)
        x[IX["z"]], x[IX["theta"]], x[IX["u"]] = rng.uniform(0, 40), rng.uniform(-0.8, 0.8), rng.uniform(0.5, 1.5)
        x[IX["w"]], x[IX["q"]] = rng.uniform(-0.2, 0.2), rng.uniform(-0.5, 0.5)
        ti = rng.uniform(1, 290)
        xg, th_d, th_d_dot, th_d_ddot, s, fq, gq, z_d, z_d_dot = (float(v) for v in fn(x, ti))
        e = x[IX["z"]] - z_d
        z_dot = -x[IX["u"]] * math.sin(x[IX["theta"]]) + x[IX["w"]] * math.cos(x[IX["theta"]])   # eq. 1, phi = 0
        if abs(math.atan(e / Delta)) < g[4]:
            assert_allclose(th_d, math.atan(e / Delta), rtol=1e-12)
            assert_allclose(th_d_dot, (z_dot - z_d_dot) / Delta / (1 + (e / Delta) ** 2), rtol=1e-9, atol=1e-12)
        assert_allclose(s, x[IX["q"]] - th_d_dot + lam * (x[IX["theta"]] - th_d), rtol=1e-12, atol=1e-12)
        s_dot = fq + gq * xg - th_d_ddot + lam * (x[IX["q"]] - th_d_dot)
        assert_allclose(s_dot, -K * max(-1.0, min(1.0, s / Phi)), rtol=1e-9, atol=1e-9)
        n_saturated += abs(s) > Phi
    assert n_saturated > 5                                    # both sides of the boundary layer were tested


# --- reliability (issue 14): huge numbers in reference files ------------------------------------------

_COSINE = ('[[segment]]\nt_start = 0\nkind = "cosine"\nmean = {mean}\namplitude = {amplitude}\n'
           'omega = {omega}\nphase = {phase}\n')


@pytest.mark.parametrize("field,value", [("omega", "1e308"), ("omega", "-1e308"), ("mean", "1" + "0" * 400),
                                         ("phase", "1e308"), ("amplitude", "-" + "9" * 400)])
def test_reference_huge_numbers_are_one_error(tmp_path, field, value):
    vals = {"mean": "22", "amplitude": "1", "omega": "0.02", "phase": "0", field: value}
    path = tmp_path / "ref.toml"
    path.write_text(_COSINE.format(**vals))
    with pytest.raises(InputError) as err:
        R.load_reference(path)
    assert str(path) in str(err.value) and field in str(err.value)


def test_reference_cosine_parameters_load_or_raise_input_error(tmp_path):
    """Any cosine parameters (huge, tiny, integers past the float range) load or raise InputError."""
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st
    num = st.one_of(st.floats(allow_nan=False).map(repr), st.integers(-10**400, 10**400).map(str),
                    st.sampled_from(["1e308", "-1e308", "1e-320", "0", "1e6", "3.14159"]))
    path = tmp_path / "cos.toml"

    @settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
    @given(num, num, num, num)
    def check(mean, amplitude, omega, phase):
        path.write_text(_COSINE.format(mean=mean, amplitude=amplitude, omega=omega, phase=phase))
        try:
            ref = R.load_reference(path)
        except InputError as err:
            assert str(path) in str(err) and "\n" not in str(err)
        else:
            assert np.all(np.isfinite(ref.evaluate(np.linspace(0, 600, 50))))

    check()


# --- reliability (issue 14): an honest finiteness test and a non-finite command as a failure ------------

def test_failure_code_separates_finite_overflowish_states_from_nan():
    from auvdepth.control.closed_loop import FAIL_CODES, state_failure_code
    x, opts = ca.SX.sym("x", 12), ca.SX.sym("opts", len(closed_loop_opts()))
    f = ca.Function("fc", [x, opts], [state_failure_code(x, opts)])
    o = closed_loop_opts()
    big = np.zeros(12)
    big[2] = 1e308                                      # z = 1e308 m: finite, far beyond the depth limit
    assert int(f(big, o)) == 3
    big[2], big[6], big[7] = 10.0, 1e308, 1e308         # finite, inside the envelope (sum would overflow)
    assert int(f(big, o)) == 0
    for bad in (np.nan, np.inf, -np.inf):
        x0 = np.zeros(12)
        x0[6] = bad
        assert FAIL_CODES[int(f(x0, o))] == FAIL_CODES[1]


def closed_loop_opts():
    from auvdepth.control.closed_loop import options_vector
    from auvdepth.model import load_vehicle
    return options_vector(load_vehicle())


@pytest.mark.parametrize("controller,gain", [("backstepping-ndo", "k1"), ("backstepping", "k3"),
                                             ("los-pid", "Kp"), ("pid", "Kp")])
def test_non_finite_command_is_a_failure_code(vehicle, controller, gain):
    """A gain of 1e308 makes the law's output inf/NaN: code 5 at the first step, although fmin/fmax
    clipping would make the applied counterweight finite."""
    from auvdepth.control.closed_loop import FAIL_CODES, FAIL_INDEX, NONFINITE_COMMAND
    from auvdepth.scripts.simulation.settings import SimSettings, step_inputs
    s = SimSettings(controller=controller, t_final=1.0)
    inp = step_inputs(vehicle, R.constant(20.0), s)
    inp["gains"][gains.gain_index(controller, gain)] = 1e308
    inp["x0"][2] = 1.0                                   # a depth error, so the gain multiplies something
    step = closed_loop_step(vehicle, controller)
    _, _, y = step(inp["x0"], inp["xc0"], 0.0, inp["ref"], inp["gains"], inp["unc"], inp["dist"], inp["p"],
                   inp["opts"])
    assert int(y[FAIL_INDEX]) == NONFINITE_COMMAND
    assert "command" in FAIL_CODES[NONFINITE_COMMAND]
