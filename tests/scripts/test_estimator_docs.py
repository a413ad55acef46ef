"""The table of docs/guide/estimator.md is what the estimator study prints (issue 20: numbers with a command)."""

import pathlib

import pytest
from auvdepth.model import load_vehicle
from auvdepth.scripts.simulation.environment import load_environment
from auvdepth.scripts.studies.robustness import estimator_gains as eg
from auvdepth.scripts.studies.robustness.estimator_study import VARIANTS, markdown_row, seed_table, variant_table

pytestmark = [pytest.mark.compiles, pytest.mark.slow]

GUIDE = pathlib.Path(__file__).resolve().parents[2] / "docs" / "guide" / "estimator.md"


def test_guide_table_rows_are_reproduced():
    rows = [ln for ln in GUIDE.read_text().splitlines() if ln.startswith("| realistic")]
    assert len(rows) == 6
    vehicle = load_vehicle()
    for row in rows:
        env_name, rate, estimator = (c.strip() for c in row.split("|")[1].split(","))
        table = seed_table(vehicle, load_environment(env_name), float(rate.split()[0]), range(1, 21), estimator)
        assert markdown_row(table) == row


def test_guide_variant_table_is_reproduced():
    """The "what limits it" rows: the estimator study on each edited copy of realistic (--variant all)."""
    rows = [ln for ln in GUIDE.read_text().splitlines() if ln.split("|")[1:2] and ln.split("|")[1].strip() in VARIANTS]
    assert len(rows) == len(VARIANTS)
    assert variant_table(load_vehicle(), load_environment("realistic"), 0.05, range(1, 21)) == rows


def test_guide_gain_rows_are_reproduced():
    """The searched gains' rows: each gain set evaluated again on the search's seeds gives the row."""
    rows = [ln for ln in GUIDE.read_text().splitlines()
            if ln.startswith(("| defaults |", "| best ranked |", "| lowest RMS at any chatter |"))]
    assert len(rows) == 3
    vehicle = load_vehicle()
    environments = {name: load_environment(name) for name, _ in eg.CASES}
    for row in rows:
        label, gains = (c.strip() for c in row.split("|")[1:3])
        g = {k: float(v) for k, v in (kv.split("=") for kv in gains.split(","))}
        assert eg._row(label, eg._evaluate(vehicle, environments, g, range(1, 6))) == row


def test_guide_designed_gain_rows_are_reproduced():
    """The designed set on seeds 1-20 (estimator_study --gains ... --markdown)."""
    rows = [ln for ln in GUIDE.read_text().splitlines() if ln.startswith("| designed gains: ")]
    assert len(rows) == 3
    best = next(ln for ln in GUIDE.read_text().splitlines() if ln.startswith("| best ranked |"))
    gains = {k: float(v) for k, v in (kv.split("=") for kv in best.split("|")[2].strip().split(","))}
    vehicle = load_vehicle()
    for row in rows:
        env_name, rate, estimator = (c.strip() for c in row.split("|")[1].removeprefix(" designed gains: ").split(","))
        table = seed_table(vehicle, load_environment(env_name), float(rate.split()[0]), range(1, 21), estimator, gains)
        assert markdown_row(table, "designed gains: ") == row
