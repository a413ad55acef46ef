"""``auvdepth figures``: the paper's Fig. 5-10, the results table and the claim verdicts."""

import dataclasses
import json
import re
import struct

import pytest
from auvdepth.control import reference as R
from auvdepth.model import load_vehicle
from auvdepth.scripts.cli import main
from auvdepth.scripts.simulation.metrics import METRIC_NAMES
from auvdepth.scripts.simulation.settings import SimSettings
from auvdepth.scripts.simulation.simulate import simulate
from auvdepth.scripts.studies.paper import claims, report, scenarios
from auvdepth.scripts.studies.paper.figures import reproduce

pytestmark = pytest.mark.compiles          # compiles C (generated code or the C driver)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def figures_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("figures")
    # short runs, figures drawn (the command's --quick draws none, see the last test)
    rep = reproduce(load_vehicle(), out, quick=True)
    assert {f.name for f in rep.files} == {f.name for f in out.iterdir()}
    return out


@pytest.fixture(scope="module")
def results(figures_dir):
    return json.loads((figures_dir / "results.json").read_text())


def _expected_pngs():
    return [f for sc in scenarios.scenarios() for f in (sc.depth_png, sc.states_png) if f]


def test_figure_names_map_to_the_paper():
    names = _expected_pngs()
    for fig in range(5, 11):
        assert any(n.startswith(f"fig{fig:02d}_") for n in names), f"no file for Fig. {fig}"
    assert len(names) == len(set(names))


def test_all_pngs_written_and_valid(figures_dir):
    for name in _expected_pngs():
        data = (figures_dir / name).read_bytes()
        assert data[:8] == PNG_SIGNATURE, name
        assert len(data) > 20_000, f"{name} is only {len(data)} bytes"
        width, height = struct.unpack(">II", data[16:24])            # IHDR
        assert width >= 800 and height >= 600, (name, width, height)


def test_results_md_one_row_per_run_and_claims(figures_dir):
    md = (figures_dir / "results.md").read_text()
    runs = scenarios.run_list(quick=True)
    metrics_section = md.split("## Metrics of every run")[1].split("## Paper's claims")[0]
    rows = [line for line in metrics_section.splitlines() if line.startswith("| ") and "/" in line.split("|")[1]]
    assert [r.split("|")[1].strip() for r in rows] == [r.id for r in runs]
    assert "## Paper's claims vs this project" in md
    for title in claims.CLAIM_TITLES.values():
        assert title.replace("|", "\\|") in md
    assert "20 m" in md and "gives no value" in md                  # the constant-depth choice is stated
    assert "dt = 0.01 s" in md


def test_results_md_numbers_are_the_json_numbers(figures_dir, results):
    md = (figures_dir / "results.md").read_text()
    for run in results["runs"]:
        line = next(l for l in md.splitlines() if l.startswith(f"| {run['id']} |"))
        cells = [c.strip() for c in line.strip("|").split("|")]
        heads = [h for _, h in report.TABLE_COLUMNS]
        for (key, _), cell in zip(report.TABLE_COLUMNS, cells[4:4 + len(heads)], strict=True):
            v = run["metrics"][key]
            if v is None:
                assert cell == "n/a"
            else:
                assert float(cell) == pytest.approx(v, rel=5e-4, abs=1e-12), (run["id"], key)


def test_json_metrics_equal_an_independent_interpreted_run(results):
    run = next(r for r in results["runs"] if r["id"] == "uncertain_model_error/backstepping")
    s = run["settings"]
    settings = SimSettings(controller=s["controller"], dt=s["dt"], t_final=s["t_final"], substeps=s["substeps"],
                           fq_scale=s["fq_scale"], gq_scale=s["gq_scale"], pitch_torque=s["pitch_torque"],
                           ideal_actuator=s["ideal_actuator"])
    assert (s["fq_scale"], s["gq_scale"]) == (1 + scenarios.MODEL_ERROR, 1 - scenarios.MODEL_ERROR)
    ref = R.Reference("uncertain", tuple(tuple(row) for row in run["reference_rows"]))
    assert ref.rows == R.uncertain().rows
    res = simulate(load_vehicle(), ref, settings, backend="interpreted")
    from auvdepth.scripts.simulation.metrics import compute_metrics
    m = compute_metrics(res)
    for k in METRIC_NAMES:
        if m[k] is None:
            assert run["metrics"][k] is None, k
        else:
            assert run["metrics"][k] == pytest.approx(m[k], abs=1e-6), k


def test_json_claims_are_recomputed_from_json_metrics(results):
    by_id = {r["id"]: r["metrics"] for r in results["runs"]}
    for c in results["claims"]:
        m = by_id[c["run"]]
        if c["claim"] == "ndo":
            other = by_id[c["run"].replace("/backstepping-ndo", "/backstepping")]
            again = claims.claim_ndo(c["run"], m, other)
        elif c["claim"] == "convergence":
            again = claims.claim_convergence(c["run"], m)
        elif c["claim"] == "pitch":
            again = claims.claim_pitch(c["run"], m)
        elif c["claim"] == "roll":
            again = claims.claim_roll(c["run"], m)
        else:
            continue
        assert again == c


def _m(**kw):
    base = dict.fromkeys(METRIC_NAMES, 0.0)
    base.update(settling_time_s=20.0, failure=None, surge_90_s=10.0)
    base.update(kw)
    return base


def test_overshoot_verdict():
    assert claims.claim_no_overshoot("r", _m(overshoot_m=0.5))["verdict"].startswith("differs")
    assert "0.5 m" in claims.claim_no_overshoot("r", _m(overshoot_m=0.5))["verdict"]
    assert claims.claim_no_overshoot("r", _m(overshoot_m=0.002))["verdict"] == "holds"


def test_convergence_verdict():
    assert claims.claim_convergence("r", _m(settling_time_s=21.0))["holds"]
    slow = claims.claim_convergence("r", _m(settling_time_s=39.6))
    assert not slow["holds"] and "39.6 s" in slow["verdict"] and "slower" in slow["verdict"]
    assert "faster" in claims.claim_convergence("r", _m(settling_time_s=5.0))["verdict"]
    assert claims.claim_convergence("r", _m(settling_time_s=None))["verdict"].startswith("differs")


def test_pitch_and_roll_verdicts():
    assert claims.claim_pitch("r", _m(max_abs_pitch_deg=69.0))["holds"]
    assert claims.claim_pitch("r", _m(max_abs_pitch_deg=71.0))["verdict"].startswith("differs")
    assert claims.claim_roll("r", _m(max_abs_roll_deg=4.8))["holds"]
    assert claims.claim_roll("r", _m(max_abs_roll_deg=12.0))["verdict"].startswith("differs")


def test_tracking_verdict():
    good = claims.claim_tracking("r", _m(rms_error_m=0.02), {"los-pid": _m(rms_error_m=1.4), "pid": _m(rms_error_m=1.3)})
    assert good["holds"]
    worse = claims.claim_tracking("r", _m(rms_error_m=0.02), {"los-pid": _m(rms_error_m=0.01)})
    assert not worse["holds"] and "los-pid" in worse["verdict"]
    big = claims.claim_tracking("r", _m(rms_error_m=0.5), {"pid": _m(rms_error_m=1.0)})
    assert not big["holds"] and "0.5 m" in big["verdict"]


def test_ndo_verdict():
    assert claims.claim_ndo("r", _m(steady_state_error_m=0.0002), _m(steady_state_error_m=0.013))["holds"]
    partly = claims.claim_ndo("r", _m(steady_state_error_m=0.005), _m(steady_state_error_m=0.013))
    assert not partly["holds"] and "2.6-fold" in partly["verdict"]
    none = claims.claim_ndo("r", _m(steady_state_error_m=-0.02), _m(steady_state_error_m=0.013))
    assert none["verdict"] == "differs: the NDO does not reduce it"


def test_failed_run_never_holds():
    failed = _m(failure="simulation stopped at t = 3.00 s: pitch beyond the pitch limit")
    for c in (claims.claim_no_overshoot("r", failed), claims.claim_convergence("r", failed), claims.claim_pitch("r", failed),
              claims.claim_ndo("r", failed, _m())):
        assert not c["holds"] and "pitch beyond" in c["verdict"]


def test_model_error_directions():
    sc = {s.key: s for s in scenarios.scenarios()}
    fig9 = sc["uncertain_model_error"]
    assert fig9.fq_scale > 1 > fig9.gq_scale                         # opposite directions (seed notes)
    assert 0.3 <= fig9.fq_scale - 1 <= 0.4 and 0.3 <= 1 - fig9.gq_scale <= 0.4
    assert sc["uncertain_pitch_torque"].pitch_torque != 0
    assert sc["constant_20m"].reference.rows == R.PRESETS["constant"]().rows


def test_bad_out_is_one_line_exit_2(tmp_path, capsys):
    f = tmp_path / "file.txt"
    f.write_text("x")
    assert main(["figures", "--out", str(f), "--quick"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "not a folder" in err
    assert re.search("Traceback", err) is None


def test_faster_than_baselines_verdict_from_numbers():
    from auvdepth.scripts.studies.paper.claims import claim_faster_than_baselines
    m = {"settling_time_s": 20.0, "failure": None}
    assert claim_faster_than_baselines("r", m, {"pid": {"settling_time_s": 30.0}})["holds"]
    v = claim_faster_than_baselines("r", m, {"pid": {"settling_time_s": 18.0}, "los-pid": {"settling_time_s": 25.0}})
    assert not v["holds"] and "pid settles as fast or faster" in v["verdict"]
    assert not claim_faster_than_baselines("r", {"settling_time_s": None, "failure": None}, {})["holds"]


def test_figures_replace_the_whole_set_and_record_provenance(tmp_path, capsys):
    """A previous set is replaced whole (a stale figure disappears); a folder with other files is refused;
    --quick skips drawing; results.json records every run's full settings (issue 13)."""
    out = tmp_path / "figs"
    out.mkdir()
    (out / "fig99_stale.png").write_bytes(b"old")
    assert main(["figures", "--out", str(out), "--quick"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["results.json", "results.md"]      # --quick: no PNGs
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]                # nothing left beside
    printed = capsys.readouterr().out
    assert "verdict:" in printed and "## Metrics" not in printed
    verdict = next(ln for ln in printed.splitlines() if ln.startswith("verdict:"))
    assert verdict.endswith("(--quick: short runs, not the paper's results; run without --quick for those)")
    res = json.loads((out / "results.json").read_text())
    prov = res["provenance"]
    assert set(prov["runs"]) == {r["id"] for r in res["runs"]}
    first = prov["runs"][res["runs"][0]["id"]]["settings"]
    assert set(first) == {f.name for f in dataclasses.fields(SimSettings)}
    assert len(prov["vehicle"]["sha256"]) == 64 and prov["vehicle"]["path"].startswith("model/vehicles/")


def test_figures_refuse_a_folder_with_other_files_before_any_run(tmp_path, capsys, monkeypatch):
    """The refusal half of the test above, apart from its --quick run (slow): refused before anything runs."""
    monkeypatch.setattr("auvdepth.scripts.studies.paper.figures.run_all",
                        lambda *a, **k: pytest.fail("the runs started before the folder was checked"))
    other = tmp_path / "mixed"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    assert main(["figures", "--out", str(other), "--quick"]) == 2
    assert "not part of a previous output set" in capsys.readouterr().err
    assert (other / "notes.txt").read_text() == "mine"
