"""Issue 25 class 9: the smaller defects, each one line and exit 2 (or an honest result), in-process."""

import json

import pytest
from auvdepth.scripts.cli import main

HUGE = "9" * 20


@pytest.mark.parametrize("argv, needle", [
    (["check-gains", "--controller", "backstepping-ndo-rate", "--rate", "1e308"], "--rate"),
    (["check-gains", "--controller", "backstepping-ndo-rate", "--rate", "1e-300"], "--rate"),
    (["montecarlo", "-n", "2", "--t-final", "0.1", "--cluster", "tls://a:1", "--no-progress"], "tls://"),
    (["montecarlo", "-n", "2", "--t-final", "0.1", "--cluster", "tcp://a:b:1", "--no-progress"], "--cluster"),
    (["montecarlo", "-n", "2", "--t-final", "0.1", "--cluster", "tcp://a:99999", "--no-progress"], "65535"),
    (["sweep", "SPEC", "--cluster", "tcp://a:b:1", "--no-progress"], "--cluster"),
    (["sim", "constant", "--t-final", "0.1", "--decimate", HUGE, "--no-plot"], "--decimate"),
    (["sim", "--open-loop", "--t-final", "1e308", "--no-plot"], "--t-final"),
    (["sim", "constant", "--t-final", "0.1", "--gains", "k1=3,k1=4", "--no-plot"], "given twice"),
    (["check-gains", "--eps", "eps1=1e308"], "eps1"),
    (["montecarlo", "-n", "2", "--t-final", "0.1", "--gains", "k1=1e308", "--no-progress"], "--force"),
    (["regen", "--substeps", HUGE * 4], "--substeps"),
    (["sim", "\x1b[2J" + "x" * 100_000, "--t-final", "0.1", "--no-plot"], "too long"),
])
def test_one_line_exit_2(tmp_path, capsys, argv, needle):
    if "SPEC" in argv:
        spec = tmp_path / "s.toml"
        spec.write_text('scenario = "constant"\nt_final = 0.1\nplants_per_cell = 1\n[plot]\npairs = []\n')
        argv = [str(spec) if a == "SPEC" else a for a in argv]
    code = main([*argv, "--out", str(tmp_path / "o")] if argv[0] not in ("check-gains", "regen") else argv)
    err = capsys.readouterr().err.strip().splitlines()
    errors = [ln for ln in err if ": error:" in ln]
    assert code == 2 and len(errors) == 1, err
    assert needle in errors[0] and errors[0].isprintable() and len(errors[0]) < 1500, errors[0][:300]


def test_montecarlo_within_the_transient_reports_no_metrics(tmp_path, capsys):
    assert main(["montecarlo", "-n", "2", "--t-final", "0.5", "--no-progress", "--json", "--out", str(tmp_path)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["max_abs_error_m"]["max"] != 0.0          # NaN (no samples), never a perfect 0
    assert "transient" in doc["metrics_note"]


def test_check_gains_with_an_infinite_bound_does_not_pass():
    from auvdepth.control.gain_conditions import GainCheck
    ok = GainCheck([], {}, {}, {}, "printed", 1.0, float("inf"), float("inf"), False, None)
    assert not ok.ok


def test_a_non_writable_figures_out_fails_before_the_runs(tmp_path, capsys):
    import os
    if os.geteuid() == 0:
        pytest.skip("root writes everywhere")
    out = tmp_path / "ro"
    out.mkdir()
    os.chmod(out, 0o500)
    try:
        code = main(["figures", "--quick", "--out", str(out)])
    finally:
        os.chmod(out, 0o700)
    err = capsys.readouterr().err
    assert code == 2 and "not writable" in err and "run 1" not in err
