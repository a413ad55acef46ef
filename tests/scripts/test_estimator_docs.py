"""The tables of docs/guide/estimator.md are what the estimator studies print (issue 20: numbers with a command)."""

import pathlib

import pytest
from auvdepth.control.gains import RATE_LAW
from auvdepth.control.laws import RATE_ESTIMATED_GAINS
from auvdepth.control.registry import LAWS
from auvdepth.model import load_vehicle
from auvdepth.scripts.simulation.environment import load_environment
from auvdepth.scripts.studies.robustness import estimator_gains as eg
from auvdepth.scripts.studies.robustness import estimator_montecarlo as em
from auvdepth.scripts.studies.robustness.estimator_study import (
    VARIANTS,
    comparison_sentences,
    markdown_row,
    seed_table,
    variant_table,
)

pytestmark = [pytest.mark.compiles, pytest.mark.slow]

GUIDE = pathlib.Path(__file__).resolve().parents[2] / "docs" / "guide" / "estimator.md"


def _lines():
    return GUIDE.read_text().splitlines()


def _gains(text: str) -> dict:
    return {k: float(v) for k, v in (kv.split("=") for kv in text.strip().split(","))}


def test_guide_table_rows_and_sentences_are_reproduced():
    """Raw readings, the estimator with the paper's gains, and with its designed ones (the default), per case;
    the guide's words on what the estimator changed are rendered from the same tables."""
    rows = [ln for ln in _lines() if ln.startswith("| realistic")]
    assert len(rows) == 9
    vehicle, tables = load_vehicle(), []
    for row in rows:
        env_name, rate, estimator, gains = (c.strip() for c in row.split("|")[1].split(","))
        given = LAWS.get(RATE_LAW).defaults if (gains == "paper gains" and estimator != "none") else {}
        tables.append(seed_table(vehicle, load_environment(env_name), float(rate.split()[0]), range(1, 21),
                                 estimator, given))
        assert markdown_row(tables[-1]) == row
        assert tables[-1]["gains"] == gains
    for sentence in comparison_sentences(tables):
        assert sentence in GUIDE.read_text().replace("\n", " ")


def test_guide_variant_table_is_reproduced():
    """The "what limits it" rows: the estimator study on each edited copy of realistic (--variant all)."""
    rows = [ln for ln in _lines() if ln.split("|")[1:2] and ln.split("|")[1].strip() in VARIANTS]
    assert len(rows) == len(VARIANTS)
    assert variant_table(load_vehicle(), load_environment("realistic"), 0.05, range(1, 21)) == rows


def test_guide_montecarlo_table_is_reproduced():
    """The Monte Carlo table: `estimator_montecarlo --markdown` (5 studies of 1000 runs)."""
    lines = _lines()
    start = lines.index(next(ln for ln in lines if ln.startswith(f"| | {em.COLUMNS[0][0]} |")))
    assert "\n".join(lines[start:start + 7]) == em.markdown(em.table(load_vehicle(), 1000))


def test_guide_gain_rows_are_reproduced():
    """The searched gains' rows: each gain set evaluated again on the search's seeds gives the row."""
    labels = ("| paper defaults |", "| first design |", "| best ranked |", "| lowest RMS at any chatter |")
    rows = [ln for ln in _lines() if ln.startswith(labels)]
    assert len(rows) == 4
    vehicle = load_vehicle()
    environments = {name: load_environment(name) for name, _ in eg.CASES}
    for row in rows:
        label, gains = (c.strip() for c in row.split("|")[1:3])
        assert eg._row(label, eg._evaluate(vehicle, environments, _gains(gains), range(1, 6))) == row


def test_the_first_finalist_is_the_estimated_default_and_its_row_is_reproduced():
    """The search's chosen set is the one runs with an estimator fly, and its check (seeds 1-20, the
    1000-run Monte Carlo) gives its row."""
    rows = [ln for ln in _lines() if ln.startswith("| k1=")]
    assert rows, "no finalists' table"
    first = rows[0]
    assert _gains(first.split("|")[1]) == RATE_ESTIMATED_GAINS
    assert LAWS.get(RATE_LAW).defaults_for("complementary") == {**LAWS.get(RATE_LAW).defaults, **RATE_ESTIMATED_GAINS}
    vehicle = load_vehicle()
    environments = {name: load_environment(name) for name, _ in eg.CASES}
    checked = eg.confirm(vehicle, environments, {"gains": RATE_ESTIMATED_GAINS}, 1000)
    assert eg.finalist_row(checked) == first
    assert checked["missed"] == [] and checked["rank"][0] == 0
