"""backstepping-ndo-rate (issue 10): the law's form, and each requirement measured on the 6-DOF closed loop.

Every threshold here is the issue's, fixed before the gains were designed; the
numbers themselves are in the README (results on real shifter speeds).
"""

import dataclasses
import json
import math
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest
from auvdepth.control import laws
from auvdepth.control import reference as R
from auvdepth.control.gains import DEFAULT_GAINS, GAIN_NAMES, N_GAINS, RATE_LAW, gain_vector
from auvdepth.errors import InputError
from auvdepth.model import STATE_NAMES
from auvdepth.model.dynamics import kinematics
from auvdepth.scripts.simulation import metrics
from auvdepth.scripts.simulation.batch import run_batch
from auvdepth.scripts.simulation.settings import SimSettings
from auvdepth.scripts.studies.design.command_filtered import FilteredGains
from auvdepth.scripts.studies.design.command_filtered import run as run_command_filtered
from auvdepth.scripts.studies.design.gain_design import PROTOTYPE_GAINS, DesignSettings, design_gains, evaluate_candidates
from auvdepth.scripts.studies.robustness.montecarlo import MonteCarloSpec, run_montecarlo

pytestmark = pytest.mark.compiles          # compiles C (generated code or the C driver)
LAW = RATE_LAW
IX = {n: i for i, n in enumerate(STATE_NAMES)}


def _law_fn(vehicle):
    x, xc, t = ca.SX.sym("x", 12), ca.SX.sym("xc", laws.N_XC), ca.SX.sym("t")
    table, gains = ca.SX.sym("ref", 48), ca.SX.sym("g", N_GAINS)
    x_G, _, diag = laws.law(LAW, laws.LawCall(x, xc, t, table, gains, ca.DM([1, 1]), vehicle.params))
    return ca.Function("f", [x, xc, t, table, gains], [x_G, diag["theta_d"], diag["q_d"], diag["theta_d_dot"],
                                                       diag["d_hat"], diag["alpha"]])


def test_theta_d_is_bounded_and_q_d_has_no_u_e_term(vehicle):
    f = _law_fn(vehicle)
    g = gain_vector(LAW)
    th_max, k1, k2 = g[4], g[0], g[1]
    table = R.constant(20.0).table()
    for e, u in ((500.0, 1.2), (-500.0, 1.2), (0.01, 1.2), (0.01, 0.0)):
        x = np.zeros(12)
        x[IX["z"]], x[IX["u"]], x[IX["theta"]] = 20.0 + e, u, 0.1
        _, theta_d, q_d, theta_d_dot, _, alpha = (float(v) for v in f(x, np.zeros(laws.N_XC), 0.0, table, g))
        assert abs(theta_d) <= th_max * (1 + 1e-12)
        expected = th_max * math.tanh((k1 * e + 0.0) / (max(u, g[5]) * th_max))          # w = 0
        assert theta_d == pytest.approx(expected, rel=1e-12, abs=1e-15)
        # q_d = -k2 alpha + theta_d_dot: nothing proportional to u e (which would be 600 here)
        assert q_d == pytest.approx(-k2 * alpha + theta_d_dot, rel=1e-12, abs=1e-15)
    assert abs(theta_d) < 0.1 * th_max                  # e = 1 cm at rest: u_min keeps theta_d small and finite


def test_theta_d_dot_is_the_derivative_along_the_kinematics(vehicle):
    """theta_d_dot from AD equals a central difference of theta_d along eq. 1 (u_dot = w_dot = 0)."""
    f = _law_fn(vehicle)
    g = gain_vector(LAW)
    table = R.composite().table()
    rng = np.random.default_rng(3)
    kin = ca.Function("k", [s := ca.SX.sym("s", 12)], [kinematics(s)])
    for _ in range(20):
        x = np.zeros(12)
        x[IX["z"]], x[IX["theta"]], x[IX["phi"]] = rng.uniform(0, 30), rng.uniform(-0.6, 0.6), rng.uniform(-0.2, 0.2)
        x[IX["u"]], x[IX["w"]], x[IX["q"]], x[IX["v"]], x[IX["r"]] = rng.uniform(0.6, 1.4), *rng.uniform(-0.2, 0.2, 4)
        t = rng.uniform(0, 45)
        xd = np.zeros(12)
        xd[:6] = np.array(kin(x)).ravel()
        h = 1e-6
        th_p = float(f(x + h * xd, np.zeros(laws.N_XC), t + h, table, g)[1])
        th_m = float(f(x - h * xd, np.zeros(laws.N_XC), t - h, table, g)[1])
        assert float(f(x, np.zeros(laws.N_XC), t, table, g)[3]) == pytest.approx((th_p - th_m) / (2 * h), rel=1e-5, abs=1e-8)


def test_L_zero_switches_the_ndo_off_and_only_for_this_law(vehicle):
    """With L = 0 the observer state stays at F_hat(0) = 0 and d_hat = F_hat + 0 q = 0 (eq. 14) all run long."""
    x0 = tuple(0.2 if n == "q" else 0.0 for n in STATE_NAMES)
    b = run_batch(vehicle, R.constant(5.0), SimSettings(controller=LAW, t_final=20.0, x0=x0, pitch_torque=1.0),
                  gains=[{"L": 0.0}, {}])
    d_hat = [b.result(i).col("d_hat") for i in range(2)]
    assert np.all(d_hat[0] == 0.0)
    assert np.max(np.abs(d_hat[1])) > 1e-3                     # with L > 0 it estimates the torque
    with pytest.raises(InputError):
        gain_vector("backstepping-ndo", {"L": 0.0})
    with pytest.raises(InputError, match="theta_max"):
        gain_vector(LAW, {"theta_max": -1.0})


# ------------------------------------------------------------------------- requirements (issue 10)

@pytest.fixture(scope="module")
def composite_runs(vehicle):
    """Composite from rest, nominal plant, default gains, at 0.05 and 0.02 m/s (one batch)."""
    base = SimSettings(controller=LAW, t_final=300.0)
    runs = [dataclasses.replace(base, x_m_rate_max=r) for r in (0.05, 0.02)]
    b = run_batch(vehicle, R.composite(), runs)
    return {r: b.result(i) for i, r in enumerate((0.05, 0.02))}


@pytest.mark.parametrize("rate,rms_max,emax_max", [(0.05, 0.07, 0.4), (0.02, 0.10, 0.75)])
def test_tracking_on_a_real_shifter(composite_runs, rate, rms_max, emax_max):
    res = composite_runs[rate]
    assert res.fail_code == 0
    m = metrics.compute_metrics(res)
    assert m["rms_error_m"] <= rms_max
    assert m["max_abs_error_m"] <= emax_max


@pytest.mark.parametrize("rate", [0.05, 0.02])
def test_no_limit_cycle(composite_runs, rate):
    assert metrics.rate_limited_fraction(composite_runs[rate], rate, 150.0) < 0.01


def test_paper_law_limit_cycles_at_the_same_speed(vehicle):
    """Why the new law: the paper's law at 0.05 m/s sits on the rate limit and misses by metres."""
    res = run_batch(vehicle, R.composite(), SimSettings(controller="backstepping-ndo", t_final=300.0,
                                                         x_m_rate_max=0.05)).result(0)
    assert metrics.rate_limited_fraction(res, 0.05, 150.0) > 0.5
    assert metrics.compute_metrics(res)["rms_error_m"] > 1.0


def test_dive_20m_at_005(vehicle):
    res = run_batch(vehicle, R.constant(20.0), SimSettings(controller=LAW, t_final=100.0,
                                                            x_m_rate_max=0.05)).result(0)
    m = metrics.compute_metrics(res)
    th_max = math.degrees(DEFAULT_GAINS[LAW]["theta_max"])
    assert m["settling_time_s"] is not None and m["settling_time_s"] <= 55.0
    assert m["overshoot_m"] <= 0.1
    assert m["max_abs_pitch_deg"] <= max(35.0, th_max)


@pytest.mark.parametrize("disturbance", [dict(fq_scale=1.35, gq_scale=0.65), dict(pitch_torque=1.0)])
def test_ndo_still_removes_the_steady_state_error(vehicle, disturbance):
    ref, t_final = R.resolve("uncertain")
    s = SimSettings(controller=LAW, t_final=t_final, x_m_rate_max=0.05, **disturbance)
    b = run_batch(vehicle, ref, s, gains=[{}, {"L": 0.0}])
    with_ndo, without = (metrics.compute_metrics(b.result(i))["steady_state_error_m"] for i in range(2))
    assert abs(without) >= 10 * abs(with_ndo)


def test_montecarlo_1000_at_005(vehicle):
    res = run_montecarlo(vehicle, R.composite(), SimSettings(controller=LAW, t_final=300.0, x_m_rate_max=0.05),
                         MonteCarloSpec(n=1000, seed=1), decimate=500)
    s = res["summary"]
    assert s["failed"] == 0
    assert s["rms_error_m"]["p95"] <= 0.1


def test_default_gains_beat_the_prototype_over_the_design_speeds(vehicle):
    """The design's cost (both speeds) and every term at the slow one, 0.02 m/s, where the prototype limit-cycles.

    The defaults were designed for the law before issue 23's feed-forward and preview; with those, at 0.05 m/s
    the prototype set tracks the composite 6 % better (20.7 against 22.0 mm, docs/rate_aware_law.md section 2),
    so the per-speed claim holds at 0.02 m/s only until the gains are designed again.
    """
    ds = DesignSettings(rates=(0.02, 0.05), n_montecarlo=6)
    designed, proto = evaluate_candidates(vehicle, [{}, dict(PROTOTYPE_GAINS)], ds)
    assert designed["cost"] < proto["cost"]
    d, p = designed["by_rate"]["0.02"], proto["by_rate"]["0.02"]
    assert d["cost"] < p["cost"]
    assert d["composite"]["rms_error_m"] < p["composite"]["rms_error_m"]
    assert d["montecarlo"]["mean_rms_error_m"] < p["montecarlo"]["mean_rms_error_m"]


def test_design_never_worse_than_its_start_and_prints_gains(vehicle):
    ds = DesignSettings(rates=(0.05,), generations=1, population=3, elite=1, n_montecarlo=1, seed=2)
    res = design_gains(vehicle, ds)
    assert res["best"]["cost"] <= res["prototype"]["cost"]
    assert res["evaluated"] == 4
    with pytest.raises(InputError):
        DesignSettings(rates=(0.0,)).validate()


def test_design_gains_cli_output_is_a_gains_argument():
    r = subprocess.run([sys.executable, "-m", "auvdepth", "design-gains", "--rate", "0.05", "--generations", "0",
                        "--montecarlo", "1", "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    gains = dict(kv.split("=") for kv in out["gains_argument"].split(","))
    assert set(gains) == set(GAIN_NAMES[LAW])
    r = subprocess.run([sys.executable, "-m", "auvdepth", "design-gains", "--rate", "fast"], capture_output=True,
                       text=True)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1


def test_command_filtered_alternative_fails_the_dive_requirement(vehicle):
    """Why it was not chosen (docs/rate_aware_law.md, section 5): too slow and too steep on the 20 m dive."""
    m = run_command_filtered(vehicle, FilteredGains(), R.constant(20.0), 100.0, 0.05)
    assert m["settling_time_s"] is None or m["settling_time_s"] > 55.0
    assert m["max_abs_pitch_deg"] > 35.0


def test_sim_json_reports_the_rate_limited_fraction(tmp_path):
    """The limit-cycle measure of the requirements comes out of `auvdepth sim --json` too."""
    r = subprocess.run([sys.executable, "-m", "auvdepth", "sim", "composite", "--rate", "0.05", "--json", "--no-plot",
                        "--out", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    frac = json.loads(r.stdout)["extra_metrics"]["rate_limited_fraction_after_150s"]
    assert frac > 0.5                              # the paper's law on a 0.05 m/s shifter: a limit cycle
