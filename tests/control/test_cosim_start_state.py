"""The autopilot block's state at t = 0, read by the names of ``Block.state_names`` (review mend: the start
state is built by name): the NDO starts at d_hat(0) = 0 on the q it reads first (eq. 14), the applied and the
last command at x_m0, everything else at 0, and the estimator's first-call flag at 1."""

import pytest
from auvdepth.control.cosim_autopilot import AUTOPILOT_STATE, autopilot_block
from auvdepth.control.estimators import EST_STATE_NAMES
from auvdepth.control.gains import RATE_LAW
from auvdepth.control.reference import PRESETS
from auvdepth.scripts.simulation.environment import load_environment
from auvdepth.scripts.studies.design import embed_vectors as recorder

X_M0, Q0 = 0.03, 0.02


def _start(block, **values):
    """The block's start state by name, with ``values`` as the start values of those variables."""
    names = [var.name for var in block.variables]
    v = block.start_vector()
    for name, value in values.items():
        v[names.index(name)] = value
    return dict(zip(block.state_names, block.init(v).full().ravel(), strict=True)), dict(zip(names, v, strict=True))


@pytest.mark.parametrize("controller", ["backstepping-ndo", RATE_LAW])
def test_the_start_state_without_an_estimator(vehicle, controller):
    block = autopilot_block(vehicle, controller, PRESETS["constant"]())
    assert block.state_names == AUTOPILOT_STATE
    s0, v = _start(block, x_m0=X_M0, q=Q0)
    L = v["L"]
    assert s0.pop("F_hat") == pytest.approx(-L * Q0, abs=1e-15)          # d_hat = F_hat + L q = 0 (eq. 14)
    assert s0.pop("x_m_applied") == s0.pop("x_m_last") == X_M0
    assert s0 == dict.fromkeys(s0, 0.0)


def test_the_start_state_with_an_estimator(vehicle):
    est = recorder.embedded_estimator(vehicle, load_environment("realistic"))
    block = autopilot_block(vehicle, RATE_LAW, PRESETS["constant"](), est.name, est.epar)
    assert block.state_names == (*AUTOPILOT_STATE, *EST_STATE_NAMES, "first")
    s0, _ = _start(block, x_m0=X_M0)
    assert s0.pop("first") == 1.0 and s0.pop("x_m_applied") == s0.pop("x_m_last") == X_M0
    s0.pop("F_hat")                                        # from the estimator's first q (its own test's)
    assert s0 == dict.fromkeys(s0, 0.0)
