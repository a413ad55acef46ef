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
