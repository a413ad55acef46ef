"""The README's quick start is what CI runs, and its links resolve inside the repository (issue 13)."""

import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def quick_start_lines():
    block = README.split("## Quick start", 1)[1].split("```\n", 1)[1].split("```", 1)[0]
    return [ln for ln in block.splitlines() if ln.strip()]


def test_quick_start_lines_use_a_venv_and_ci_runs_the_second_verbatim():
    lines = quick_start_lines()
    assert len(lines) == 2
    for ln in lines:                        # PEP 668: a stock Debian/Ubuntu Python refuses pip outside a venv
        assert ln.startswith("python3 -m venv .venv && . .venv/bin/activate && pip install -e ")
    ci = [ln for ln in (ROOT / ".ci" / "run").read_text().splitlines() if ln.strip()]
    assert ci[-1] == lines[1]


def test_links_stay_inside_the_repository():
    assert "shared/reference" not in README
    vehicle = (ROOT / "model" / "vehicles" / "auv2000.toml").read_text()
    assert "shared/reference" not in vehicle and "docs/reference/remus100-prestero.md" in vehicle
    for target in re.findall(r"\]\(((?:docs|model|control|codegen|scripts)/[^)#]+)\)", README):
        assert (ROOT / target).exists(), target
    table = (ROOT / "docs" / "reference" / "remus100-prestero.md").read_text()
    assert "Prestero (2001)" in table and "| M_q\\|q\\| | -188 |" in table
