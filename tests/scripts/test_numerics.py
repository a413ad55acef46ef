"""Numerics: RK4 step size, agreement with CVODES, RK4 stability margin of the accepted dt (issue 6)."""

import casadi as ca
import numpy as np
import pytest
from auvdepth.control import reference as R
from auvdepth.control.closed_loop import OUTPUT_NAMES
from auvdepth.errors import InputError
from auvdepth.model import plant_ode
from auvdepth.model.dynamics import IX
from auvdepth.model.integrators import MAX_RK4_STEP
from auvdepth.scripts.simulation.open_loop import simulate_open_loop
from auvdepth.scripts.simulation.settings import SimSettings
from auvdepth.scripts.simulation.simulate import simulate
from numpy.testing import assert_allclose

pytestmark = pytest.mark.compiles          # compiles C (generated code or the C driver)



def test_halving_the_rk4_step_changes_the_trajectory_below_1e_7(vehicle):
    """Same control period, RK4 in two sub-steps: pure integration error (stated tolerance 1e-7 m, 1e-6 rad)."""
    a = simulate(vehicle, R.composite(), SimSettings(t_final=60.0), backend="interpreted")
    b = simulate(vehicle, R.composite(), SimSettings(t_final=60.0, substeps=2), backend="interpreted")
    assert np.max(np.abs(a.col("z") - b.col("z"))) < 1e-7
    assert np.max(np.abs(a.col("theta") - b.col("theta"))) < 1e-6


def test_halving_the_control_period_changes_depth_below_1cm(vehicle):
    """Halving dt also samples the controller twice as often (zero-order hold): stated tolerance 1 cm."""
    a = simulate(vehicle, R.composite(), SimSettings(t_final=60.0), backend="interpreted")
    b = simulate(vehicle, R.composite(), SimSettings(t_final=60.0, dt=0.005, decimate=2), backend="interpreted")
    assert_allclose(a.t, b.t)
    assert np.max(np.abs(a.col("z") - b.col("z"))) < 0.01


def test_rk4_matches_cvodes_on_open_loop_plant(vehicle):
    n0, x_m, t_step, t_final = vehicle["n0"], 0.1, 10.0, 60.0
    _t, X, _ = simulate_open_loop(
        vehicle, lambda t: np.column_stack([np.where(t >= t_step, x_m, 0.0), np.full_like(t, n0)]), t_final, 0.01)
    f = plant_ode(vehicle)
    x, u = ca.MX.sym("x", 12), ca.MX.sym("u", 2)
    dae = {"x": x, "p": u, "ode": f(x, u)}
    opts = {"abstol": 1e-12, "reltol": 1e-12}
    seg1 = ca.integrator("I1", "cvodes", dae, 0.0, t_step, opts)
    seg2 = ca.integrator("I2", "cvodes", dae, 0.0, t_final - t_step, opts)
    x10 = seg1(x0=np.zeros(12), p=[0.0, n0])["xf"]
    x60 = np.array(seg2(x0=x10, p=[x_m, n0])["xf"]).ravel()
    k10 = round(t_step / 0.01)
    assert_allclose(X[k10], np.array(x10).ravel(), atol=1e-8)
    assert_allclose(X[-1], x60, rtol=1e-6, atol=1e-7)
    assert X[-1, IX["z"]] > 5                       # the step really made it dive


def test_accepted_step_is_inside_rk4_stability_region(vehicle):
    """At the largest accepted RK4 step, |R(lambda h)| <= 1 for every stable eigenvalue of the plant's
    Jacobian, at trim and at a fast sway/roll state (where quadratic drag makes the fastest modes)."""
    f = plant_ode(vehicle)
    x, u = ca.SX.sym("x", 12), ca.SX.sym("u", 2)
    J = ca.Function("J", [x, u], [ca.jacobian(f(x, u), x)])
    states = [np.r_[np.zeros(6), 1.28, 0, 0, 0, 0, 0],
              np.r_[0, 0, 10, 0.2, -1.0, 0, 1.1, 0.03, 0.1, 0.2, -0.2, -0.1],
              np.r_[0, 0, 10, 0, 0, 0, 1.6, 0.3, 0.3, 0.5, 0.3, 0.3]]
    worst = 0.0
    for xs in states:
        lam = np.linalg.eigvals(np.array(J(xs, [0.2, vehicle["n0"]])))
        z = lam[lam.real < 0] * MAX_RK4_STEP
        amp = np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)
        worst = max(worst, amp.max())
    assert worst < 1.0


def test_too_large_dt_refused_with_substep_hint(vehicle):
    with pytest.raises(InputError, match="substeps"):
        simulate(vehicle, R.constant(5.0), SimSettings(dt=0.2, t_final=10.0), backend="interpreted")
    r = simulate(vehicle, R.constant(5.0), SimSettings(dt=0.1, substeps=2, t_final=10.0), backend="interpreted")
    assert r.fail_code == 0 and abs(r.t[1] - 0.1) < 1e-12


@pytest.mark.parametrize("kw,code,name", [
    (dict(depth_max=3.0), 3, "depth"),
    (dict(x0=(0, 0, 0, 0, 0, 0, 1e300, 0, 0, 0, 0, 0)), 1, "NaN"),
    (dict(buoyancy_offset=400.0), 4, "left the water"),
    (dict(pitch_limit_deg=30.0), 2, "pitch"),
])
def test_envelope_exit_stops_and_reports(vehicle, kw, code, name):
    r = simulate(vehicle, R.constant(20.0), SimSettings(t_final=60.0, **kw), backend="interpreted")
    assert r.fail_code == code
    assert r.t[-1] < 60.0 and r.t[-1] == r.fail_time
    msg = r.failure_message()
    assert name in msg and f"t = {r.fail_time:.2f} s" in msg and "theta=" in msg
    assert r.y[-1, OUTPUT_NAMES.index("fail")] == code


def test_g_q_guard_keeps_command_finite(vehicle):
    """Near |theta| = 90 deg g_q -> 0 (eq. 12): the guard keeps x_G of eq. 26 finite and flags it."""
    from auvdepth.control.closed_loop import closed_loop_step
    from auvdepth.scripts.simulation.settings import step_inputs
    s = SimSettings()
    inp = step_inputs(vehicle, R.constant(20.0), s)
    step = closed_loop_step(vehicle, "backstepping-ndo")
    x = np.zeros(12)
    x[IX["theta"]], x[IX["u"]] = np.radians(89.9), 1.0
    _, _, y = step(x, inp["xc0"], 0.0, inp["ref"], inp["gains"], inp["unc"], inp["dist"], inp["p"], inp["opts"])
    y = np.array(y).ravel()
    assert y[OUTPUT_NAMES.index("guard")] == 1.0
    assert np.isfinite(y[OUTPUT_NAMES.index("x_G_cmd")])
    x[IX["theta"]] = 0.3
    _, _, y = step(x, inp["xc0"], 0.0, inp["ref"], inp["gains"], inp["unc"], inp["dist"], inp["p"], inp["opts"])
    assert np.array(y).ravel()[OUTPUT_NAMES.index("guard")] == 0.0
