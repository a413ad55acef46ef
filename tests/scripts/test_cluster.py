"""Studies on a Dask LocalCluster (issue 15): the same runs as in-process, and nothing lost when a worker dies."""

import json
import os
import pathlib
import signal
import subprocess
import sys
import textwrap

import pytest

pytest.importorskip("distributed", reason="dask.distributed is not installed: pip install 'auvdepth[cluster]'")

from auvdepth.control import reference as R
from auvdepth.scripts.simulation.settings import SimSettings
from auvdepth.scripts.studies.robustness import chunks as C
from auvdepth.scripts.studies.robustness.cluster import LocalExecutor, open_cluster
from auvdepth.scripts.studies.robustness.montecarlo import MonteCarloSpec, run_montecarlo
from auvdepth.scripts.studies.robustness.sweep import run_sweep
from auvdepth.scripts.studies.robustness.sweep_spec import load_sweep
from dask.distributed import LocalCluster

pytestmark = pytest.mark.compiles

SPEC = """
name = "kill"
scenario = "composite"
t_final = 300
plants_per_cell = 12
chunk_runs = 4
[grid]
controller = ["backstepping-ndo", "pid"]
x_m_rate_max = [0.1, 0.5]
[sample]
buoyancy_offset = {low = -0.2, high = 0.2}
"""


def mc(tmp_path, cluster):
    out = tmp_path / cluster.replace(":", "_")
    r = subprocess.run([sys.executable, "-m", "auvdepth", "montecarlo", "-n", "12", "--seed", "5", "--scenario",
                        "constant", "--t-final", "65", "--json", "--cluster", cluster, "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    table = pathlib.Path(s.pop("runs_csv")).read_text()
    for k in ("summary_json", "figure_png", "reproduce"):         # file paths (the folders differ)
        s.pop(k)
    return s, table


def test_montecarlo_on_two_workers_equals_in_process(tmp_path):
    """Same seed: the same summary and the same per-run table, bit for bit (floats written by repr)."""
    local, local_table = mc(tmp_path, "local")
    dask2, dask2_table = mc(tmp_path, "local:2")
    assert local == dask2
    assert local_table == dask2_table
    assert len([ln for ln in local_table.splitlines() if not ln.startswith("#")]) == 13     # header + 12 runs


def test_a_killed_worker_loses_and_duplicates_no_run(vehicle, tmp_path):
    p = tmp_path / "kill.toml"
    p.write_text(textwrap.dedent(SPEC))
    spec = load_sweep(p)
    reference = run_sweep(vehicle, spec, tmp_path / "local", LocalExecutor())
    killed = {}
    with open_cluster("local:2") as ex:
        before = ex.workers()

        def kill_one_after_the_first_chunk(runs):
            if not killed:
                busy = {a: [k for k in keys if "chunk" in str(k)] for a, keys in ex.client.processing().items()}
                addr = max(busy, key=lambda a: len(busy[a]))
                killed.update(addr=addr, pid=before[addr], chunks=busy[addr])
                os.kill(before[addr], signal.SIGKILL)     # its chunks must run again; the nanny starts a new worker

        s = run_sweep(vehicle, spec, tmp_path / "dask", ex, progress=kill_one_after_the_first_chunk)
        after = ex.workers()
    assert killed["chunks"], "the killed worker was running no chunk"
    assert killed["pid"] not in after.values()
    assert s["runs"] == reference["runs"] == 48 and s["chunks_run"] == 12
    table = (tmp_path / "dask" / "runs.csv").read_text()
    assert table == (tmp_path / "local" / "runs.csv").read_text()
    cols, rows = C.parse_rows(table)
    assert sorted(r[cols.index("run")] for r in rows) == list(range(48))


def test_an_existing_scheduler_by_address(vehicle):
    """--cluster tcp://HOST:PORT: connect to a running scheduler (here a LocalCluster started by the test)."""
    s, spec = SimSettings(t_final=65.0), MonteCarloSpec(n=40, seed=9)
    local = run_montecarlo(vehicle, R.constant(10.0), s, spec)
    with LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=":0") as cluster, open_cluster(cluster.scheduler_address) as ex:
        assert ex.choice.kind == "scheduler" and ex.n_threads is None
        remote = run_montecarlo(vehicle, R.constant(10.0), s, spec, executor=ex)
    assert C.format_rows(local["columns"], local["rows"]) == C.format_rows(remote["columns"], remote["rows"])
    assert local["summary"] == remote["summary"]


def test_the_local_cluster_starts_beside_the_command_and_its_workers_are_warmed():
    """Issue 24: open_cluster returns while the LocalCluster starts in a thread of its own; once up, every
    worker has imported what a chunk runs before any chunk is sent, and one cluster serves every map."""
    with open_cluster("local:2") as ex:
        starting = ex._starting
        assert starting is not None                       # returned before waiting for the start
        loaded = ex.client.run(lambda: "auvdepth.scripts.studies.robustness.chunks" in sys.modules)
        assert starting is not None and not starting.is_alive() and ex._starting is None
        assert list(loaded.values()) == [True, True]
        pids = ex.workers()
        for _ in range(2):                                # two maps, one cluster: the same worker processes
            done = [c.index for c, _ in ex.map(_index, None, C.make_chunks(1, 4, 1))]
            assert sorted(done) == [0, 1, 2, 3] and ex.workers() == pids


def _index(job, chunk):
    return chunk.index
