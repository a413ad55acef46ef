"""The table of docs/guide/estimator.md is what the estimator study prints (issue 20: numbers with a command)."""

import pathlib

import pytest
from auvdepth.model import load_vehicle
from auvdepth.scripts.simulation.environment import load_environment
from auvdepth.scripts.studies.robustness.estimator_study import markdown_row, seed_table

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
