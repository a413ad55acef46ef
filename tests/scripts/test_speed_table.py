"""The generated speed table renders a stored `auvdepth bench --json`: every target, met or not."""

import json

from auvdepth.scripts import readme_numbers


def test_speed_table_has_a_row_per_target_and_marks_the_misses():
    bench = {"cpu": "a CPU, 2 cores", "targets": {
        "env_simd_speedup": {"target": ">= 3x", "measured": 3.9, "met": True},
        "env_simd_vs_plain_simd": {"target": "<= 1.5x", "measured": 1.83, "met": False},
        "a_new_target": {"target": "<= 2x", "measured": 1.0, "met": True}}}
    lines = readme_numbers.speed_table(bench).splitlines()
    assert "a CPU, 2 cores" in lines[0]
    rows = [ln for ln in lines if ln.startswith("| ") and "---" not in ln][1:]
    assert len(rows) == 3
    assert rows[0] == f"| {readme_numbers.SPEED_LABELS['env_simd_speedup']} | >= 3x | 3.9 | yes |"
    assert rows[1].endswith("| <= 1.5x | 1.83 | **no** |")
    assert rows[2].startswith("| a_new_target |")


def test_the_pages_speed_table_is_the_stored_bench_run():
    page, body = readme_numbers.page_blocks()["speed"]
    assert body == readme_numbers.speed_table(json.loads(readme_numbers.BENCH_JSON.read_text())), page


def test_the_readme_speed_table_shows_its_rows_in_order_and_leaves_out_what_was_not_measured():
    bench = {"cpu": "a CPU", "load_after": 1.25, "targets": {
        "env_simd_vs_plain_simd": {"target": "<= 1.5x", "measured": 1.42, "met": True},
        "whole_run_speedup": {"target": ">= 40x", "measured": 80.0, "met": True},
        "thread_efficiency": {"target": ">= 0.77", "measured": 0.5, "met": False},
        "scenario_ms": {"target": "<= 15 ms", "measured": 16.0, "met": False}}}
    lines = readme_numbers.readme_speed_table(bench).splitlines()
    assert "a CPU" in lines[0] and "load average 1.2 " in lines[0]
    rows = lines[4:]
    labels = dict(readme_numbers.README_SPEED_ROWS)
    assert rows == [f"| {labels['whole_run_speedup']} | 80 | >= 40x | yes |",
                    f"| {labels['env_simd_vs_plain_simd']} | 1.42 | <= 1.5x | yes |",
                    f"| {labels['thread_efficiency']} | 0.5 | >= 0.77 | **no** |"]      # scenario_ms: not a README row


def test_the_readme_speed_block_is_the_stored_bench_run_and_names_every_issue_24_target():
    page, body = readme_numbers.page_blocks()["speed-summary"]
    bench = json.loads(readme_numbers.BENCH_JSON.read_text())
    assert body == readme_numbers.readme_speed_table(bench), page
    issue_24 = {"env_simd_speedup", "env_simd_vs_plain_simd", "thread_efficiency", "montecarlo_wall_over_batch",
                "cluster_wall_over_inprocess"}
    assert issue_24 <= {key for key, _ in readme_numbers.README_SPEED_ROWS}
