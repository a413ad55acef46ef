"""The rudder of eqs. 3b, 3f (Y_rud, N_rud): Prestero's fin lift, its limits in the vehicle file."""

import math

import casadi as ca
import numpy as np
import pytest
from auvdepth.errors import VehicleError
from auvdepth.model import load_vehicle, parse_vehicle, plant_ode_parametric
from auvdepth.model.dynamics import IX, dynamics_residual, state_derivative, symbolic_parameters
from auvdepth.model.parameters import default_vehicle_path


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle()


def _state(speed):
    x = np.zeros(12)
    x[IX["u"]] = speed
    return x


def test_rudder_force_and_moment_are_prestero_lift(vehicle):
    """The residual's sway and yaw rows change by exactly Y_uudr u^2 delta and N_uudr u^2 delta."""
    x, nd, u = ca.SX.sym("x", 12), ca.SX.sym("nd", 6), ca.SX.sym("u", 3)
    R = ca.Function("R", [x, nd, u], [dynamics_residual(x, nd, u, vehicle.params)])
    xs, delta = _state(1.28), 0.2
    base = np.array(R(xs, np.zeros(6), [0.0, 25.0, 0.0])).ravel()
    turned = np.array(R(xs, np.zeros(6), [0.0, 25.0, delta])).ravel()
    lift = 1.28**2 * delta
    # residual = LHS - RHS: a force on the right-hand side lowers the residual by itself
    assert (base - turned)[1] == pytest.approx(vehicle["Y_uudr"] * lift, rel=1e-12)
    assert (base - turned)[5] == pytest.approx(vehicle["N_uudr"] * lift, rel=1e-12)
    assert np.array_equal(np.delete(base - turned, [1, 5]), np.zeros(4))


def test_positive_rudder_turns_the_bow_to_port(vehicle):
    f = plant_ode_parametric()
    xdot = np.array(f(_state(1.28), [0.0, 25.0, 0.2], vehicle.vector(), [0, 0])).ravel()
    assert xdot[IX["r"]] < -0.1                   # N_uudr < 0: yaw acceleration to port


def _papers_plant():
    """The parametric plant of the paper's two inputs (no rudder term in the graph at all)."""
    x, u, dist = ca.SX.sym("x", 12), ca.SX.sym("u", 2), ca.SX.sym("dist", 2)
    p_sym, p = symbolic_parameters()
    return ca.Function("paper", [x, u, p_sym, dist], [state_derivative(x, u, p, (dist[0], dist[1]))])


def test_rudder_at_zero_is_the_papers_model_to_the_bit(vehicle):
    f2, f3 = _papers_plant(), plant_ode_parametric()
    rng = np.random.default_rng(4)
    for _ in range(50):
        xs = rng.normal(size=12) * 0.3
        xs[IX["u"]] += 1.2
        us = [rng.uniform(-0.2, 0.2), 25.0]
        assert np.array_equal(np.array(f3(xs, [*us, 0.0], vehicle.vector(), [0, 0])), np.array(f2(xs, us, vehicle.vector(), [0, 0])))


def test_vehicle_file_carries_the_rudder_limits(vehicle):
    assert vehicle["delta_r_max"] == pytest.approx(math.radians(15), rel=1e-4)
    assert vehicle["delta_r_rate_max"] == 0.5
    assert (vehicle["Y_uudr"], vehicle["N_uudr"]) == (9.64, -6.15)


def _without_rudder_table() -> str:
    text = default_vehicle_path().read_text()
    return text[:text.index("[rudder]")]


def test_a_file_without_a_rudder_has_none():
    v = parse_vehicle(_without_rudder_table())
    assert (v["Y_uudr"], v["N_uudr"], v["delta_r_max"]) == (0.0, 0.0, 0.0)


@pytest.mark.parametrize(("line", "message"), [
    ("delta_r_max = 1.2", "rudder travel"),
    ("delta_r_rate_max = 0", "rudder rate limit"),
    ("N_uudr = 6.15", "N_uudr <= 0"),
])
def test_bad_rudder_values_are_refused_in_one_line(line, message):
    key = line.split(" =")[0]
    text = default_vehicle_path().read_text()
    start = text.index(f"\n{key} ") + 1
    end = text.index("\n", start)
    with pytest.raises(VehicleError, match=message) as err:
        parse_vehicle(text[:start] + line + text[end:])
    assert "\n" not in str(err.value)
