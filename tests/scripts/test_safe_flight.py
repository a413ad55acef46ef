"""Issue 21's dive-and-return and straight shifter table (scripts/studies/robustness/safe_flight.py)."""

from __future__ import annotations

import pytest
from auvdepth.scripts.studies.robustness import safe_flight

pytestmark = pytest.mark.compiles


@pytest.fixture(scope="module")
def dives(vehicle):
    out = {sup: safe_flight.dive_and_return(vehicle, 4, supervised=sup) for sup in (True, False)}
    out["no band"] = safe_flight.dive_and_return(vehicle, 4, band_m=0.0)
    return out


def test_the_dive_counts_what_the_supervisor_did(dives):
    on, off = dives[True], dives[False]
    assert on["runs"] == off["runs"] == 4
    # With no band the supervisor acts at the hold at z_min in every run (the noise "rises past" z_min); with the
    # default band it acts less, and off never.
    no_band = dives["no band"]
    assert no_band["runs_where_supervisor_acted"] == 4 and no_band["supervisor_time_s_mean"] > 1.0
    assert on["band_m"] == 0.1 and no_band["band_m"] == 0.0 and off["band_m"] is None
    assert on["supervisor_time_s_mean"] < no_band["supervisor_time_s_mean"]
    assert off["runs_where_supervisor_acted"] == 0 and off["supervisor_time_s_mean"] == 0
    assert on["gains"] == safe_flight.DIVE_GAINS
    assert on["limits"]["roa_fraction"] == safe_flight.DIVE_ROA_FRACTION
    assert on["broached"] == 0 and on["other_failures"] == 0


def test_the_dive_table_renders_each_study(dives):
    text = safe_flight.dive_table_markdown({"a": dives[True], "b": dives[False]})
    rows = text.splitlines()[2:]
    assert len(rows) == 2
    assert rows[0].startswith("| shaped | on (0.1 m) | sensor-designed (h20g) | 0.05 | **0** of 4 |")
    assert rows[1].startswith("| shaped | off |") and rows[1].endswith("| – | – |")
