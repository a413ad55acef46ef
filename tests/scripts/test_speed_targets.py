"""The bench's target table: one row per target, read from the result by key."""

import pytest
from auvdepth.scripts.studies.speed import bench, bench_command
from auvdepth.scripts.studies.speed.targets import target_rows

TABLE = (("speedup", "speedup_key", ">=", "speedup_min", "{:g}x"), ("ratio", "ratio_key", "<=", "ratio_max", "{:.2f}"))
LIMITS = {"speedup_min": 3.0, "ratio_max": 1.5}


def test_a_min_row_is_met_at_or_above_and_a_max_row_at_or_below_its_limit():
    rows = target_rows({"speedup_key": 3.0, "ratio_key": 1.6}, TABLE, LIMITS)
    assert rows == {"speedup": (">= 3x", 3.0, True), "ratio": ("<= 1.50", 1.6, False)}
    rows = target_rows({"speedup_key": 2.9, "ratio_key": 1.5}, TABLE, LIMITS)
    assert [ok for _, _, ok in rows.values()] == [False, True]


def test_a_row_not_measured_is_left_out_and_a_row_without_a_direction_is_refused():
    assert list(target_rows({"ratio_key": 1.0}, TABLE, LIMITS)) == ["ratio"]
    with pytest.raises(ValueError, match="direction is >= or <="):
        target_rows({"x": 1.0}, (("x", "x", "==", "x_limit", "{:g}"),), {"x_limit": 1.0})


def test_every_bench_target_has_one_row_and_every_row_a_target():
    limits = {row[3] for row in bench.TARGET_ROWS + bench_command.COMMAND_TARGET_ROWS}
    assert limits == set(bench.TARGETS)
    names = [row[0] for row in bench.TARGET_ROWS + bench_command.COMMAND_TARGET_ROWS]
    assert len(names) == len(set(names))
    assert all(row[2] == (">=" if "_min" in row[3] else "<=") for row in bench.TARGET_ROWS + bench_command.COMMAND_TARGET_ROWS)
