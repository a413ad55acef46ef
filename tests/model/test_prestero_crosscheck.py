"""External cross-check of the 6-DOF model against Prestero's (2001) combined equations (issue 12).

Prestero writes the REMUS model with combined coefficients (his Table B.1: X_wq, Z_uq, M_uw, ...): each
is the sum of an added-mass (Munk) part and a lift part.  The test below writes those equations out
again, independently of ``auvdepth.model.dynamics``: the rigid-body left side, the hydrostatics with
zero x_G, y_G, x_B offsets (Prestero's vehicle: W = 299 N, B = 306 N, z_G = 19.6 mm), drag, the
combined terms and the propeller, then solves Prestero's mass matrix numerically.  The project's
accelerations must agree with them at random states.  With zero offsets the hydrostatic terms whose
signs Prestero's code gets wrong (x_G, y_G) vanish, so the comparison is sign-for-sign.
"""

import numpy as np
import pytest
from auvdepth.model import load_vehicle, plant_ode
from numpy.testing import assert_allclose

#: Prestero's Table B.1 as printed (remus100-prestero.md), the combined coefficients.
TABLE_B1 = {"X_wq": -35.5, "X_qq": -1.93, "X_vr": 35.5, "X_rr": -1.93, "Y_wp": 35.5, "Y_pq": 1.93,
            "Z_vp": -35.5, "Z_rp": 1.93, "M_vp": -1.93, "M_rp": 4.86, "N_wp": -1.93, "N_pq": -4.86,
            "Z_uw": -28.6, "Z_uq": -5.22, "M_uw": 24.0, "M_uq": -2.00,
            "Y_uv": -28.6, "Y_ur": 5.22, "N_uv": -24.0, "N_ur": -2.00}
G, RHO, W, B, Z_G = 9.81, 1030.0, 299.0, 306.0, 0.0196


@pytest.fixture(scope="module")
def prestero():
    """Prestero's vehicle in the project's file format: counterweight centred with no hull offsets in x
    and y (x_G = y_G = 0), no ballast water (x_B = 0, B = rho g V_fix = 306 N)."""
    v = load_vehicle()
    m = W / G
    m_m = v["m_m"]
    return v.replace(m_h=m - m_m, l_hx=0.0, l_hy=0.0, l_hz=Z_G * m / (m - m_m), x_p=v["l_c"],
                     V_fix=B / (RHO * G), l_fix=0.0, rho=RHO, g=G)


def combined_coefficients(p):
    """Prestero's combined coefficients from the added-mass and lift terms (his eqs. 3.x, Table B.1)."""
    Xu, Yv, Zw, Kp = p["X_udot"], p["Y_vdot"], p["Z_wdot"], p["K_pdot"]
    Yr, Zq, Mq, Nr = p["Y_rdot"], p["Z_qdot"], p["M_qdot"], p["N_rdot"]
    return {"X_wq": Zw, "X_qq": Zq, "X_vr": -Yv, "X_rr": -Yr, "Y_wp": -Zw, "Y_pq": -Zq,
            "Z_vp": Yv, "Z_rp": Yr, "M_vp": -Yr, "M_rp": Kp - Nr, "N_wp": Zq, "N_pq": -(Kp - Mq),
            "Z_uw": p["Z_uwl"] + p["Z_uwf"], "Z_uq": -Xu + p["Z_uqf"],
            "M_uw": -(Zw - Xu) + p["M_uwl"] + p["M_uwf"], "M_uq": -Zq + p["M_uqf"],
            "Y_uv": p["Y_uvl"] + p["Y_uvf"], "Y_ur": Xu + p["Y_urf"],
            "N_uv": -(Xu - Yv) + p["N_uvl"] + p["N_uvf"], "N_ur": Yr + p["N_urf"]}


def prestero_nu_dot(x, n, p):
    """Prestero's combined equations of motion solved for the body accelerations (numerically)."""
    _, _, _, phi, th, _, u, v, w, pp, q, r = x
    c = combined_coefficients(p)
    m = W / G
    sf, cf, st, ct = np.sin(phi), np.cos(phi), np.sin(th), np.cos(th)
    thrust, torque = p["K_T"] * n * abs(n), p["K_Q"] * n * abs(n)
    # M nu_dot = f: rigid body about the CB (x_G = y_G = 0) minus the added mass
    M = np.array([
        [m - p["X_udot"], 0, 0, 0, m * Z_G, 0],
        [0, m - p["Y_vdot"], 0, -m * Z_G, 0, -p["Y_rdot"]],
        [0, 0, m - p["Z_wdot"], 0, -p["Z_qdot"], 0],
        [0, -m * Z_G, 0, p["I_xx"] - p["K_pdot"], 0, 0],
        [m * Z_G, 0, -p["M_wdot"], 0, p["I_yy"] - p["M_qdot"], 0],
        [0, -p["N_vdot"], 0, 0, 0, p["I_zz"] - p["N_rdot"]]])
    rigid = np.array([                    # the velocity terms of the rigid-body side, moved to the right
        m * (-v * r + w * q + Z_G * pp * r),
        m * (-w * pp + u * r + Z_G * q * r),
        m * (-u * q + v * pp - Z_G * (pp**2 + q**2)),
        (p["I_zz"] - p["I_yy"]) * q * r - m * Z_G * (-w * pp + u * r),
        (p["I_xx"] - p["I_zz"]) * r * pp + m * Z_G * (-v * r + w * q),
        (p["I_yy"] - p["I_xx"]) * pp * q])
    hydrostatic = np.array([-(W - B) * st, (W - B) * ct * sf, (W - B) * ct * cf,
                            -Z_G * W * ct * sf, -Z_G * W * st, 0.0])
    drag = np.array([p["X_uu"] * u * abs(u), p["Y_vv"] * v * abs(v) + p["Y_rr"] * r * abs(r),
                     p["Z_ww"] * w * abs(w) + p["Z_qq"] * q * abs(q), p["K_pp"] * pp * abs(pp),
                     p["M_ww"] * w * abs(w) + p["M_qq"] * q * abs(q),
                     p["N_vv"] * v * abs(v) + p["N_rr"] * r * abs(r)])
    combined = np.array([
        c["X_wq"] * w * q + c["X_qq"] * q * q + c["X_vr"] * v * r + c["X_rr"] * r * r,
        c["Y_ur"] * u * r + c["Y_wp"] * w * pp + c["Y_pq"] * pp * q + c["Y_uv"] * u * v,
        c["Z_uq"] * u * q + c["Z_vp"] * v * pp + c["Z_rp"] * r * pp + c["Z_uw"] * u * w,
        0.0,                              # Prestero's roll equation has no Munk terms
        c["M_uq"] * u * q + c["M_vp"] * v * pp + c["M_rp"] * r * pp + c["M_uw"] * u * w,
        c["N_ur"] * u * r + c["N_wp"] * w * pp + c["N_pq"] * pp * q + c["N_uv"] * u * v])
    prop = np.array([thrust, 0, 0, torque, 0, 0])
    return np.linalg.solve(M, hydrostatic + drag + combined + prop - rigid)


def test_table_b1_is_reproduced_by_the_vehicle_file(prestero):
    """The file's split coefficients sum to Table B.1's printed combined values (to its rounding; M_rp and
    N_pq print 4.86 where K_pdot - N_rdot = 4.81)."""
    c = combined_coefficients(prestero.params)
    for name, printed in TABLE_B1.items():
        assert abs(c[name] - printed) < 0.06, (name, c[name], printed)


def test_prestero_vehicle_matches_prestero_combined_equations(prestero):
    p = prestero.params
    d = prestero.derived()
    assert_allclose([d["x_G"], d["y_G"], d["z_G"], d["x_B"], d["W"], d["B"]], [0, 0, Z_G, 0, W, B],
                    atol=1e-12)
    # Prestero's roll row has no Munk terms: the project's (Z_wdot - Y_vdot) w v, ... vanish for his hull
    assert p["Z_wdot"] == p["Y_vdot"] and p["Z_qdot"] == -p["Y_rdot"] and p["M_qdot"] == p["N_rdot"]
    f = plant_ode(prestero)
    rng = np.random.default_rng(12)
    scale = np.array([5, 5, 20, 0.6, 1.0, 3.0, 1.5, 0.3, 0.3, 0.5, 0.5, 0.5])
    for _ in range(200):
        x = rng.uniform(-1, 1, 12) * scale
        n = rng.uniform(-5, 30)
        nu_dot = np.array(f(x, [0.0, n])).ravel()[6:]
        expected = prestero_nu_dot(x, n, p)
        assert_allclose(nu_dot, expected, rtol=1e-11, atol=1e-12 * (1 + np.abs(expected).max()))
    x = np.zeros(12)
    x[6:] = [1.3, 0.1, 0.2, 0.3, 0.2, 0.1]
    assert np.abs(prestero_nu_dot(x, 25.0, p)).min() > 1e-4      # every row is exercised


def test_prestero_form_disagrees_when_a_sign_is_flipped(prestero):
    """The comparison can fail: flipping the sign of one combined term (M_uw) breaks the agreement."""
    p = dict(prestero.params)
    x = np.zeros(12)
    x[6:] = [1.3, 0.0, 0.2, 0.0, 0.1, 0.0]
    good = prestero_nu_dot(x, 25.0, p)
    p["M_uwl"] -= 48.0                                              # M_uw = 24.0 -> -24.0
    bad = prestero_nu_dot(x, 25.0, p)
    project = np.array(plant_ode(prestero)(x, [0.0, 25.0])).ravel()[6:]
    assert_allclose(project, good, rtol=1e-11)
    assert abs(project[4] - bad[4]) > 0.1
