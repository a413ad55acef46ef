"""Monte Carlo: reproducible from its seed, perturbs what it says, counts failures (issues 5, 6)."""

import json
import subprocess
import sys

import numpy as np
import pytest
from auvdepth.control import reference as R
from auvdepth.errors import InputError
from auvdepth.model import PARAM_NAMES, mechanisms
from auvdepth.scripts.simulation.settings import SimSettings
from auvdepth.scripts.simulation.simulate import simulate
from auvdepth.scripts.studies.robustness.montecarlo import HYDRO_PARAMS, MonteCarloSpec, draw_samples, run_montecarlo
from numpy.testing import assert_allclose, assert_array_equal

pytestmark = pytest.mark.compiles          # compiles C (generated code or the C driver)



def test_samples_reproducible_and_within_spread(vehicle):
    spec = MonteCarloSpec(n=300, seed=7)
    P1, d1, X1 = draw_samples(vehicle, spec)
    P2, d2, X2 = draw_samples(vehicle, spec)
    assert_array_equal(P1, P2)
    assert_array_equal(X1, X2)
    assert_array_equal(d1, d2)
    P3, _, _ = draw_samples(vehicle, MonteCarloSpec(n=300, seed=8))
    assert not np.array_equal(P1, P3)
    nominal = np.array(vehicle.vector())
    for name in HYDRO_PARAMS:
        i = PARAM_NAMES.index(name)
        ratio = P1[:, i] / nominal[i]
        assert ratio.min() >= 0.7 - 1e-12 and ratio.max() <= 1.3 + 1e-12
        assert ratio.max() - ratio.min() > 0.4              # really spread
    # the piston is re-trimmed: B = W for every perturbed plant whose piston stays in the cylinder
    inside = 0
    for row in P1[:40]:
        p = dict(zip(PARAM_NAMES, row))
        B = mechanisms.buoyancy(p, p["x_p"])[0]
        W = mechanisms.mass_and_weight(p)[1]
        if 0 < p["x_p"] < p["l_c"]:
            assert_allclose(B, W, rtol=1e-12)
            inside += 1
        else:                                   # the piston at its end stop: as close to B = W as it gets
            assert p["x_p"] in (0.0, p["l_c"])
    assert inside >= 20


def test_montecarlo_reproducible_and_matches_single_run(vehicle):
    s = SimSettings(t_final=80.0)
    spec = MonteCarloSpec(n=6, seed=3)
    a = run_montecarlo(vehicle, R.constant(10.0), s, spec, chunk=4)
    b = run_montecarlo(vehicle, R.constant(10.0), s, spec, chunk=6)
    assert_array_equal(a["rms_error"], b["rms_error"])
    assert a["summary"] == b["summary"]
    # run 2 redone alone, interpreted: same RMS error after the transient
    P, dist, X0 = draw_samples(vehicle, spec)
    one = SimSettings(t_final=80.0, x0=tuple(X0[2]), plant_params=dict(zip(PARAM_NAMES, P[2])),
                      buoyancy_offset=float(dist[2, 1]))
    r = simulate(vehicle, R.constant(10.0), one, backend="interpreted")
    e = r.col("e")[r.t >= 60.0]
    assert_allclose(a["rms_error"][2], np.sqrt(np.mean(e ** 2)), rtol=1e-9)


def test_diverging_runs_are_counted_not_dropped(vehicle):
    spec = MonteCarloSpec(n=8, seed=1, buoyancy_spread_n=300.0)   # some plants far too buoyant or heavy
    res = run_montecarlo(vehicle, R.constant(20.0), SimSettings(t_final=60.0, depth_max=40.0), spec)
    s = res["summary"]
    assert s["runs"] == 8 and s["completed"] + s["failed"] == 8
    assert s["failed"] >= 1 and sum(s["failures_by_reason"].values()) == s["failed"]
    assert all(np.isfinite(f["time_s"]) and f["time_s"] < 60 for f in s["failures"])
    assert np.all(np.isnan(res["rms_error"][res["fail_code"] != 0]))


def test_spec_validation():
    with pytest.raises(InputError, match="fraction"):
        MonteCarloSpec(hydro_spread=1.5).validate()
    with pytest.raises(InputError, match="number of runs from 1 to"):
        MonteCarloSpec(n=0).validate()


def test_cli_json_and_files(tmp_path):
    r = subprocess.run([sys.executable, "-m", "auvdepth", "montecarlo", "-n", "4", "--seed", "5", "--t-final", "70",
                        "--scenario", "constant", "--json", "--out", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["runs"] == 4 and s["spec"]["seed"] == 5
    assert set(s["rms_error_m"]) == {"p5", "p50", "p95", "max"}
    assert s["rms_error_m"]["p5"] <= s["rms_error_m"]["p50"] <= s["rms_error_m"]["p95"] <= s["rms_error_m"]["max"]
    assert json.loads(open(s["summary_json"]).read())["runs"] == 4
    assert open(s["figure_png"], "rb").read(8) == b"\x89PNG\r\n\x1a\n"
    bad = subprocess.run([sys.executable, "-m", "auvdepth", "montecarlo", "-n", "0", "--out", str(tmp_path)],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1


def test_non_physical_perturbed_plants_refused(vehicle):
    with pytest.raises(InputError, match="not positive definite"):
        draw_samples(vehicle, MonteCarloSpec(n=50, seed=1, cg_spread_m=0.3))


def test_long_runs_not_refused_by_the_single_run_memory_cap(vehicle):
    """A batch checks its own storage: a run too long to store undecimated (2.3 GB) still runs as a
    statistics-only batch, while the same run alone is refused."""
    from auvdepth.scripts.simulation.batch import run_batch

    s = SimSettings(t_final=80000.0)
    with pytest.raises(InputError, match="GB of time series"):
        s.check_storage()
    b = run_batch(vehicle, R.constant(10.0), s, n_runs=1, series=False, stats_from=100.0)
    assert b.fail_code[0] == 0 and b.n_done[0] == s.n_steps
    assert b.stat("e", "absmax")[0] < 0.01
