"""A law defined and registered only here runs everywhere a built-in law runs (issue 19).

Nothing outside this file knows the law: it reaches ``simulate`` on both backends, the batch, the SIMD
lanes and ``sim --help`` through the registry alone (:data:`auvdepth.control.registry.LAWS`).
"""

import contextlib
import io
import json
import math
import re

import casadi as ca
import numpy as np
import pytest
from auvdepth.codegen import library
from auvdepth.control import laws
from auvdepth.control.environment_loop import reads_model_error, states_read
from auvdepth.control.reference import constant
from auvdepth.control.registry import LAWS, Gain, Law, Registry
from auvdepth.errors import InputError
from auvdepth.model import STATE_NAMES
from auvdepth.model.dynamics import IX
from auvdepth.scripts.cli import main
from auvdepth.scripts.simulation.batch import run_batch
from auvdepth.scripts.simulation.settings import SimSettings
from auvdepth.scripts.simulation.simulate import simulate
from auvdepth.scripts.studies.paper.scenarios import scenarios

pytestmark = pytest.mark.compiles

NAME = "test-tanh-pitch"
KP, KD, LOOKAHEAD, THETA_MAX = 0.48, 0.1, 2.0, 1.2


def _tanh_pitch(inputs: laws.LawInputs):
    """Bounded line-of-sight pitch (tanh), then a PD pitch loop on x_G: uses neither f_q, g_q nor the NDO."""
    Kp, Kd, lookahead, th_max = (inputs.gains[i] for i in range(4))
    theta_d = th_max * ca.tanh(inputs.e / (lookahead * th_max))
    alpha = inputs.x[IX["theta"]] - theta_d
    x_G = Kp * alpha + Kd * inputs.x[IX["q"]]
    return x_G, ca.vertcat(0, 0), {"theta_d": theta_d, "alpha": alpha}


def _expected_x_G(x0, z_d):
    """The same law by hand, in NumPy (the cross-check of the generated and interpreted code)."""
    theta_d = THETA_MAX * math.tanh((x0[IX["z"]] - z_d) / (LOOKAHEAD * THETA_MAX))
    return KP * (x0[IX["theta"]] - theta_d) + KD * x0[IX["q"]]


TEST_LAW = Law(NAME, "tanh LOS + PD (a law of the test suite)", "test",
               (Gain("Kp", KP, "m/rad"), Gain("Kd", KD, "m s/rad", zero_ok=True), Gain("lookahead", LOOKAHEAD, "m"),
                Gain("theta_max", THETA_MAX, "rad")),
               _tanh_pitch, style={"color": "k"})

#: Start a few metres above a 20 m target, moving and pitching, so every term of the law is non-zero.
X0 = np.zeros(len(STATE_NAMES))
X0[IX["z"]], X0[IX["u"]], X0[IX["theta"]], X0[IX["q"]] = 18.5, 1.2, 0.05, 0.02


def settings(**change):
    """A run of the test law (settings are validated when built, so only once the law is registered)."""
    return SimSettings(controller=NAME, t_final=20.0, x0=tuple(X0), **change)


@pytest.fixture(scope="module", autouse=True)
def registered():
    LAWS.register(TEST_LAW)
    yield TEST_LAW
    LAWS.unregister(NAME)


@pytest.fixture(scope="module")
def runs(vehicle):
    ref = constant(20.0)
    return {"generated": simulate(vehicle, ref, settings()), "interpreted": simulate(vehicle, ref, settings(), "interpreted")}


def test_both_backends_run_the_law_and_agree(runs):
    gen, interp = runs["generated"], runs["interpreted"]
    assert gen.fail_code == 0 and interp.fail_code == 0
    assert gen.x.shape == interp.x.shape
    np.testing.assert_allclose(gen.x, interp.x, rtol=1e-9, atol=1e-9)
    expected = _expected_x_G(X0, 20.0)
    for r in (gen, interp):
        assert r.col("x_G_cmd")[0] == pytest.approx(expected, rel=1e-12)
        assert r.col("d_hat")[0] == 0.0                      # no NDO: the diagnostic stays at its default


def test_the_law_controls_the_depth(runs):
    """Not some other law: it dives from 18.5 m towards 20 m and differs from the nearest built-in (los-pid)."""
    r = runs["generated"]
    assert abs(r.col("z")[-1] - 20.0) < abs(X0[IX["z"]] - 20.0)
    assert r.col("theta_d")[0] == pytest.approx(THETA_MAX * math.tanh(-1.5 / (LOOKAHEAD * THETA_MAX)), rel=1e-12)


def test_scalar_batch_and_simd_lanes_run_it(vehicle, runs):
    ref = constant(20.0)
    variants = [settings()] + [settings(gains={"Kp": kp}) for kp in (0.3, 0.6, 0.9)]
    scalar = run_batch(vehicle, ref, variants, simd=False)
    np.testing.assert_allclose(scalar.result(0).x, runs["generated"].x, rtol=1e-12, atol=1e-12)
    assert len({round(float(z), 9) for z in scalar.x_final[:, IX["z"]]}) == len(variants)   # the gains reach it
    if not library.simd_supported():
        pytest.skip("CPU without AVX2/FMA: no SIMD lanes")
    lanes = run_batch(vehicle, ref, variants, simd=True)
    assert lanes.simd and not scalar.simd
    np.testing.assert_array_equal(lanes.fail_code, scalar.fail_code)
    scale = np.maximum(np.abs(scalar.x_final), 1.0)
    assert np.max(np.abs(lanes.x_final - scalar.x_final) / scale) < 1e-11      # docs/simd.md's bound


def test_sim_help_lists_every_registered_law():
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as stop:
        main(["sim", "--help"])
    assert stop.value.code == 0
    text = re.sub(r"-\s+", "-", " ".join(out.getvalue().split()))       # argparse wraps lines at hyphens
    for name in LAWS.names():
        assert name in text, name
    assert len(LAWS.names()) == 9 and TEST_LAW.label in text


def test_sim_command_runs_it(tmp_path):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["sim", "constant", "--controller", NAME, "--t-final", "5", "--out", str(tmp_path), "--json"])
    assert code in (0, None)
    record = json.loads(out.getvalue())
    assert record["controller"] == NAME


def test_reads_derived_by_ad(vehicle):
    """The law reads z, theta, q (and no model error); the label of a model-error scenario says so."""
    assert states_read(vehicle, NAME) == ("z", "theta", "q")
    assert not reads_model_error(vehicle, NAME)
    uncertain = next(s for s in scenarios() if (s.fq_scale, s.gq_scale) != (1.0, 1.0))
    assert uncertain.condition(NAME, vehicle).endswith("(not used by this law)")


def test_model_error_label_follows_the_law(vehicle):
    """los-smc and the rate-aware law read f_q, g_q (the label said otherwise before issue 19); the PIDs do not."""
    uncertain = next(s for s in scenarios() if (s.fq_scale, s.gq_scale) != (1.0, 1.0))
    for name in ("backstepping-ndo", "backstepping", "los-smc", "backstepping-ndo-u", "backstepping-ndo-rate"):
        assert "not used" not in uncertain.condition(name, vehicle), name
    for name in ("los-pid", "pid"):
        assert uncertain.condition(name, vehicle).endswith("(not used by this law)"), name


def test_registry_refuses_an_unknown_name_in_one_line_and_a_second_registration():
    with pytest.raises(InputError) as err:
        LAWS.get("mpc")
    message = str(err.value)
    assert "\n" not in message and message.startswith("unknown controller 'mpc'; choose one of ")
    for name in LAWS.names():
        assert name in message
    with pytest.raises(ValueError, match="registered already"):
        LAWS.register(TEST_LAW)


def test_registry_is_generic():
    """The pattern the estimators and heading laws use: any object with a name."""
    estimators = Registry("estimator")
    first = estimators.register(Gain("ndo", 1.0, "-"))
    estimators.register(Gain("ekf", 2.0, "-"))
    assert estimators.names() == ("ndo", "ekf") and estimators.get("ndo") is first
    assert estimators.names(lambda g: g.default > 1) == ("ekf",)
    with pytest.raises(InputError, match="unknown estimator 'ukf'; choose one of ndo, ekf"):
        estimators.get("ukf")


def test_a_law_states_its_gains():
    bs = LAWS.get("backstepping-ndo")
    assert bs.gain_names == ("k1", "k2", "k3", "L", "U0") and bs.defaults["k2"] == 7.5
    assert bs.uses_ndo and bs.carries_ndo and "embed" in bs.supports
    assert not LAWS.get("backstepping").uses_ndo and LAWS.get("backstepping").carries_ndo
    assert LAWS.get("backstepping-ndo-rate").gain("L").zero_ok and not bs.gain("L").zero_ok
    with pytest.raises(ValueError, match="unknown supports"):
        Law("x", "x", "x", (), _tanh_pitch, supports=frozenset({"mpc-export"}))
