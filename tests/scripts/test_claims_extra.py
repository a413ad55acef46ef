"""The verdicts of issue 12's claims, on hand-made signals whose answers are known."""

import math

import numpy as np
from auvdepth.control import reference as R
from auvdepth.model import load_vehicle
from auvdepth.scripts.studies.paper import claims_extra as C
from numpy.testing import assert_allclose


class FakeResult:
    """Just enough of a SimResult: time, named columns and the reference."""

    def __init__(self, t, reference, **cols):
        self.t, self.reference, self._cols = np.asarray(t, float), reference, cols

    def col(self, name):
        return np.asarray(self._cols[name], float)


def test_total_variation():
    assert C.total_variation([0, 1, 0, 2]) == 4.0
    assert C.total_variation(np.ones(10)) == 0.0


def test_segment_convergence_and_verdict():
    t = np.arange(0, 150, 0.5)
    ref = R.composite()                                        # segments start at 0, 50, 100 s
    e = np.where(t < 30, 2.0, 0.0) + np.where((t >= 50) & (t < 62), 0.5, 0.0) + np.where(t >= 100, 0.01, 0)
    segs = C.segment_convergence(FakeResult(t, ref, e=e))
    assert [s["t_start"] for s in segs] == [0.0, 50.0, 100.0]
    assert_allclose([s["settle_s"] for s in segs], [30.0, 12.0, 0.0])
    assert_allclose([s["peak_abs_error_m"] for s in segs], [2.0, 0.5, 0.01])
    v = C.claim_tracking_convergence("r", FakeResult(t, ref, e=e))
    assert not v["holds"] and "t = 0 s: 30 s" in v["verdict"]           # 30 s > 25 s
    e_fast = np.where(t < 20, 2.0, 0.0)
    assert C.claim_tracking_convergence("r", FakeResult(t, ref, e=e_fast))["holds"]
    e_never = np.where(t >= 100, 0.5, 0.0)
    segs = C.segment_convergence(FakeResult(t, ref, e=e_never))
    assert segs[2]["settle_s"] is None


def test_predicted_offset_at_a_constant_depth_is_the_level_flight_pitch():
    """theta_req = atan(w/u), theta_d_dot = q = 0: e = U0 atan(w/u) / (k1 + U0 u / k2)."""
    g = {"k1": 3.0, "k2": 7.5, "U0": 1.28}
    n = 20
    u, w = 1.25, 0.002
    cols = dict(theta=np.full(n, 0.1), u=np.full(n, u), v=np.zeros(n), w=np.full(n, w), q=np.zeros(n),
                phi=np.zeros(n), z_d_dot=np.zeros(n), theta_d_dot=np.zeros(n))
    r = FakeResult(np.arange(n), R.constant(20.0), **cols)
    pred = C.predicted_offset(r, g, np.ones(n, bool))
    assert_allclose(pred, g["U0"] * math.atan(w / u) / (g["k1"] + g["U0"] * u / g["k2"]), rtol=1e-12)
    # the verdict: a measured offset matching the prediction holds, a 3x larger one is not explained
    e_ok = np.full(n, pred[0])
    assert C.claim_offset("r", FakeResult(r.t, r.reference, e=e_ok, **cols), g)["holds"]
    bad = C.claim_offset("r", FakeResult(r.t, r.reference, e=3 * e_ok, **cols), g)
    assert not bad["holds"] and "does not account" in bad["verdict"]


def test_fig10_states_verdict():
    t = np.arange(100.0)
    base = {n: np.sin(t / 10) for n in C.FIG10_STATES}
    near = {n: v * 1.05 for n, v in base.items()}
    far = dict(near, q=base["q"] * 1.5)
    a = FakeResult(t, None, **base)
    assert C.claim_fig10_states("r", a, FakeResult(t, None, **near))["holds"]
    v = C.claim_fig10_states("r", a, FakeResult(t, None, **far))
    assert not v["holds"] and "q" in v["verdict"]


def test_u_vs_U0_verdict():
    good = {"tv_theta_d_rad": 1.0, "tv_x_m_cmd_m": 1.0, "rms_error_m": 0.02, "margins": [0.1, 0.1]}
    worse = {"tv_theta_d_rad": 1.2, "tv_x_m_cmd_m": 1.1, "rms_error_m": 0.02, "margins": [0.1, 0.1]}
    assert C.claim_u_vs_U0("r", {"U0": good, "u": worse})["holds"]
    v = C.claim_u_vs_U0("r", {"U0": worse, "u": good})
    assert not v["holds"] and "not smoother" in v["verdict"]
    unstable = dict(good, margins=[0.1, -0.01])
    assert "eq. 34" in C.claim_u_vs_U0("r", {"U0": unstable, "u": worse})["verdict"]


def test_remark3_verdict():
    eff = {"theta_d_dot": {"max_abs_change": 0.001, "peak": 1.0}, "q_d_dot": {"max_abs_change": 0.01, "peak": 1.0},
           "x_G": {"max_abs_change": 0.0001, "peak": 0.03}, "max_abs_phi_deg": 5.0}
    assert C.claim_remark3("r", eff)["holds"]
    eff["x_G"]["max_abs_change"] = 0.001
    assert not C.claim_remark3("r", eff)["holds"]


def test_counterweight_variant_keeps_total_mass_and_cg():
    v = load_vehicle()
    d0 = v.derived()
    w = C.counterweight_variant(v, 8.0)
    d = w.derived()
    assert w["m_m"] == 8.0
    assert_allclose([d["m"], d["y_G"], d["z_G"], d["x_G"]], [d0["m"], d0["y_G"], d0["z_G"], d0["x_G"]], atol=1e-15)
    rows = [{"m_m_kg": 5.0, "max_abs_pitch_deg": 61.0, "settling_time_s": 40.0, "failure": None},
            {"m_m_kg": 8.0, "max_abs_pitch_deg": 71.0, "settling_time_s": 38.0, "failure": None}]
    v8 = C.claim_pitch_vs_counterweight("r", rows, 5.0)
    assert not v8["holds"] and "m_m = 8 kg" in v8["verdict"]
    assert C.claim_pitch_vs_counterweight("r", rows[:1], 5.0)["holds"]
