"""The README is the front door (issues 13, 26): its quick start is what CI runs, it stays short, it has a
task index and a row per command, and every relative link of the README and the docs pages resolves."""

import json
import os
import pathlib
import re
import subprocess
import sys

import pytest
from auvdepth.control.heading import HEADING_OPTS, SEGMENT_HEADING_OPTS
from auvdepth.control.supervisor import ENVELOPE_OPTS
from auvdepth.scripts import readme_numbers
from auvdepth.scripts.cli import COMMANDS

ROOT = pathlib.Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
#: Every page of the docs written by hand or generated (docs/figures/*.md are written by `auvdepth figures`).
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), *sorted((ROOT / "docs" / "guide").glob("*.md"))]
#: The tasks of the README's index, each with its guide page.
TASKS = {"Reproduce the paper": "reproduce-the-paper", "Use my vehicle": "my-vehicle", "Use my reference": "my-reference",
         "Use my shifter": "my-shifter", "Use my sensors": "my-sensors", "Robustness": "robustness",
         "Put it on hardware": "hardware", "Check stability": "stability"}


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


def test_the_readme_is_short_and_indexes_every_task():
    assert len(README.splitlines()) <= 300
    index = README.split("## What do you want to do?", 1)[1].split("\n## ", 1)[0]
    for task, page in TASKS.items():
        entry = next(e for e in index.split("\n- ") if e.startswith(f"**{task}"))
        assert "`auvdepth " in entry, task                             # a command ...
        assert f"](docs/guide/{page}.md)" in entry, task                # ... and its guide page


def test_the_commands_table_has_one_row_per_command():
    section = README.split("## Commands", 1)[1].split("\n## ", 1)[0]
    rows = [ln for ln in section.splitlines() if ln.startswith("| `auvdepth ")]
    assert [r.split("`")[1].split()[1] for r in rows] == [c.name for c in COMMANDS] + ["--version"]
    assert all(len(r) < 200 for r in rows)                             # the options live in --help and the guide


def test_links_stay_inside_the_repository_and_resolve():
    assert "shared/reference" not in README
    vehicle = (ROOT / "model" / "vehicles" / "auv2000.toml").read_text()
    assert "shared/reference" not in vehicle and "docs/reference/remus100-prestero.md" in vehicle
    checked = 0
    for page in PAGES:
        text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)
        text = re.sub(r"(?<!\[)`[^`\n]*`(?!\])", "", text)            # inline code, not a link's text
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text):
            if "://" in target:
                continue
            assert (page.parent / target).resolve().exists(), f"{page.relative_to(ROOT)}: {target}"
            checked += 1
    assert checked > 50
    table = (ROOT / "docs" / "reference" / "remus100-prestero.md").read_text()
    assert "Prestero (2001)" in table and "| M_q\\|q\\| | -188 |" in table


def test_anchors_of_links_between_pages_exist():
    def anchors(path):
        heads = re.findall(r"(?m)^#+ (.*)$", path.read_text())
        return {re.sub(r"[^\w\- ]", "", h.lower()).strip().replace(" ", "-") for h in heads}
    for page in PAGES:
        for target, anchor in re.findall(r"\]\(([^)#\s]*\.md)#([^)]+)\)", page.read_text()):
            assert anchor in anchors((page.parent / target).resolve()), f"{page.name}: {target}#{anchor}"


def test_the_guides_sweep_dry_run_line_is_current():
    assert readme_numbers.page_blocks()["sweep-dry-run"][1] == readme_numbers.sweep_dry_run_block()


@pytest.mark.compiles
def test_the_readmes_python_example_runs(tmp_path):
    block = README.split("```python\n", 1)[1].split("```", 1)[0]
    r = subprocess.run([sys.executable, "-c", block], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert 0 <= float(r.stdout.split()[-1]) < 0.05                  # the RMS depth error it prints, m
    assert (tmp_path / "dive.png").stat().st_size > 10_000 and (tmp_path / "dive_states.png").exists()


def test_writing_a_generated_block_keeps_the_page_readable_and_the_rest_of_it(tmp_path):
    """write_readme replaces one block atomically through auvdepth.files: the page keeps open()'s mode (a bare
    mkstemp made it 0600), the text around the block is kept, and no temp file is left beside it."""
    page = tmp_path / "page.md"
    page.write_text("head\n<!-- generated: demo -->\nold\n<!-- end: demo -->\ntail\n")
    page.chmod(0o644)
    readme_numbers.write_readme({"demo": "new"}, page)
    assert page.read_text() == "head\n<!-- generated: demo -->\nnew\n<!-- end: demo -->\ntail\n"
    assert page.stat().st_mode & 0o777 == 0o666 & ~_umask()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["page.md"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_every_module_of_the_packages_is_in_the_internals_layout():
    """docs/internals.md's layout names each Python module of model/, control/, codegen/ and scripts/ (top level):
    a module added without a line there is a part of the code a developer would not find."""
    root = pathlib.Path(readme_numbers.__file__).resolve().parents[1]
    layout = (root / "docs" / "internals.md").read_text()
    modules = [p for folder in ("model", "control", "codegen", "scripts") for p in sorted((root / folder).glob("*.py"))
               if p.name != "__init__.py"]
    missing = [f"{p.parent.name}/{p.name}" for p in modules if not re.search(rf"\b{re.escape(p.name)}\b", layout)]
    assert not missing, f"add a line for each to docs/internals.md's layout: {missing}"


def test_the_shifter_studys_prose_in_results_md_is_the_json():
    """docs/results.md's sentences about the shifter-speed study and the bound say what results.json holds
    (the tables are generated blocks; these numbers are prose beside them)."""
    root = pathlib.Path(readme_numbers.__file__).resolve().parents[1]
    page = " ".join((root / "docs" / "results.md").read_text().split())
    res = json.loads((root / "docs" / "figures" / "results.json").read_text())
    rows = [r for r in res["shifter_study"]["rows"] if r["scenario"] == "composite"]
    at = lambda law, speed: next(r for r in rows if r["controller"] == law and r["rate_m_s"] == speed)
    smc = [r["rms_error_m"] for r in rows if r["controller"] == "los-smc"]
    ratios = [r["ratio_to_bound"] for r in res["bound_study"]["rows"]
              if r["scenario"] == "composite" and r["controller"] == "backstepping-ndo-rate"]
    slow = at("backstepping-ndo-rate", 0.01)
    stated = [f"the cosine by {min(smc):.2f}–{max(smc):.2f} m RMS at every speed",
              f"tracks better: {100 * at('backstepping-ndo', 0.5)['rms_error_m']:.1f} cm against "
              f"{100 * at('backstepping-ndo-rate', 0.5)['rms_error_m']:.1f} cm at 0.5 m/s",
              f"all the time ({slow['rms_error_m']:.2f} m RMS;",
              f"the rate-aware law is {min(ratios):.0f}–{max(ratios):.0f}× the bound on the composite"]
    assert slow["rate_limited_fraction"] > 0.995                      # "at the rate limit all the time"
    missing = [s for s in stated if s not in page]
    assert not missing, f"docs/results.md does not say what results.json holds: {missing}"


def test_the_robustness_observations_in_results_md_are_the_json():
    """docs/results.md's bullets under the robustness table state robustness.json's numbers (cm to 0.1, m to 0.01)."""
    root = pathlib.Path(readme_numbers.__file__).resolve().parents[1]
    page = " ".join((root / "docs" / "results.md").read_text().split())
    res = json.loads((root / "docs" / "figures" / "robustness.json").read_text())["controllers"]
    rms = lambda law, sweep, value: next(r["rms_error_m"] for r in res[law][sweep] if r["value"] == value)
    cm = lambda law, sweep, value: f"{100 * rms(law, sweep, value):.1f}"
    m = lambda law, sweep, value: f"{rms(law, sweep, value):.2f}"
    ndo, rate, f = "backstepping-ndo", "backstepping-ndo-rate", "factors"
    paper_laws = ("backstepping-ndo", "backstepping", "backstepping-ndo-u")
    slow = [rms(c, "shifter_speed_m_s", 0.05) for c in paper_laws]
    baselines = [r["rms_error_m"] for c in ("pid", "los-pid") for r in res[c][f]]
    depth = {cm(c, f, "depth_sensor") for c in paper_laws}
    failed = {c: next(r["failed"] for r in res[c][f] if r["value"] == "realistic") for c in res}
    stated = [f"backstepping-ndo {cm(ndo, f, 'calm')} → {cm(ndo, f, 'imu')} cm; the DVL alone: {cm(ndo, f, 'dvl')} cm",
              f"The depth sensor alone: {depth.pop()} cm for the paper's backstepping laws, "
              f"{cm(rate, f, 'depth_sensor')} cm for the rate-aware law (nmpc {cm('nmpc', f, 'depth_sensor')} cm)",
              f"Its section alone gives {cm(ndo, f, 'shifter')} cm, and all of `realistic` {cm(ndo, f, 'realistic')} cm; "
              f"with an unlimited shifter acceleration {cm(ndo, 'shifter_accel_m_s2', 'inf')} cm",
              f"keeps {cm(rate, f, 'shifter')} cm with the shifter section and {cm(rate, f, 'realistic')} cm under",
              f"down to 0.5 m/s² ({cm(rate, 'shifter_accel_m_s2', 0.5)} cm there)",
              f"reach {min(slow):.2f}–{max(slow):.2f} m, the rate-aware law {cm(rate, 'shifter_speed_m_s', 0.05)} cm",
              f"({cm(ndo, 'depth_noise_m', 0.0)} cm without noise, {cm(ndo, 'depth_noise_m', 0.3)} cm at σ 0.3 m",
              f"({cm(rate, 'depth_noise_m', 0.0)} → {cm(rate, 'depth_noise_m', 0.3)} cm)",
              f"({m('los-smc', f, 'calm')} → {m('los-smc', f, 'current')} m with the current alone)",
              f"does not notice it ({cm(ndo, f, 'current')} cm)", f"without the NDO, {cm('backstepping', f, 'current')} cm",
              f"nmpc goes from {cm('nmpc', f, 'calm')} to {cm('nmpc', f, 'current')} cm",
              f"stay at {min(baselines):.2f}–{max(baselines):.2f} m in every section"]
    assert not depth                                                   # one value for every backstepping law
    accels = [r["rms_error_m"] for r in res[rate]["shifter_accel_m_s2"]]          # "at every acceleration"
    assert max(accels) - min(accels) < 0.002 and min(r["value"] for r in res[rate]["shifter_accel_m_s2"]
                                                     if r["value"] != "inf") == 0.5
    assert rms(ndo, "depth_noise_m", 0.3) < rms(ndo, "depth_noise_m", 0.0)                       # noise lowers it
    assert not any(failed.values())                                    # "every law's runs all complete"
    noisy = next(r["failed"] for r in res["nmpc"]["depth_noise_m"] if r["value"] == 0.3)
    assert noisy == 0                                                  # nmpc's runs all complete at σ 0.3 m too
    missing = [s for s in stated if s not in page]
    assert not missing, f"docs/results.md does not say what robustness.json holds: {missing}"


@pytest.mark.parametrize("page", ["hardware.md", "fmu.md"])
def test_the_export_pages_name_every_option_of_the_autopilot_and_the_supervisor(page):
    """The C99 export's config fields and the autopilot FMU's parameters are every HEADING_OPTS and ENVELOPE_OPTS
    entry (the band and the heading schedule came after the pages' tables were written, which missed them)."""
    text = (ROOT / "docs" / "guide" / page).read_text()
    named = [n for n in (*HEADING_OPTS, *ENVELOPE_OPTS) if n not in SEGMENT_HEADING_OPTS]
    missing = [n for n in named if f"`{n}`" not in text] + [n for n in ("t_psi_i", "psi_d_i") if f"`{n}`" not in text]
    assert not missing, f"docs/guide/{page} does not name {missing}"


def test_the_stability_pages_frozen_envelope_row_is_the_generated_region_table():
    """stability.md's envelope table is typed by hand; its frozen row repeats the generated rate-region block
    (check-gains at the default envelope), and must say what the block says. (The other rows come from their
    check-gains commands, 30-40 s of CPU each, and no test reruns them.)"""
    text = (ROOT / "docs" / "guide" / "stability.md").read_text()
    region = {row.split("|")[1].strip(): [c.strip() for c in row.split("|")[2:-1]]
              for row in readme_numbers.page_blocks()["rate-region"][1].splitlines()[2:]}
    frozen = next(ln for ln in text.splitlines() if ln.startswith("| `frozen` (default)"))
    cells = [c.strip() for c in frozen.split("|")[1:-1]]
    assert cells[4].startswith(f"c_cert = {region['0.05'][0]}, {region['0.05'][4]}, converged"), cells[4]
    assert cells[5].startswith(f"{region['0.02'][0]}, {region['0.02'][4]}, converged"), cells[5]


def test_the_nmpc_guides_solve_times_are_the_stored_bench_runs():
    """docs/guide/nmpc.md states the stored `auvdepth bench --json` run's nmpc solve times (issue 23: < 25 %)."""
    bench = json.loads((ROOT / "docs" / "data" / "bench.json").read_text())
    text = " ".join((ROOT / "docs" / "guide" / "nmpc.md").read_text().split())
    assert f"median {bench['nmpc_solve_median_ms']:.2f} ms" in text
    assert (f"worst on the CPU clock {bench['nmpc_solve_cpu_worst_ms']:.2f} ms "
            f"({100 * bench['nmpc_solve_cpu_worst_period_ratio']:.1f} %)") in text
    assert (f"wall worst {bench['nmpc_solve_worst_ms']:.2f} ms "
            f"({100 * bench['nmpc_solve_worst_period_ratio']:.1f} % of the period") in text
    assert bench["nmpc_solve_worst_period_ratio"] < 0.25
