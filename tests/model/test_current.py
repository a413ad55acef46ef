"""Ocean current through nu_r = nu - nu_c: zero current is today's model, a uniform one only shifts the drift."""

import casadi as ca
import numpy as np
from auvdepth.model.dynamics import body_current, plant_ode_current, plant_ode_parametric
from auvdepth.model.integrators import rk4


def test_zero_current_is_bit_identical(vehicle):
    f0, f1 = plant_ode_parametric(), plant_ode_current()
    p = np.array(vehicle.vector())
    rng = np.random.default_rng(0)
    for _ in range(200):
        x = rng.normal(size=12) * 0.5
        u = np.array([rng.uniform(-0.2, 0.2), 25.0, rng.uniform(-0.26, 0.26)])
        dist = rng.normal(size=2)
        a = np.array(f0(x, u, p, dist)).ravel()
        b = np.array(f1(x, u, p, dist, np.zeros(3), np.zeros(3))).ravel()
        assert np.array_equal(a, b)


def _integrate(f, x0, u, p, V, shear, T=40.0, h=0.01):
    xs = ca.SX.sym("x", 12)
    step = ca.Function("s", [xs], [rk4(lambda s: f(s, u, p, np.zeros(2), V, shear), xs, h)])
    x, out = ca.DM(x0), [np.array(x0)]
    for _ in range(round(T / h)):
        x = step(x)
        out.append(np.array(x).ravel())
    return np.array(out)


def test_uniform_current_only_shifts_the_earth_frame_drift(vehicle):
    """Same motion relative to the water; positions differ by V_c t."""
    f = plant_ode_current()
    p = np.array(vehicle.vector())
    u = np.array([0.05, vehicle["n0"], 0.0])                     # counterweight forward: pitching down
    V = np.array([0.3, -0.2, 0.05])
    still = _integrate(f, np.zeros(12), u, p, np.zeros(3), np.zeros(3))
    x0 = np.zeros(12)
    x0[6:9] = V                                               # at rest in the water, at psi = 0: nu = J1^T V = V
    moving = _integrate(f, x0, u, p, V, np.zeros(3))
    t = np.arange(len(still)) * 0.01
    assert np.max(np.abs(still[:, 3:6] - moving[:, 3:6])) < 1e-9                     # attitude
    assert np.max(np.abs(still[:, 9:12] - moving[:, 9:12])) < 1e-9                   # rates
    assert np.max(np.abs(moving[:, 0:3] - still[:, 0:3] - np.outer(t, V))) < 1e-8    # drift V t
    nu_c = np.array([np.array(body_current(ca.DM(row), ca.DM(V), ca.DM.zeros(3))[0]).ravel() for row in moving])
    assert np.max(np.abs(moving[:, 6:9] - nu_c - still[:, 6:9])) < 1e-9              # nu_r = still-water nu
    assert np.ptp(still[:, 4]) > 0.1                                                 # the vehicle did manoeuvre


def test_a_current_changes_the_hydrodynamics(vehicle):
    """Not a kinematic shift only: the forces change with the relative velocity."""
    f = plant_ode_current()
    p = np.array(vehicle.vector())
    x = np.zeros(12)
    x[6] = 1.0
    u = np.array([0.0, vehicle["n0"], 0.0])
    a = np.array(f(x, u, p, np.zeros(2), np.zeros(3), np.zeros(3))).ravel()
    b = np.array(f(x, u, p, np.zeros(2), np.array([0.5, 0, 0]), np.zeros(3))).ravel()
    assert b[6] > a[6] + 0.01                                 # less drag through the water: accelerates more
