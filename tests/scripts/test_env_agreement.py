"""The lanes-against-scalar agreement table of docs/simd.md (scripts/studies/speed/env_agreement.py)."""

import numpy as np
import pytest
from auvdepth.scripts.studies.speed import env_agreement


def _study(rms, codes=(0, 0, 0, 0), times=(np.nan,) * 4):
    n = len(rms)
    return {"fail_code": np.array(codes), "fail_time": np.array(times), "rms_error": np.array(rms),
            "max_abs_error": np.ones(n), "max_abs_pitch_deg": np.full(n, 2.0)}


def test_the_comparison_reads_run_by_run_and_as_a_study():
    scalar = _study([1.0, 2.0, 3.0, 4.0])
    lanes = _study([1.0, 2.0, 3.0, 4.4])                       # one run 10 % off; the mean 0.1 off
    r = env_agreement._compare(lanes, scalar)
    assert r["same_codes"] and r["same_times"]
    assert r["rms_error_max_rel"] == pytest.approx(0.1)
    assert r["rms_error_mean_diff_over_std_error"] == pytest.approx(0.1 / (np.std([1.0, 2, 3, 4]) / 2))
    assert r["max_abs_error_max_rel"] == 0.0 and r["max_abs_pitch_deg_mean_diff_over_std_error"] == 0.0
    other = env_agreement._compare(_study([1.0, 2, 3, 4], codes=(0, 0, 4, 0), times=(np.nan, np.nan, 3.0, np.nan)),
                                   scalar)
    assert not other["same_codes"] and not other["same_times"]


@pytest.mark.compiles
def test_backstepping_ndo_agrees_within_the_plain_lanes_bounds(vehicle):
    r = env_agreement.law_agreement(vehicle, ("backstepping-ndo",), runs=3, t_final=65.0)["backstepping-ndo"]   # past the 60 s transient
    assert r["same_codes"] and r["same_times"]
    assert max(r[f"{k}_max_rel"] for k in env_agreement.METRICS) < 1e-9
    assert r["lanes_cpu_s"] > 0 and r["scalar_cpu_s"] > 0
