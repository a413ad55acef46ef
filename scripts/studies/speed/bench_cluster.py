"""Throughput of a Dask LocalCluster beside the in-process batch, and the per-task costs behind "Scaling on paper".

:func:`measure_cluster` runs the bench's batch again (the same runs, the same
model-error factors) as chunks on a LocalCluster of N worker processes, each
chunk a batch on cores / N threads, and reports steps per second over the
chunks (the cluster's start and the workers' first load of the library are
not timed: a long sweep pays them once). The in-process batch of the same
runs is timed alternately with the cluster, half the chunks at a time, so
that both see the same load of a shared machine. It also times no-op tasks (the
round trip a chunk costs beyond its runs) and measures the bytes of a
sweep's per-run result.
"""

from __future__ import annotations

import dataclasses
import pickle
import time

import numpy as np

from ....codegen.library import simd_supported
from ....codegen.shipping import ShippedStep, install_step
from ....control.reference import Reference
from ....model.parameters import Vehicle
from ...simulation.batch import run_batch
from ...simulation.settings import SimSettings
from ..robustness.chunks import StudyJob, make_chunks, run_chunk, ship
from ..robustness.cluster import dask_available, open_cluster
from ..robustness.plants import MonteCarloSpec

#: Runs per chunk of the cluster bench: a multiple of 2 threads x 8 SIMD lanes, so that no lane idles.
BENCH_CHUNK_RUNS = 64
#: No-op tasks timed for the per-task overhead.
NOOP_TASKS = 200


@dataclasses.dataclass(frozen=True)
class BenchJob:
    """The bench's batch, to be cut into chunks: runs differ only in their model-error factors ``unc``."""

    vehicle: Vehicle
    ref: Reference
    settings: SimSettings
    unc: np.ndarray
    decimate: int
    shipped: ShippedStep
    n_threads: int | None


def bench_chunk(job: BenchJob, chunk) -> int:
    """Run the bench runs ``chunk.lo`` ... ``chunk.hi - 1``; return the steps computed."""
    install_step(job.shipped)
    b = run_batch(job.vehicle, job.ref, job.settings, unc=job.unc[chunk.lo:chunk.hi], decimate=job.decimate,
                  n_threads=job.n_threads)
    return b.total_steps


def noop_chunk(job, chunk) -> int:
    """A task that does nothing (its round trip is the per-chunk overhead)."""
    return chunk.index


def result_bytes_per_run(vehicle: Vehicle, ref: Reference, settings: SimSettings, runs: int = 4) -> float:
    """Pickled bytes per run of a chunk's result (the per-run rows a worker sends back)."""
    short = dataclasses.replace(settings, t_final=min(settings.t_final, 70.0))
    job = StudyJob(vehicle, ref, ({"controller": short.controller},), (short,), MonteCarloSpec(n=runs), {}, 60.0, 50,
                   ship(vehicle, [short.controller]))
    res = run_chunk(job, make_chunks(1, runs, runs)[0])
    return len(pickle.dumps(res["rows"])) / runs


#: Machine counts of the expected-efficiency table.
MACHINES = (1, 4, 16, 64, 256, 1024)


def expected_efficiency(chunk_s: float, latency_s: float, tasks_per_s: float, machines=MACHINES) -> dict:
    """Expected parallel efficiency of N worker machines, each like this one, on a long sweep.

    Parameters
    ----------
    chunk_s : float
        Compute time of one chunk on one machine, s.
    latency_s : float
        Round trip of one task (counted in full per chunk: pessimistic, since Dask
        queues the next task on a worker before the last one ends).
    tasks_per_s : float
        Tasks the scheduler and client complete per second (measured with no-op tasks).
    machines : sequence of int

    Returns
    -------
    dict
        N -> efficiency ``chunk_s / (chunk_s + latency_s) * min(1, tasks_per_s * chunk_s / N)``:
        the per-chunk overhead, then the scheduler's limit (N machines need N / chunk_s tasks
        a second). A sweep of M chunks also loses ``1 - M / (N ceil(M / N))`` to its last round.
    """
    per_chunk = chunk_s / (chunk_s + latency_s)
    return {int(n): per_chunk * min(1.0, tasks_per_s * chunk_s / n) for n in machines}


def measure_cluster(vehicle: Vehicle, ref: Reference, settings: SimSettings, unc, decimate: int,
                    workers: int = 2) -> dict | None:
    """The bench's batch on a LocalCluster of ``workers`` processes.

    Parameters
    ----------
    vehicle, ref, settings
        As the bench's batch.
    unc : numpy.ndarray
        (N, 2) model-error factors of the runs.
    decimate : int
    workers : int

    Returns
    -------
    dict or None
        None when dask is not installed; else ``cluster_steps_per_s``, ``cluster_wall_s``,
        ``cluster_vs_batch`` (over the in-process batch of the same chunks' runs, timed
        alternately with the cluster: ``cluster_batch_steps_per_s``),
        ``cluster_workers``, ``cluster_chunks``, ``cluster_chunk_runs``,
        ``cluster_task_latency_ms`` (median round trip of one no-op task),
        ``cluster_noop_tasks_per_s`` (no-op tasks completed per second in one map of many),
        ``cluster_result_bytes_per_run``, ``cluster_simd`` (both sides ran the default batch path:
        SIMD lanes when the CPU has them, as ``montecarlo``), ``cluster_chunk_s`` (one chunk of the in-process
        batch on this machine) and ``cluster_expected_efficiency`` (:func:`expected_efficiency`).
    """
    if not dask_available():
        return None
    unc = np.asarray(unc, dtype=float)
    n = len(unc)
    with open_cluster(f"local:{workers}") as ex:
        job = BenchJob(vehicle, ref, settings, unc, decimate, ship(vehicle, [settings.controller])[0], ex.n_threads)
        warm = make_chunks(1, workers, 1)                 # every worker loads the library (not timed)
        list(ex.map(bench_chunk, dataclasses.replace(job, settings=dataclasses.replace(settings, t_final=1.0)), warm))
        chunks = make_chunks(1, n, BENCH_CHUNK_RUNS)
        steps, wall, local_steps, local_wall = 0, 0.0, 0, 0.0
        for part in (chunks[0::2], chunks[1::2]):          # alternate, so both see the same machine load
            for c in part:
                t0 = time.perf_counter()
                local_steps += run_batch(vehicle, ref, settings, unc=unc[c.lo:c.hi], decimate=decimate).total_steps
                local_wall += time.perf_counter() - t0
            t0 = time.perf_counter()
            steps += sum(r for _, r in ex.map(bench_chunk, job, part))
            wall += time.perf_counter() - t0
        noop = make_chunks(1, NOOP_TASKS, 1)
        t0 = time.perf_counter()
        list(ex.map(noop_chunk, None, noop))
        per_task = (time.perf_counter() - t0) / NOOP_TASKS
        lat = []
        for c in noop[:20]:
            t0 = time.perf_counter()
            ex.client.submit(noop_chunk, None, c, pure=False).result()
            lat.append(time.perf_counter() - t0)
    chunk_s = local_wall / len(chunks)
    latency = float(np.median(lat))
    return {"cluster_steps_per_s": steps / wall, "cluster_wall_s": wall, "cluster_workers": workers,
            "cluster_chunk_s": chunk_s, "cluster_simd": simd_supported(),
            "cluster_expected_efficiency": expected_efficiency(chunk_s, latency, 1.0 / per_task),
            "cluster_vs_batch": (steps / wall) / (local_steps / local_wall), "cluster_batch_steps_per_s": local_steps / local_wall,
            "cluster_chunks": len(chunks), "cluster_chunk_runs": BENCH_CHUNK_RUNS,
            "cluster_task_latency_ms": latency * 1e3, "cluster_noop_tasks_per_s": 1.0 / per_task,
            "cluster_result_bytes_per_run": result_bytes_per_run(vehicle, ref, settings)}
