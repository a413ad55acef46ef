"""The committed bound record (issue 23): fresh for today's model, beaten by no registered law, read by the study.

The record (scripts/studies/optimal/bound_record.json) is written by ``auvdepth bound ... --record``; ten
solves take one to two hours, so the fast tests read it and the slow one re-solves its cheapest entry.
"""

import copy
import json
import subprocess
import sys

import pytest
from auvdepth.control.optimal_bound import BoundGrid
from auvdepth.control.reference import composite, constant, resolve
from auvdepth.control.registry import LAWS
from auvdepth.model import parse_vehicle
from auvdepth.scripts.cli.cmd_figures import bound_ratio_line
from auvdepth.scripts.readme_numbers import bound_ratio_table, bound_summary
from auvdepth.scripts.simulation.batch import run_batch
from auvdepth.scripts.simulation.metrics import compute_metrics
from auvdepth.scripts.simulation.settings import SimSettings, initial_counterweight
from auvdepth.scripts.studies.optimal import bound_study, records
from auvdepth.scripts.studies.optimal.bound import solve_bound

#: What the record must hold: (reference, horizon s) -> speeds, m/s.
EXPECTED = {("composite", 300.0): bound_study.BOUND_SPEEDS, ("constant", 100.0): bound_study.BOUND_SPEEDS}
#: The cheap entry the slow test re-solves: composite over 120 s (the kink at 100 s) at 0.1 m/s.
CHEAP = ("composite", 120.0, 0.1)


@pytest.fixture(scope="module")
def committed():
    return records.load_records()


def test_record_holds_every_speed_verified_and_fresh(vehicle, committed):
    """Every entry was solved for today's model, vehicle, reference and grid (its fingerprint), and verified."""
    x_m0 = initial_counterweight(vehicle, None)
    for (name, t_final), speeds in EXPECTED.items():
        ref = resolve(name)[0]
        for rate in speeds:
            entry = records.find_record(committed, name, rate, t_final)
            assert entry is not None, f"no record of {name} over {t_final:g} s at {rate:g} m/s"
            assert entry["verdict"] == "verified" and entry["converged"]
            assert entry["replay_disagreement"] <= 0.01 or entry["bound_rms_m"] < 1e-6
            records.check_fresh(entry, vehicle, ref, x_m0)          # raises StaleRecord when the model moved
    assert records.find_record(committed, CHEAP[0], CHEAP[2], CHEAP[1]) is not None


def test_a_changed_vehicle_or_problem_makes_the_record_stale(vehicle, committed):
    entry = records.find_record(committed, "composite", 0.05, 300.0)
    x_m0 = initial_counterweight(vehicle, None)
    heavier = parse_vehicle(vehicle.source.read_text().replace("m_h = 25.4791", "m_h = 25.5"), vehicle.source)
    assert heavier["m_h"] == 25.5
    with pytest.raises(records.StaleRecord, match="re-solve"):
        records.check_fresh(entry, heavier, composite(), x_m0)
    with pytest.raises(records.StaleRecord):
        records.check_fresh(entry, vehicle, constant(20.0), x_m0)
    with pytest.raises(records.StaleRecord):
        records.check_fresh(dict(entry, rate_m_s=0.04), vehicle, composite(), x_m0)
    with pytest.raises(records.StaleRecord):
        records.check_fresh(dict(entry, grid=dict(entry["grid"], interval_s=0.25)), vehicle, composite(), x_m0)


def test_no_registered_law_beats_the_recorded_bound(vehicle, committed):
    """On the composite at every recorded speed, for every law registered now (a new one, e.g. nmpc, included)."""
    speeds = bound_study.BOUND_SPEEDS
    bounds = [records.find_record(committed, "composite", r, 300.0)["bound_rms_m"] for r in speeds]
    assert min(bounds) > 1e-4                                        # a real floor, not ~0 like the dive's
    checked = set()
    for c in LAWS.names():
        batch = run_batch(vehicle, composite(), [SimSettings(controller=c, t_final=300.0, x_m_rate_max=r)
                                                 for r in speeds])
        for i, (rate, bound) in enumerate(zip(speeds, bounds, strict=True)):
            run = batch.result(i)
            if run.fail_code:
                continue                                             # a stopped run beats nothing
            rms = compute_metrics(run)["rms_error_m"]
            assert rms >= bound, f"{c} at {rate:g} m/s: {rms:.4g} m < the bound {bound:.4g} m"
            checked.add(c)
    assert checked == set(LAWS.names())                              # every law ran at some speed


def test_study_reads_the_record_and_reports_missing_and_stale(vehicle, committed, tmp_path):
    path = tmp_path / "record.json"
    keep = [e for e in committed if e["reference"] == "composite" and e["rate_m_s"] == 0.05]
    stale = copy.deepcopy(keep[0])
    stale.update(reference="constant", grid=dict(stale["grid"], t_final_s=100.0))  # right key, wrong problem
    records.merge_records(path, [*keep, stale])
    study = bound_study.run_bound_study(vehicle, quick=True, record_path=path, controllers=("backstepping-ndo-rate",))
    comp = next(b for b in study.bounds if b["scenario"] == "composite")
    dive = next(b for b in study.bounds if b["scenario"] == "dive20")
    assert comp["bound_rms_m"] == keep[0]["bound_rms_m"]
    assert "re-solve" in dive["missing"]
    row = next(r for r in study.rows if r["scenario"] == "composite")
    assert row["ratio_to_bound"] == pytest.approx(row["rms_error_m"] / keep[0]["bound_rms_m"], rel=1e-12)
    assert next(r for r in study.rows if r["scenario"] == "dive20")["ratio_to_bound"] is None
    md = "\n".join(bound_study.bound_study_markdown(study))
    assert "missing" in md and f"({row['ratio_to_bound']:.3g}×)" in md
    assert bound_study.bound_study_dict(study)["bounds"] == study.bounds


def test_merge_replaces_the_same_key_and_keeps_the_others(tmp_path, committed):
    path = tmp_path / "r.json"
    a, b = (copy.deepcopy(records.find_record(committed, "composite", r, 300.0)) for r in (0.05, 0.02))
    records.merge_records(path, [a, b])
    records.merge_records(path, [dict(a, bound_rms_m=1.0)])
    got = records.load_records(path)
    assert len(got) == 2
    assert records.find_record(got, "composite", 0.05, 300.0)["bound_rms_m"] == 1.0
    assert records.find_record(got, "composite", 0.02, 300.0)["bound_rms_m"] == b["bound_rms_m"]
    path.write_text(json.dumps({"schema": 99, "records": []}))
    with pytest.raises(records.StaleRecord, match="schema"):
        records.load_records(path)


@pytest.mark.parametrize("where,needle", [("nodir/r.json", "folder does not exist"), ("bad.json", "not a bound record")])
def test_bad_record_file_is_one_line_before_any_solve(tmp_path, where, needle):
    (tmp_path / "bad.json").write_text("{not json")
    r = subprocess.run([sys.executable, "-m", "auvdepth", "bound", "constant", "--rate", "0.05", "--record",
                        str(tmp_path / where), "--out", str(tmp_path / "out")], capture_output=True, text=True)
    assert r.returncode == 2
    assert needle in r.stderr and len(r.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_resolving_the_cheap_entry_gives_the_record(vehicle, committed):
    """Re-solve the record's cheapest entry now: the same bound within 1 % (a warm start from today's law)."""
    name, t_final, rate = CHEAP
    entry = records.find_record(committed, name, rate, t_final)
    ref = resolve(name)[0]
    result = solve_bound(vehicle, ref, rate, BoundGrid(t_final))
    assert result.verified
    assert result.replay.rms_m == pytest.approx(entry["bound_rms_m"], rel=0.01)
    assert result.replay.max_abs_m == pytest.approx(entry["bound_max_abs_m"], rel=0.02)


def test_figures_prints_the_rate_laws_ratio_at_every_speed():
    """``auvdepth figures``' line: a ratio per speed, and says so where the record is missing or the bound ~0."""
    study = {"speeds_m_s": [0.02, 0.05, 0.5], "record": "bound_record.json",
             "bounds": [{"scenario": "composite", "rate_m_s": 0.02, "bound_rms_m": 2.26e-3},
                        {"scenario": "composite", "rate_m_s": 0.05, "bound_rms_m": 1.52e-3},
                        {"scenario": "composite", "rate_m_s": 0.5, "missing": "no record"},
                        *({"scenario": "dive20", "rate_m_s": r, "bound_rms_m": 2.4e-7} for r in (0.02, 0.05, 0.5))],
             "rows": [{"scenario": s, "controller": "backstepping-ndo-rate", "rate_m_s": r, "rms_error_m": rms,
                       "ratio_to_bound": ratio}
                      for s, r, rms, ratio in (("composite", 0.02, 0.0265, 11.72), ("composite", 0.05, 0.022, 14.47),
                                               ("composite", 0.5, 0.02, None), ("dive20", 0.02, 1.3e-3, None),
                                               ("dive20", 0.05, 1.3e-3, None), ("dive20", 0.5, 1.3e-3, None))]}
    line = bound_ratio_line(study)
    assert "0.02 m/s 11.7x" in line and "0.05 m/s 14.5x" in line and "0.5 m/s no bound record" in line
    assert bound_ratio_line(None).endswith("not compared")
    table = bound_ratio_table({"bound_study": study})
    assert "(**14.5×**)" in table and "no record" in table and "| 20 m dive: bound RMS | 0.00024 mm" in table


def test_the_readmes_bound_sentence_states_the_rate_law_and_nmpc_against_the_bound():
    """The README's generated sentence (issue 23: the rate law's ratio "stated in the README", whatever it is)."""
    rows = [{"scenario": "composite", "controller": law, "rate_m_s": r, "failure": failure, "rms_error_m": 0.0,
             "ratio_to_bound": ratio}
            for law, r, failure, ratio in (("backstepping-ndo-rate", 0.05, None, 14.47),
                                           ("backstepping-ndo-rate", 0.02, None, 11.72),
                                           ("nmpc", 0.05, None, 2.594), ("nmpc", 0.02, "broached", None))]
    bounds = [{"scenario": "composite", "rate_m_s": 0.05, "bound_rms_m": 1.523e-3},
              {"scenario": "composite", "rate_m_s": 0.02, "bound_rms_m": 2.261e-3}]
    text = bound_summary({"bound_study": {"rows": rows, "bounds": bounds}})
    assert "1.52 mm at 0.05 m/s and 2.26 mm at 0.02 m/s" in text
    assert "(backstepping-ndo-rate) 14.5× at 0.05 m/s, 11.7× at 0.02 m/s;" in text
    assert "(nmpc) 2.59× at 0.05 m/s, 0.02 m/s: stopped (" in text
