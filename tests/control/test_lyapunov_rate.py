"""Stability analysis of backstepping-ndo-rate: the V_dot identity by AD, conditions R1-R3, the region under the rate limit."""

import json
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest
from auvdepth.control import lyapunov_rate as lr
from auvdepth.control import reference as R
from auvdepth.control.gains import DEFAULT_GAINS, RATE_LAW
from auvdepth.model import STATE_NAMES

IX = {n: i for i, n in enumerate(STATE_NAMES)}
GAINS = dict(DEFAULT_GAINS[RATE_LAW])


def test_vdot_identity_at_random_states_gains_and_weights(vehicle):
    """V_dot by AD along the closed loop equals the hand-derived expression (docs/rate_aware_law.md)."""
    f = lr.rate_lyapunov_function(vehicle)
    rng = np.random.default_rng(11)
    table = R.composite().table()
    n_guard = 0
    for _ in range(300):
        x = np.zeros(12)
        x[IX["z"]] = rng.uniform(0, 40)
        x[IX["phi"]], x[IX["theta"]] = rng.uniform(-0.4, 0.4), rng.uniform(-1.0, 1.0)
        x[IX["u"]], x[IX["v"]], x[IX["w"]] = rng.uniform(0.0, 1.6), rng.uniform(-0.2, 0.2), rng.uniform(-0.3, 0.3)
        x[IX["p"]], x[IX["q"]], x[IX["r"]] = rng.uniform(-0.3, 0.3, 3)
        g = [GAINS[n] * rng.uniform(0.3, 3.0) for n in lr.GAIN_NAMES]
        out = f(x, rng.uniform(0, 300), rng.normal(0, 0.1), rng.normal(0, 0.1), rng.normal(0, 0.1), g,
                rng.uniform(0.5, 500), table)
        V_dot, V_dot_hand, guard = float(out[1]), float(out[2]), float(out[8])
        n_guard += guard > 0.5
        assert V_dot == pytest.approx(V_dot_hand, rel=1e-9, abs=1e-9)
    assert n_guard == 0


def test_vdot_identity_fails_without_the_dropped_term(vehicle):
    """delta_q (the q_dot part of q_d_dot the law drops) is needed: V_dot differs from the rest by gamma beta delta_q."""
    sysm = lr.rate_law_lyapunov(vehicle.params)
    rest = sysm.V_dot_hand - sysm.gamma * sysm.terms["beta"] * sysm.terms["delta_q"]
    fn = ca.Function("f", [sysm.x, sysm.t, sysm.d_tilde, sysm.d, sysm.d_dot, sysm.gains, sysm.gamma, sysm.table],
                     [sysm.V_dot, rest])
    x = np.zeros(12)
    x[IX["z"]], x[IX["theta"]], x[IX["u"]], x[IX["w"]], x[IX["q"]] = 22.0, 0.3, 1.2, 0.2, 0.1
    a, b = (float(v) for v in fn(x, 10.0, 0.0, 0.0, 0.0, [GAINS[n] for n in lr.GAIN_NAMES], 10.0,
                                  R.constant(20).table()))
    assert abs(a - b) > 1e-6 * (1 + abs(a))


def test_conditions_and_decay_rate():
    u_max = 1.25
    rc = lr.rate_conditions(GAINS, u_max)
    assert rc.ok and rc.decay_rate > 0
    # R2: below the smallest admissible gamma the e-alpha block is indefinite at u_max
    gmin = u_max ** 2 / (4 * GAINS["k1"] * GAINS["k2"])
    low = lr.rate_conditions(GAINS, u_max, 0.9 * gmin)
    assert not low.ok and low.decay_rate < 0
    Q, _ = lr.quadratic_form(GAINS, u_max, 0.9 * gmin)
    assert np.linalg.eigvalsh(Q)[0] < 0
    # R3: 4 k3 L <= 1 fails and the beta-d~ block is indefinite
    bad = lr.rate_conditions(dict(GAINS, k3=0.04, L=5.0), u_max)
    assert [c["ok"] for c in bad.conditions] == [True, True, False] and bad.decay_rate < 0


@pytest.mark.slow
def test_check_gains_cli_rate_law_reports_certified_and_sampled_levels():
    r = subprocess.run([sys.executable, "-m", "auvdepth", "check-gains", "--controller", "backstepping-ndo-rate",
                        "--rate", "0.05", "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    reg = out["region"]
    assert 0 < reg["c_cert"] < reg["c_estimate"]
    assert reg["gap"] == pytest.approx(reg["c_estimate"] - reg["c_cert"])
    assert reg["ratio"] == pytest.approx(reg["c_cert"] / reg["c_estimate"]) and reg["ratio"] > 0.5
    assert "branch-and-bound" in reg["certificate"]["method"] and reg["certificate"]["tolerance"] == 0.1
    assert reg["c"] == reg["c_cert"] and reg["step_m"] < reg["step_estimate_m"]
    assert reg["vdot_proven"] and 0 < reg["c_ball"] < reg["c_cert"] / 50 and reg["certificate"]["decay_rate"] > 0
    # issue 22: the violating point at V = 0.081 lies above the certified level
    assert reg["c_cert"] < 0.081
    assert "certificate, shifter 0.05 m/s: c_cert in" in r.stderr        # progress on stderr
    r = subprocess.run([sys.executable, "-m", "auvdepth", "check-gains", "--controller", "backstepping-ndo-rate",
                        "--gains", "k3=0.04"], capture_output=True, text=True)
    assert r.returncode == 1 and "FAILED" in r.stdout
    r = subprocess.run([sys.executable, "-m", "auvdepth", "check-gains", "--controller", "backstepping-ndo-rate",
                        "--variant", "corrected"], capture_output=True, text=True)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    r = subprocess.run([sys.executable, "-m", "auvdepth", "check-gains", "--controller", "backstepping-ndo-rate",
                        "--rate", "-1"], capture_output=True, text=True)
    assert r.returncode == 2 and "--rate" in r.stderr and len(r.stderr.strip().splitlines()) == 1
