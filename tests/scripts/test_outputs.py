"""Sim outputs others can read (issue 26): a 300 s CSV within 2 MB by default, every row with
``--full-output``, the same metrics either way, a warning when the output folder passes 1 GB."""

import json
import subprocess
import sys

import numpy as np
import pytest
from auvdepth.files import atomic_savetxt
from auvdepth.scripts.simulation.result import output_every, output_rows

pytestmark = pytest.mark.compiles


def sim(out, *args):
    r = subprocess.run([sys.executable, "-m", "auvdepth", "sim", "composite", "--no-plot", "--json", "--out", str(out),
                        *args], capture_output=True, text=True, check=True)
    return json.loads(r.stdout), r.stderr


def data_rows(path):
    return [ln for ln in path.read_text().splitlines() if ln and not ln.startswith("#") and not ln.startswith("t [s]")]


@pytest.mark.parametrize("extra", [(), ("--environment", "realistic")])
def test_a_300s_csv_is_at_most_2_mb_and_full_output_keeps_every_row(tmp_path, extra):
    short, _ = sim(tmp_path, "--name", "short", *extra)
    full, _ = sim(tmp_path, "--name", "full", "--full-output", *extra)
    small, big = tmp_path / "short.csv", tmp_path / "full.csv"
    assert small.stat().st_size <= 2_000_000 < big.stat().st_size
    assert len(data_rows(big)) == 30_000 and full["timeseries_every"] == 1
    k = short["timeseries_every"]
    assert k > 1 and len(data_rows(small)) == len(range(0, 30_000, k)) + (29_999 % k != 0)
    assert f"# rows: 1 in {k} of the run's 30000" in small.read_text()[:300]
    assert short["metrics"] == full["metrics"]                  # computed over every step either way
    assert data_rows(small)[1] == data_rows(big)[k] and data_rows(small)[-1] == data_rows(big)[-1]


def test_a_short_run_keeps_every_row(tmp_path):
    d, _ = sim(tmp_path, "--t-final", "20")
    assert d["timeseries_every"] == 1 and len(data_rows(tmp_path / d["timeseries_csv"].split("/")[-1])) == 2000


def test_sim_warns_when_the_output_folder_passes_1_gb(tmp_path):
    _, quiet = sim(tmp_path, "--t-final", "1")
    assert "GiB" not in quiet
    with open(tmp_path / "old_runs.bin", "wb") as f:              # sparse: no disk used
        f.truncate((1 << 30) + 1)
    _, err = sim(tmp_path, "--t-final", "1")
    line = next(ln for ln in err.splitlines() if "GiB" in ln)
    assert line.startswith("auvdepth sim: warning:") and str(tmp_path) in line and "--out" in line


def test_the_writer_writes_what_numpy_savetxt_writes(tmp_path):
    data = np.vstack([np.random.default_rng(1).normal(size=(5000, 7)) * 1e5, [[np.nan, np.inf, -0.0, 1e-300, 0, 1, -2]]])
    atomic_savetxt(tmp_path / "a.csv", data, header="# head\nc1,c2")
    np.savetxt(tmp_path / "b.csv", data, delimiter=",", header="# head\nc1,c2", comments="", fmt="%.10g")
    assert (tmp_path / "a.csv").read_text() == (tmp_path / "b.csv").read_text()


def test_the_row_stride_fits_the_budget_and_keeps_the_last_row():
    assert output_every(100, 40) == 1 and output_every(10**6, 40, full_output=True) == 1
    k = output_every(30_000, 40, max_bytes=1_800_000)
    assert -(-30_000 // k) * 40 * 17 <= 1_800_000 < -(-30_000 // (k - 1)) * 40 * 17
    assert output_rows(10, 4).tolist() == [0, 4, 8, 9] and output_rows(9, 4).tolist() == [0, 4, 8]



def test_a_long_default_run_is_stored_at_the_csv_stride_with_every_step_in_its_metrics(monkeypatch, tmp_path, capsys):
    """Issue 26: writing a 10,000 s run must cost at most 1.5x its --decimate 100 twin, so the default run is
    stored decimated at the source (the CSV's stride, the last row kept) while its metrics, the at-rate
    fraction included, still come from every step: the same numbers as the --full-output run."""
    from auvdepth.scripts.cli import cmd_sim, main
    seen, real = [], cmd_sim.simulate

    def spy(vehicle, ref, settings, backend="generated", **kw):
        seen.append(settings.decimate)
        return real(vehicle, ref, settings, backend, **kw)

    monkeypatch.setattr(cmd_sim, "simulate", spy)
    out = {}
    for name, extra in (("short", ()), ("full", ("--full-output",))):
        assert main(["sim", "constant", "--t-final", "400", "--no-plot", "--json", "--out", str(tmp_path),
                     "--name", name, *extra]) == 0
        out[name] = json.loads(capsys.readouterr().out)
    k = out["short"]["timeseries_every"]
    assert seen == [k, 1] and k > 1                            # the default run stored 1 row in k at the source
    assert out["short"]["metrics"] == out["full"]["metrics"]
    assert out["short"]["extra_metrics"] == out["full"]["extra_metrics"]
    assert out["full"]["extra_metrics"]["rate_limited_fraction_after_150s"] is not None
    small, big = data_rows(tmp_path / "short.csv"), data_rows(tmp_path / "full.csv")
    assert small == big[::k] + ([big[-1]] if (len(big) - 1) % k else [])
    assert f"# rows: 1 in {k} of the run's {len(big)}, and the last" in (tmp_path / "short.csv").read_text()[:300]
