"""The Lyapunov analysis (eqs. 16-37) checked by the machine, and ``auvdepth check-gains``.

The expected values here are computed in the test from the paper's equations
(numpy), never taken from :mod:`auvdepth.control.lyapunov` itself.
"""

import json
import math

import numpy as np
import pytest
from auvdepth.control import bounds, gain_conditions, reference
from auvdepth.control import lyapunov as ly
from auvdepth.errors import InputError
from auvdepth.model.dynamics import IX
from auvdepth.scripts import cli
from auvdepth.scripts.simulation.settings import SimSettings
from auvdepth.scripts.simulation.simulate import simulate
from auvdepth.scripts.studies.paper import lyapunov_run

pytestmark = pytest.mark.compiles          # compiles C (generated code or the C driver)

N_POINTS = 300



@pytest.fixture(scope="module")
def samples(vehicle):
    """V̇4 by AD at random closed-loop states, with the paper's quantities computed here in numpy."""
    rng = np.random.default_rng(20210108)
    n = N_POINTS
    x = rng.uniform(-0.5, 0.5, (n, 12))
    x[:, IX["z"]] = rng.uniform(0, 40, n)
    x[:, IX["theta"]] = np.radians(rng.uniform(-69, 69, n))          # guard inactive, Assumption 3
    x[:, IX["phi"]] = np.radians(rng.uniform(-60, 60, n))
    x[:, IX["psi"]] = rng.uniform(-math.pi, math.pi, n)
    x[:, IX["u"]] = rng.uniform(0.2, 2.0, n)
    x[: n // 6, IX["phi"]] = 0.0                                      # a φ = 0 subset
    t = rng.uniform(0, 300, n)
    gains = np.column_stack([rng.uniform(0.5, 5, n), rng.uniform(1, 10, n), rng.uniform(0.05, 2, n),
                             rng.uniform(1, 10, n), rng.uniform(1.0, 1.6, n)])
    d_tilde, d, d_dot = rng.normal(size=(3, n))
    ref = reference.composite()                                        # ramps and a cosine: z_d'' and z_d''' != 0
    f = ly.lyapunov_function(vehicle).map(n)
    out = f(x.T, t[None, :], d_tilde[None, :], d[None, :], d_dot[None, :], gains.T,
            np.tile(ref.table()[:, None], (1, n)))
    res = {k: np.array(v).ravel() for k, v in zip(f.name_out(), out)}

    # The paper's quantities, eqs. 16-22, typed here.
    z, th, phi = x[:, IX["z"]], x[:, IX["theta"]], x[:, IX["phi"]]
    u, v, w, q, r = (x[:, IX[s]] for s in ("u", "v", "w", "q", "r"))
    k1, k2, k3, L, U0 = gains.T
    z_d, z_d_dot, z_d_ddot, _ = ref.evaluate(t)
    e = z - z_d                                                                    # eq. 16
    z_dot = -u * np.sin(th) + v * np.cos(th) * np.sin(phi) + w * np.cos(th) * np.cos(phi)   # eq. 9a
    theta_d = (k1 * e - z_d_dot) / U0                                              # eq. 18b
    alpha = th - theta_d                                                           # eq. 18a
    theta_d_dot = (k1 * (z_dot - z_d_dot) - z_d_ddot) / U0                         # d/dt of eq. 18b
    q_d = -k2 * alpha + theta_d_dot + u * e                                        # eq. 22b (θ̇_d)
    beta = q - q_d                                                                 # eq. 22a
    cphi, sphi = np.cos(phi), np.sin(phi)
    p_d = (e * (u * (th - np.sin(th)) + v * np.cos(th) * sphi + w * np.cos(th) * cphi + z_d_dot * (u / U0 - 1))
           + alpha * ((theta_d_dot + u * e) * (cphi - 1) - r * sphi)
           + alpha * beta * (cphi - 1) + beta * d_tilde + d_tilde * d_dot)         # above eq. 31
    eq30 = -(u / U0) * k1 * e ** 2 - k2 * alpha ** 2 - k3 * beta ** 2 - L * d_tilde ** 2 + p_d   # eq. 30
    extra = -k2 * alpha ** 2 * (cphi - 1)
    scale = 1 + np.abs(k1 * e ** 2) + np.abs(k2 * alpha ** 2) + np.abs(k3 * beta ** 2) + np.abs(L * d_tilde ** 2) \
        + np.abs(p_d)
    return dict(res=res, e=e, alpha=alpha, beta=beta, d_tilde=d_tilde, eq30=eq30, extra=extra, scale=scale,
                phi=phi, q=q, r=r, n_phi0=n // 6)


def test_sampled_states_are_inside_the_analysis(samples):
    assert np.all(samples["res"]["guard"] == 0)                      # |g_q| guard inactive at every point


def test_V4_is_half_the_squared_error_vector(samples):
    V4 = 0.5 * (samples["e"] ** 2 + samples["alpha"] ** 2 + samples["beta"] ** 2 + samples["d_tilde"] ** 2)
    np.testing.assert_allclose(samples["res"]["V4"], V4, rtol=1e-10, atol=1e-10)


def test_theta_dot_is_eq_9b(samples):
    # assumed_state_derivative uses the full eq. 1 kinematics, so θ̇ = q cos φ - r sin φ.
    expect = samples["q"] * np.cos(samples["phi"]) - samples["r"] * np.sin(samples["phi"])
    np.testing.assert_allclose(samples["res"]["theta_dot"], expect, rtol=1e-12, atol=1e-12)


def test_V4_dot_equals_eq30_plus_the_dropped_term(samples):
    """AD V̇4 = eq. 30 (p_d as printed) - k2 α² (cos φ - 1), at every random point."""
    err = samples["res"]["V4_dot"] - (samples["eq30"] + samples["extra"])
    assert np.max(np.abs(err) / samples["scale"]) < 1e-9


def test_printed_p_d_misses_exactly_that_term(samples):
    diff = samples["res"]["V4_dot"] - samples["eq30"]
    tol = 1e-9 * samples["scale"]
    np.testing.assert_array_less(np.abs(diff - samples["extra"]), tol)
    # ... and the term is not negligible where φ != 0 (so the printed eq. 30 is wrong there):
    big = (np.abs(samples["phi"]) > 0.2) & (np.abs(samples["alpha"]) > 0.1)
    assert big.sum() > 50
    assert np.all(np.abs(diff[big]) > 1e3 * tol[big])
    # At φ = 0 the printed eq. 30 is exact.
    k = samples["n_phi0"]
    np.testing.assert_array_less(np.abs(diff[:k]), tol[:k])


def test_module_eq30_matches_the_paper(samples):
    np.testing.assert_allclose(samples["res"]["V4_dot_eq30"], samples["eq30"], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(samples["res"]["missing_term"], samples["extra"], rtol=1e-9, atol=1e-12)


# ---- conditions (34), ρ, μ (35), bound (37) -------------------------------------------------

HAND_EPS = [
    {"eps1": 0.2, "eps2": 0.001, "eps3": 0.05, "eps4": 0.001, "eps5": 0.07, "eps6": 0.5},
    {"eps1": 1.0, "eps2": 0.01, "eps3": 0.2, "eps4": 0.01, "eps5": 0.1, "eps6": 0.5},
    {"eps1": 0.15, "eps2": 1e-4, "eps3": 0.04, "eps4": 1e-4, "eps5": 0.06, "eps6": 0.4},
]


def _paper_terms(g, eps, b, variant="printed"):
    """Left forms of eq. 34 and μ of eq. 35, typed from the paper (u = u_min)."""
    e1, e2, e3, e4, e5, e6 = (eps[f"eps{i}"] for i in range(1, 7))
    dphi, umax, umin = b["Delta_phi"], b["u_max"], b["u_min"]
    thm = math.radians(b["theta_max_deg"])
    c2 = (1 - dphi) if variant == "corrected" else 1.0
    rho_terms = [umin / g["U0"] * g["k1"] - 1 / (4 * e1) - e2 * umax * dphi,
                 c2 * g["k2"] - umax * dphi / (4 * e2) - 1 / (4 * e3) - dphi / (4 * e4),
                 g["k3"] - e4 * dphi - e5,
                 g["L"] - 1 / (4 * e5) - 1 / (4 * e6)]
    delta_e = umax * (thm - math.sin(thm)) + b["Delta_v"] + b["Delta_w"] + b["Delta_zd"]
    mu = e1 * delta_e ** 2 + e3 * (b["Delta_theta_d_dot"] * dphi + b["Delta_r"]) ** 2 + e6 * b["Delta_d"] ** 2
    return rho_terms, mu


PAPER_GAINS = {"k1": 3.0, "k2": 7.5, "k3": 0.15, "L": 5.0, "U0": 1.28}


def test_given_eps_reproduce_eqs_34_35_37():
    b = bounds.default_bounds()
    for eps in HAND_EPS:
        gc = gain_conditions.analyse(PAPER_GAINS, eps, b)
        rho_terms, mu = _paper_terms(PAPER_GAINS, eps, b)
        np.testing.assert_allclose([c.rho_term for c in gc.conditions], rho_terms, rtol=1e-12)
        assert gc.rho == pytest.approx(min(rho_terms), rel=1e-12)
        assert gc.mu == pytest.approx(mu, rel=1e-12)
        assert gc.ultimate_bound == pytest.approx(math.sqrt(mu / min(rho_terms)), rel=1e-12)
        assert not gc.eps_optimised


def test_optimised_eps_give_the_tightest_bound():
    b = bounds.default_bounds()
    best = gain_conditions.analyse(PAPER_GAINS, None, b)
    assert best.eps_optimised and best.solver["success"] and best.solver["feasible"]
    assert best.ok and best.ultimate_bound is not None
    # no larger than hand-picked feasible eps ...
    for eps in HAND_EPS:
        rho_terms, mu = _paper_terms(PAPER_GAINS, eps, b)
        assert min(rho_terms) > 0, eps                               # hand-picked ones are feasible
        assert best.ultimate_bound <= math.sqrt(mu / min(rho_terms)) + 1e-9
    # ... nor than any feasible one of a random log-uniform search around the optimum.
    rng = np.random.default_rng(7)
    n_feasible = 0
    for _ in range(2000):
        eps = {k: best.eps[k] * math.exp(rng.uniform(-1.5, 1.5)) for k in gain_conditions.EPS_NAMES}
        rho_terms, mu = _paper_terms(PAPER_GAINS, eps, b)
        if min(rho_terms) > 0:
            n_feasible += 1
            assert best.ultimate_bound <= math.sqrt(mu / min(rho_terms)) * (1 + 1e-7)
    assert n_feasible > 20


def test_partly_fixed_eps_stay_fixed():
    gc = gain_conditions.analyse(PAPER_GAINS, {"eps1": 0.3, "eps5": 0.08})
    assert gc.eps["eps1"] == 0.3 and gc.eps["eps5"] == 0.08
    assert gc.solver["success"]
    assert gc.ultimate_bound >= gain_conditions.analyse(PAPER_GAINS).ultimate_bound - 1e-9


def test_lowering_k3_below_eps4_dphi_plus_eps5_fails_condition_3():
    b = bounds.default_bounds()
    eps = HAND_EPS[0]
    threshold = eps["eps4"] * b["Delta_phi"] + eps["eps5"]
    above = gain_conditions.check_conditions(dict(PAPER_GAINS, k3=1.1 * threshold), eps, b)[2]
    below = gain_conditions.check_conditions(dict(PAPER_GAINS, k3=0.9 * threshold), eps, b)[2]
    assert above["ok"] and above.margin == pytest.approx(0.1 * threshold, rel=1e-9)
    assert not below["ok"] and below.margin == pytest.approx(-0.1 * threshold, rel=1e-9)
    assert below.rhs == pytest.approx(threshold, rel=1e-12) and "(34.3)" in below.name
    gc = gain_conditions.analyse(dict(PAPER_GAINS, k3=0.9 * threshold), eps, b)
    assert gc.rho < 0 and gc.ultimate_bound is None and not gc.ok


def test_no_eps_exists_when_k3_L_is_below_a_quarter():
    # Conditions 3 and 4 need eps5 < k3 and 1/(4 eps5) < L: impossible for k3 L < 1/4.
    conds = gain_conditions.check_conditions(dict(PAPER_GAINS, k3=0.04, L=5.0))
    assert [c.ok for c in conds][2:] == [False, False]
    assert gain_conditions.analyse(dict(PAPER_GAINS, k3=0.04)).solver["feasible"] is False
    assert all(c.ok for c in gain_conditions.check_conditions(dict(PAPER_GAINS, k3=0.06, L=5.0)))


def test_corrected_variant_scales_condition_2():
    b = dict(bounds.default_bounds(), Delta_phi=0.3)
    eps = HAND_EPS[1]
    printed = gain_conditions.check_conditions(PAPER_GAINS, eps, b, "printed")[1]
    corrected = gain_conditions.check_conditions(PAPER_GAINS, eps, b, "corrected")[1]
    assert corrected.rhs == pytest.approx(printed.rhs / (1 - 0.3), rel=1e-12)
    rt, _ = _paper_terms(PAPER_GAINS, eps, b, "corrected")
    assert corrected.rho_term == pytest.approx(rt[1], rel=1e-12)
    # a k2 between the two thresholds passes as printed and fails corrected
    k2 = 0.5 * (printed.rhs + corrected.rhs)
    assert gain_conditions.check_conditions(dict(PAPER_GAINS, k2=k2), eps, b, "printed")[1].ok
    assert not gain_conditions.check_conditions(dict(PAPER_GAINS, k2=k2), eps, b, "corrected")[1].ok


def test_condition_1_uses_u_min():
    b = bounds.default_bounds()
    eps = HAND_EPS[0]
    c1 = gain_conditions.check_conditions(PAPER_GAINS, eps, b)[0]
    assert c1.rhs == pytest.approx((1 / (4 * eps["eps1"]) + eps["eps2"] * b["u_max"] * b["Delta_phi"])
                                   * PAPER_GAINS["U0"] / b["u_min"], rel=1e-12)
    c1_zero = gain_conditions.check_conditions(PAPER_GAINS, eps, dict(b, u_min=0.0))[0]
    assert not c1_zero.ok and c1_zero.as_dict()["rhs"] is None       # u = 0: no k1 satisfies it


@pytest.mark.parametrize("change, needle", [
    ({"Delta_x": 1.0}, "Delta_x"),
    ({"Delta_d": None}, "missing key(s) Delta_d"),
    ({"u_min": "fast"}, "'u_min' must be a finite number"),
    ({"u_max": True}, "'u_max' must be a finite number"),
    ({"Delta_r": -1.0}, "'Delta_r'"),
    ({"u_min": 2.0}, "'u_min'"),
    ({"theta_max_deg": 95.0}, "'theta_max_deg'"),
])
def test_bounds_validation_names_the_key(change, needle):
    b = dict(bounds.default_bounds())
    for k, v in change.items():
        if v is None:
            del b[k]
        else:
            b[k] = v
    with pytest.raises(InputError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        bounds.validate_bounds(b, "f.toml")


# ---- CLI ------------------------------------------------------------------------------------

def _cli(capsys, *args):
    code = cli.main(["check-gains", *args])
    out = capsys.readouterr()
    return code, out.out, out.err


def _strict_json(text):
    def bad(c):
        raise ValueError(f"non-standard JSON constant {c}")
    return json.loads(text, parse_constant=bad)


def test_cli_json_schema(capsys):
    code, out, _ = _cli(capsys, "--json")
    assert code == 0
    d = _strict_json(out)
    assert {"conditions", "eps", "bounds", "rho", "mu", "ultimate_bound"} <= set(d)
    assert len(d["conditions"]) == 4
    for c in d["conditions"]:
        assert {"name", "lhs", "rhs", "margin", "ok"} <= set(c)
        assert c["ok"] is True and c["margin"] > 0
    assert set(d["eps"]) == set(gain_conditions.EPS_NAMES) and set(d["bounds"]) == set(bounds.BOUND_NAMES)
    assert d["ultimate_bound"] == pytest.approx(math.sqrt(d["mu"] / d["rho"]), rel=1e-12)


def test_cli_failing_gains_exit_1_and_name_the_condition(capsys):
    code, out, _ = _cli(capsys, "--gains", "k3=0.04")
    assert code == 1
    assert "FAILED" in out and "(34.3) k3 > eps4 Delta_phi + eps5" in out.split("FAILED")[1]
    code, out, _ = _cli(capsys, "--gains", "k3=0.04", "--json")
    assert code == 1 and _strict_json(out)["ultimate_bound"] is None


@pytest.mark.parametrize("body, needle", [
    ('Delta_v = "a"\n', "'Delta_v' must be a finite number"),
    ("Delta_v = [\n", "TOML syntax error"),
    ("speed = 1.0\n", "unknown key(s) 'speed'"),
])
def test_cli_malformed_bounds_exit_2(capsys, tmp_path, body, needle):
    f = tmp_path / "b.toml"
    f.write_text(body)
    code, out, err = _cli(capsys, "--bounds", str(f))
    assert code == 2 and out == ""
    assert needle in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_cli_bounds_file_roundtrip(capsys, tmp_path):
    b = dict(bounds.default_bounds(), Delta_d=0.5)
    f = tmp_path / "b.toml"
    f.write_text("".join(f"{k} = {v!r}\n" for k, v in b.items()))
    code, out, _ = _cli(capsys, "--bounds", str(f), "--json", "--eps", ",".join(f"{k}={v}" for k, v in
                                                                               HAND_EPS[0].items()))
    d = _strict_json(out)
    _, mu = _paper_terms(PAPER_GAINS, HAND_EPS[0], b)
    assert code == 0 and d["bounds"]["Delta_d"] == 0.5 and d["mu"] == pytest.approx(mu, rel=1e-12)


# ---- along a run ----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def short_run(vehicle):
    s = SimSettings(t_final=40.0)
    result = simulate(vehicle, reference.constant(20.0), s, backend="interpreted")
    return result, lyapunov_run.check_run(result, vehicle, t_from=30.0)


def test_run_sups_are_the_measured_sups(short_run):
    result, rc = short_run
    c, win = result.col, result.t >= 30.0
    b = rc.gains.bounds
    assert all(math.isfinite(v) for v in b.values())
    th, phi = c("theta")[win], c("phi")[win]
    assert b["Delta_w"] == pytest.approx(np.max(np.abs(c("w")[win] * np.cos(th) * np.cos(phi))), rel=1e-12)
    assert b["Delta_phi"] == pytest.approx(np.max(1 - np.cos(phi)), rel=1e-12)
    assert b["u_min"] == pytest.approx(np.min(c("u")[win])) and b["u_max"] == pytest.approx(np.max(c("u")[win]))
    assert b["Delta_zd"] == 0.0                                       # constant reference
    # θ̇_d by AD (the law's, recorded) agrees with finite differences of the recorded θ_d.
    fd = np.diff(c("theta_d")) / np.diff(result.t)
    ad = c("theta_d_dot")
    mid = 0.5 * (ad[1:] + ad[:-1])
    assert np.max(np.abs(fd - mid)) < 1e-3 * (1 + np.max(np.abs(ad)))
    assert b["Delta_theta_d_dot"] == pytest.approx(np.max(np.abs(ad[win])), rel=1e-12)


def test_run_eq37_margin(short_run):
    result, rc = short_run
    c = result.col
    win = result.t >= 30.0
    omega = np.sqrt(c("e") ** 2 + c("alpha") ** 2 + c("beta") ** 2 + (c("d") - c("d_hat")) ** 2)[win]
    tw = result.t[win]
    margin = omega[0] * np.exp(-rc.gains.rho * (tw - tw[0])) + math.sqrt(rc.gains.mu / rc.gains.rho) - omega
    assert rc.eq37["worst_margin"] == pytest.approx(margin.min(), rel=1e-9, abs=1e-12)
    assert rc.eq37["holds"] == bool(margin.min() >= 0)
    # the transient before the window violates Assumption 4 (u starts at 0): reported, not hidden
    a4 = next(a for a in rc.assumptions if a["name"].startswith("Assumption 4"))
    assert a4["fraction_window"] == 0.0
    assert a4["fraction_run"] == pytest.approx(np.mean(c("u") < rc.gains.bounds["u_min"]), abs=1e-12)
    assert a4["fraction_run"] > 0.2


def test_reference_kinks_of_the_composite():
    kinks = lyapunov_run.reference_kinks(reference.composite())
    assert [k["t"] for k in kinks] == [50.0, 100.0]                  # ż_d jumps 0.3 -> -0.2 -> 0
    assert kinks[1]["jumps"] == ["z_d_dot", "z_d_ddot"]
    assert lyapunov_run.reference_kinks(reference.constant(5.0)) == []


def test_cli_from_run_json(capsys):
    code, out, _ = _cli(capsys, "--from-run", "constant", "--t-final", "35", "--interpreted", "--json")
    d = _strict_json(out)
    fr = d["from_run"]
    passed = all(c["ok"] for c in d["conditions"]) and fr["eq37"]["holds"]
    assert code == (0 if passed else 1)
    assert d["verdict"] == "pass" if passed else d["verdict"].startswith("failed")
    assert fr["backend"] == "interpreted" and fr["t_from"] == 30.0
    assert all(v is not None and math.isfinite(v) for v in d["bounds"].values())
    assert math.isfinite(fr["eq37"]["worst_margin"])


def test_cli_run_options_need_from_run(capsys):
    code, _, err = _cli(capsys, "--t-final", "10")
    assert code == 2 and "--from-run" in err
