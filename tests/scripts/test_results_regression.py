"""Regression tests on the results (issue 12): the committed numbers are those the code produces now.

- the composite RMS error (t >= 60 s) of every controller stays within RMS_RTOL of the value committed in
  ``docs/figures/results.json``, and backstepping beats every baseline on it;
- the committed ``docs/figures/results.json`` equals a fresh ``auvdepth figures`` run (floats to
  FLOAT_RTOL, so that another platform's libm cannot fail it; everything else exactly);
- the generated tables of the README and docs pages (check-gains, Monte Carlo, claims) are exactly the renderings of their
  commands' output (``python -m auvdepth.scripts.readme_numbers --write`` rewrites them).

The fresh figures run takes about 10 s and the Monte Carlo run of the README (1000 runs) about 10-25 s on
the 2-core machine; both are marked ``slow_results`` but stay in the default run, which is what ``.ci/run``
executes (``-m 'not slow_results'`` skips them while iterating).
"""

import json
import math
import pathlib

import pytest
from auvdepth.control import reference as R
from auvdepth.model import load_vehicle
from auvdepth.scripts import readme_numbers
from auvdepth.scripts.cli import main
from auvdepth.scripts.simulation.metrics import compute_metrics
from auvdepth.scripts.simulation.settings import SimSettings
from auvdepth.scripts.simulation.simulate import simulate
from auvdepth.scripts.studies.paper import scenarios as E

pytestmark = pytest.mark.compiles

ROOT = pathlib.Path(__file__).resolve().parents[2]
COMMITTED = ROOT / "docs" / "figures" / "results.json"
#: Composite RMS: relative tolerance against the committed value (any change of model or law moves it more).
RMS_RTOL = 1e-6
#: results.json floats: relative tolerance of the fresh run against the committed file.
FLOAT_RTOL = 1e-9


@pytest.fixture(scope="module")
def committed():
    return json.loads(COMMITTED.read_text())


@pytest.fixture(scope="module")
def composite_rms():
    """Composite RMS error of every figure controller, fresh, each run on its own (not via figures)."""
    v = load_vehicle()
    out = {}
    for c in E.FIGURE_CONTROLLERS:
        r = simulate(v, R.composite(), SimSettings(controller=c, t_final=R.PRESET_T_FINAL["composite"]))
        out[c] = compute_metrics(r)["rms_error_m"]
    return out


def test_composite_rms_of_every_controller_is_the_committed_one(committed, composite_rms):
    rows = {r["controller"]: r["metrics"]["rms_error_m"] for r in committed["runs"] if r["scenario"] == "composite"}
    assert set(rows) == set(composite_rms)
    for c, rms in composite_rms.items():
        assert math.isclose(rms, rows[c], rel_tol=RMS_RTOL), (c, rms, rows[c])


def test_backstepping_beats_every_baseline_on_composite_rms(composite_rms):
    best_proposed = min(composite_rms[c] for c in E.PROPOSED)
    for c in E.BASELINES:
        assert composite_rms["backstepping-ndo"] < composite_rms[c], c
        assert best_proposed < composite_rms[c] / 5, c          # by far, not by a hair


def _same(a, b, path="results"):
    """Assert two JSON values are equal, floats to FLOAT_RTOL; the message names the first difference."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), f"{path}: keys {sorted(set(a) ^ set(b))}"
        for k in a:
            _same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), f"{path}: lengths differ"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and isinstance(b, (int, float)) and not isinstance(b, bool):
        assert math.isclose(a, b, rel_tol=FLOAT_RTOL, abs_tol=1e-15) or (math.isnan(a) and math.isnan(b)), \
            f"{path}: {a!r} != {b!r}"
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


@pytest.mark.slow_results
def test_committed_results_json_equals_a_fresh_figures_run(tmp_path, committed):
    assert main(["figures", "--out", str(tmp_path)]) == 0
    _same(committed, json.loads((tmp_path / "results.json").read_text()))


def test_same_catches_a_changed_number(committed):
    changed = json.loads(json.dumps(committed))
    changed["runs"][0]["metrics"]["rms_error_m"] = (changed["runs"][0]["metrics"]["rms_error_m"] or 0) * 1.001 + 1e-9
    with pytest.raises(AssertionError, match="rms_error_m"):
        _same(committed, changed)


@pytest.mark.slow_results
def test_readme_generated_tables_are_the_commands_output(tmp_path):
    in_pages = readme_numbers.page_blocks()
    rendered = readme_numbers.render_blocks(tmp_path)
    assert set(rendered) <= set(in_pages), "no page holds a generated block"
    for name, body in rendered.items():
        page, text = in_pages[name]
        assert text == body, f"{page}: block '{name}' is stale: run python -m auvdepth.scripts.readme_numbers --write"


def test_committed_region_sweep_checks_ten_million_points_per_speed_without_a_violation(committed):
    """Issue 22: figures' independent check of the certified region (10^7 points per speed, compiled)."""
    sweep = committed["region_sweep"]
    assert not sweep["skipped"] and sweep["n_points"] == 10_000_000 and set(sweep["rates"]) == {"0.05", "0.02"}
    for r in sweep["rates"].values():
        assert r["n_points"] == 10_000_000 and r["n_violations"] == 0 and r["converged"]
        assert 0 < r["c_ball"] < r["c_cert"] < r["c_estimate"]
        assert 0.8 < r["max_rate_use"] < 1 and r["max_vdot_outside_ball"] < 0
