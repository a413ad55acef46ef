"""Start-up (issue 26): a command imports only its own modules, matplotlib only when it draws.

The speed targets are ratios measured side by side in one run (no absolute time is asserted):
``auvdepth --version``/``--help`` within 1.5x ``python -c "import numpy"``, a cached
``sim constant --no-plot --t-final 10`` within 3x ``python -c "import casadi"``.
"""

import argparse
import json
import subprocess
import sys

import pytest
from auvdepth.control.gains import CONTROLLERS
from auvdepth.lazy import lazy_module
from auvdepth.scripts.cli import COMMANDS, build_parser, cmd_bench, main
from auvdepth.scripts.simulation.environment import PRESETS
from auvdepth.scripts.studies.speed.output_cost import WRITE_RATIO_TARGET, measure_write_cost
from auvdepth.scripts.studies.speed.startup import STARTUP_TARGETS, measure_startup


def _modules_after(code: str) -> set:
    """The heavy modules loaded after running ``code`` in a fresh interpreter."""
    probe = code + "\nimport json, sys\nprint(json.dumps(sorted(m for m in ('matplotlib', 'casadi', 'numpy')" \
                   " if m in sys.modules)))"
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return set(json.loads(r.stdout.splitlines()[-1]))


def test_the_cli_and_the_package_import_neither_matplotlib_nor_casadi():
    assert _modules_after("import auvdepth.scripts.cli") == set()
    assert _modules_after("import auvdepth") == set()


def test_version_and_help_load_no_command_module():
    code = ("from auvdepth.scripts.cli import main\nimport contextlib, io\n"
            "for a in (['--version'], ['--help']):\n"
            "    with contextlib.suppress(SystemExit), contextlib.redirect_stdout(io.StringIO()):\n        main(a)")
    assert _modules_after(code) == set()


def test_sim_without_a_plot_does_not_import_matplotlib_and_with_one_does(tmp_path):
    run = "from auvdepth.scripts.cli import main\nmain(['sim', 'constant', '--t-final', '1', '--out', {out!r}{extra}])"
    assert _modules_after(run.format(out=str(tmp_path), extra=", '--no-plot'")) == {"casadi", "numpy"}
    assert "matplotlib" in _modules_after(run.format(out=str(tmp_path), extra=""))
    assert (tmp_path / next(p.name for p in tmp_path.glob("constant_*.png"))).stat().st_size > 0


def test_each_command_spec_names_the_help_its_module_registers():
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    registered = {c.dest: c.help for c in sub._choices_actions}
    assert list(registered) == [c.name for c in COMMANDS]
    assert registered == {c.name: c.help for c in COMMANDS}


def test_a_lazy_module_runs_its_code_on_first_use(tmp_path, monkeypatch):
    (tmp_path / "lazy_probe_mod.py").write_text("import sys\nsys.lazy_probe_ran = True\nVALUE = 3\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delattr(sys, "lazy_probe_ran", raising=False)
    mod = lazy_module("lazy_probe_mod")
    try:
        assert not hasattr(sys, "lazy_probe_ran")
        assert mod.VALUE == 3 and sys.lazy_probe_ran
    finally:
        sys.modules.pop("lazy_probe_mod", None)


def test_startup_ratios_meet_the_targets():
    r = measure_startup(repeats=5)
    assert set(r["seconds"]) == {"numpy", "casadi", "version", "help", "sim"}
    for name, base, limit in STARTUP_TARGETS:
        t = r["targets"][f"{name}_vs_{base}"]
        assert t["ratio"] == pytest.approx(r["seconds"][name] / r["seconds"][base])
        assert t["ratio"] <= limit, f"{name}: {t['ratio']:.2f}x {base} (target {limit}x): {r['seconds']}"


@pytest.mark.slow
def test_a_long_runs_csv_stays_small_and_its_write_cost_is_measured():
    """The 10,000 s run's default CSV is within 2 MB; the time ratio to --decimate 100 is measured and reported
    (``bench --outputs``), not asserted: it hovers around its 1.5x target on this shared machine (issue 26's
    report: the C driver storing every step, not the CSV writer, is the difference)."""
    r = measure_write_cost(full_output=False)
    assert r["csv_bytes"]["default"] <= 2_000_000 < 100 * r["csv_bytes"]["decimate_100"]
    assert r["ratio"] == pytest.approx(r["seconds"]["default"] / r["seconds"]["decimate_100"])
    assert r["met"] == (r["ratio"] <= WRITE_RATIO_TARGET)


def test_bench_states_its_duration_first_and_quick_shortens_it(monkeypatch, capsys):
    seen = {}

    def fake_bench(vehicle, **kwargs):
        seen.update(kwargs)
        raise SystemExit(0)                       # the arguments are what this test is about

    monkeypatch.setattr(cmd_bench, "run_bench", fake_bench)
    for argv in (["bench"], ["bench", "--quick"]):
        seen.clear()
        with pytest.raises(SystemExit):
            main(argv)
        first = capsys.readouterr().err.splitlines()[0]
        if argv == ["bench"]:
            assert "takes 1 to 3 minutes (--quick: about 20 s)" in first and seen["batch_runs"] is None
        else:
            assert "about 20 s" in first and seen["batch_runs"] == cmd_bench.QUICK_BATCH_RUNS
            assert seen["cluster_workers"] is None and seen["loop_steps"] < 2000


def test_sim_help_lists_every_controller_and_environment_preset(capsys):
    with pytest.raises(SystemExit):
        main(["sim", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    listed = text.split("--controller CONTROLLER", 2)[2].split(" --gains")[0]
    assert all(c in listed for c in CONTROLLERS) and "backstepping-ndo-rate" in listed
    assert f"a preset ({', '.join(PRESETS)})" in text
