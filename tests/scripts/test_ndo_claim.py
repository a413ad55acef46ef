"""Issue 22: the NDO claim tells a converged run from a limit cycle (a mean alone does not)."""

import json
import subprocess
import sys

import numpy as np
import pytest
from auvdepth.scripts.simulation.metrics import tail_oscillation
from auvdepth.scripts.studies.paper.claims import claim_ndo


class _Run:
    """A run's time and error columns (what tail_oscillation reads)."""

    def __init__(self, t, e):
        self.t, self._e = t, e

    def col(self, name):
        assert name == "e"
        return self._e


def test_tail_oscillation_tells_an_offset_from_a_limit_cycle():
    t = np.arange(0, 300, 0.01)
    offset = tail_oscillation(_Run(t, 0.004 + 1e-4 * np.sin(t)))
    cycle = tail_oscillation(_Run(t, -0.38 + 2.4 * np.sin(2 * np.pi * t / 10)))     # three periods in 30 s
    assert offset["tail_kind"] == "offset" and offset["tail_mean_m"] == pytest.approx(0.004, abs=1e-4)
    assert cycle["tail_kind"] == "oscillation" and cycle["tail_amplitude_m"] == pytest.approx(2.4, rel=1e-3)
    assert cycle["tail_mean_m"] == pytest.approx(-0.38, abs=0.05)


def test_ndo_claim_does_not_call_a_limit_cycle_an_offset():
    m_ndo = {"steady_state_error_m": 0.0036, "tail_kind": "offset"}
    m_no = {"steady_state_error_m": -0.381, "tail_kind": "oscillation", "tail_amplitude_m": 2.41, "tail_mean_m": -0.381}
    v = claim_ndo("run", m_ndo, m_no)
    assert not v["holds"] and "limit cycle of amplitude" in v["measured"]
    v = claim_ndo("run", m_ndo, {**m_no, "tail_kind": "offset"})
    assert v["holds"]                                   # 106x smaller and a real offset: the claim as printed


def _sim(*extra):
    r = subprocess.run([sys.executable, "-m", "auvdepth", "sim", "uncertain", "--controller", "backstepping-ndo-rate",
                        "--rate", "0.05", "--uncertainty", "0.35", "--json", "--no-plot", *extra],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


@pytest.mark.slow
def test_rate_law_with_the_ndo_converges_and_without_it_limit_cycles(tmp_path):
    """The README's NDO line: with the NDO an offset of mm; without it a limit cycle of metres, not an offset."""
    with_ndo = _sim("--out", str(tmp_path))["extra_metrics"]
    without = _sim("--gains", "L=0", "--out", str(tmp_path))["extra_metrics"]
    assert with_ndo["tail_kind"] == "offset" and with_ndo["tail_amplitude_m"] < 0.01
    assert abs(with_ndo["tail_mean_m"]) < 0.01
    assert without["tail_kind"] == "oscillation" and without["tail_amplitude_m"] > 1.0
    assert without["rate_limited_fraction_after_150s"] > 0.5
