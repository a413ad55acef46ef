"""The shifter-speed study of ``auvdepth figures`` (issue 10)."""

import pytest
from auvdepth.control.gains import CONTROLLERS, RATE_LAW
from auvdepth.scripts.studies.paper import shifter_study as S

pytestmark = pytest.mark.compiles          # compiles C (generated code or the C driver)


@pytest.fixture(scope="module")
def study(vehicle):
    return S.run_study(vehicle, quick=True)


def test_every_controller_scenario_and_speed_is_run(study):
    assert S.REAL_SPEED in study.speeds
    keys = {(r["scenario"], r["controller"], r["rate_m_s"]) for r in study.rows}
    assert keys == {(s, c, v) for s in S.STUDY_SCENARIOS for c in CONTROLLERS for v in study.speeds}
    assert set(study.series) == {"backstepping-ndo", RATE_LAW}


def test_claim_rows_separate_the_paper_law_from_the_rate_law(study):
    by_run = {c["run"]: c for c in study.claims}
    assert not by_run["shifter/backstepping-ndo@0.05"]["holds"]
    assert "limit cycle" in by_run["shifter/backstepping-ndo@0.05"]["verdict"]
    assert by_run[f"shifter/{RATE_LAW}@0.05"]["holds"]
    assert by_run[f"shifter/{RATE_LAW}@0.02"]["holds"]


def test_markdown_cells_are_the_rows(study):
    md = "\n".join(S.study_markdown(study))
    row = next(r for r in study.rows if r["scenario"] == "composite" and r["controller"] == RATE_LAW
               and r["rate_m_s"] == 0.05)
    line = next(l for l in md.splitlines() if l.startswith(f"| composite | {RATE_LAW} |"))
    cell = line.split("|")[3 + study.speeds.index(0.05)].strip()
    rms, rest = cell.split(" / ")
    assert float(rms) == pytest.approx(row["rms_error_m"], rel=5e-3)
    assert float(rest.split(" ")[0]) == pytest.approx(row["max_abs_error_m"], rel=5e-3)


def test_figures_are_written(study, vehicle, tmp_path):
    for path in (S.plot_speed_study(study, tmp_path / S.SPEED_PNG), S.plot_series(study, vehicle, tmp_path / S.SERIES_PNG)):
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 20_000
