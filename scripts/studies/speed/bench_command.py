"""The whole command around its kernel, and the lane batch on 1 and 2 threads (issue 24).

:func:`measure_montecarlo_command` runs ``auvdepth montecarlo -n N --no-plot`` in a fresh interpreter and
takes its wall time apart: start-up (the interpreter and the imports, up to the command's entry), the
phases the command marks itself (:mod:`auvdepth.scripts.phases`: cluster start, compile check, drawing,
batch inputs, batch, per-run results, writing, plotting) and the rest.  ``batch`` is the lane batch's own
time (the C calls), so ``montecarlo_wall_over_batch`` is the whole command over its kernel, measured in
one run.  With ``--cluster local:2`` beside the in-process run, ``cluster_wall_over_inprocess``.

:func:`measure_threads` times the lane batch alone (the library's batch call on prepared inputs) on 1 and
on 2 threads, alternately, the fastest of a few rounds each, and explains the difference with what the
process's clocks can tell apart on a shared machine:

- ``thread_efficiency``: the 1-thread time per run-step over 2 x the 2-thread time (1 = perfect);
- ``thread_cpu_efficiency``: the same with CPU time per run-step: below 1 only if the two threads slow
  each other (false sharing, memory, a lower clock with both cores busy);
- ``thread_cpu_share``: CPU time of the 2-thread batch over 2 x its wall time: below 1 when the threads
  waited for a core (other jobs on the machine, or a pool that leaves a thread idle);
- ``thread_openblas_cpu_s``: CPU time of this process's other threads (OpenBLAS's) during that batch;
- ``thread_output_writes_share``: the share of a run-step's CPU time (1 thread) that writing the decimated
  series costs (against the same batch without it);
- ``thread_load``: the 1-minute load average, before and after.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np

from ....codegen.library import compiled_step, simd_supported
from ...phases import PHASES, PHASES_ENV
from ...simulation.settings import step_inputs
from ..robustness.cluster import dask_available
from .targets import target_rows

__all__ = ["COMMAND_TARGETS", "COMMAND_TARGET_ROWS", "command_breakdown", "command_targets", "measure_montecarlo_command",
           "measure_threads", "print_command_breakdown"]

#: Issue 24's targets (reported against, never asserted): the 2-thread lane batch's parallel efficiency
#: (at most 1.3 x the ideal time, i.e. 1 / 1.3), ``montecarlo -n 1000 --no-plot``'s wall time over its
#: batch, ``montecarlo -n 4000 --cluster local:2``'s wall time over the in-process one.
COMMAND_TARGETS = {"thread_efficiency_min": 1 / 1.3, "montecarlo_wall_over_batch_max": 1.5,
                   "cluster_wall_over_inprocess_max": 1.25}
#: Their rows (:func:`.targets.target_rows`): name, measured key, direction, limit, its text.
COMMAND_TARGET_ROWS = (("thread_efficiency", "thread_efficiency", ">=", "thread_efficiency_min", "{:.2f}"),
                       ("montecarlo_wall_over_batch", "montecarlo_wall_over_batch", "<=", "montecarlo_wall_over_batch_max",
                        "{:g}x"),
                       ("cluster_wall_over_inprocess", "cluster_wall_over_inprocess", "<=",
                        "cluster_wall_over_inprocess_max", "{:g}x"))
#: Runs of the batch :func:`measure_threads` times (16 lane groups of 8: both threads always busy).
THREAD_RUNS = 128
#: The 1-minute load average above which a 2-core machine's 2-thread timing says more about the other jobs.
QUIET_LOAD = 1.5


def _thread_cpu() -> dict:
    """CPU seconds of each thread of this process (``/proc/self/task``), by thread id."""
    out = {}
    tick = os.sysconf("SC_CLK_TCK")
    for tid in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{tid}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
        except OSError:                        # a thread that ended meanwhile
            continue
        out[int(tid)] = (int(fields[11]) + int(fields[12])) / tick
    return out


def measure_threads(vehicle, ref, settings, unc, decimate: int = 100, rounds: int = 3) -> dict:
    """The lane batch alone on 1 and 2 threads (module docstring); ``unc`` (N, 2) gives the runs."""
    cs = compiled_step(vehicle, settings.controller, settings.substeps)
    inputs = [step_inputs(vehicle, ref, dataclasses.replace(settings, fq_scale=float(f), gq_scale=float(g)))
              for f, g in unc]
    cs.batch(inputs[:1], settings.n_steps, decimate, n_threads=1, simd=True)      # load, untimed
    best = {1: (np.inf, np.inf), 2: (np.inf, np.inf), "no series": (np.inf, np.inf)}
    other_cpu, load = np.inf, [os.getloadavg()[0]]
    main = threading.get_native_id()
    for _ in range(rounds):
        for n in (1, 2, "no series"):             # the last: 1 thread without the decimated series
            before = _thread_cpu()
            start, cpu = time.perf_counter(), time.process_time()
            out = cs.batch(inputs, settings.n_steps, decimate, n_threads=2 if n == 2 else 1, simd=True,
                           series=n != "no series")
            wall, cpu = time.perf_counter() - start, time.process_time() - cpu
            after = _thread_cpu()
            steps = int(np.sum(out.n_done))
            best[n] = min(best[n], (wall / steps, cpu / steps))
            if n == 2:
                other_cpu = min(other_cpu, sum(after[t] - before.get(t, 0.0) for t in after if t != main))
    load.append(os.getloadavg()[0])
    (w1, c1), (w2, c2) = best[1], best[2]
    return {"thread_efficiency": w1 / (2 * w2), "thread_cpu_efficiency": c1 / c2, "thread_cpu_share": c2 / (2 * w2),
            "thread_ns_per_run_step_1": w1 * 1e9, "thread_ns_per_run_step_2": 2 * w2 * 1e9,
            "thread_output_writes_share": 1 - best["no series"][1] / c1,
            "thread_openblas_cpu_s": float(other_cpu), "thread_load": load, "thread_runs": len(inputs),
            "thread_efficiency_measurable": max(load) <= QUIET_LOAD}


def _command(argv: list, out: str) -> dict:
    """Run ``auvdepth argv`` in a fresh interpreter; its wall time, start-up and phases."""
    record = os.path.join(out, "phases.json")
    env = dict(os.environ, **{PHASES_ENV: record})
    start = time.time()
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "auvdepth", *argv, "--out", out], check=True, env=env,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    with open(record) as fh:
        r = json.load(fh)
    seconds = {k: r["seconds"].get(k, 0.0) for k in PHASES}
    startup = r["entered"] - start
    return {"wall_s": wall, "startup_s": startup, "phases_s": seconds,
            "other_s": wall - startup - sum(seconds.values())}               # the phases do not nest


def measure_montecarlo_command(runs: int = 1000, cluster_runs: int | None = 4000, workers: int = 2,
                               extra: tuple = ()) -> dict:
    """``montecarlo -n runs --no-plot`` in a fresh interpreter, taken apart (module docstring); with
    ``cluster_runs``, ``montecarlo -n cluster_runs --no-plot`` in-process and on ``--cluster local:workers``.
    ``extra``: more options of every command (the bench's ``--vehicle`` and ``--controller``)."""
    base = ["montecarlo", "--no-plot", "--no-progress", "--allow-failures", *extra]
    with tempfile.TemporaryDirectory(prefix="auvdepth-bench-mc-") as out:
        _command([*base, "-n", "16", "--t-final", "10"], out)          # compile or load the library, untimed
        mc = _command([*base, "-n", str(runs)], out)
        res = {"montecarlo_command_runs": runs, "montecarlo_command_wall_s": mc["wall_s"],
               "montecarlo_command_startup_s": mc["startup_s"], "montecarlo_command_phases_s": mc["phases_s"],
               "montecarlo_command_other_s": mc["other_s"], "montecarlo_batch_s": mc["phases_s"]["batch"],
               "montecarlo_wall_over_batch": mc["wall_s"] / mc["phases_s"]["batch"]}
        if cluster_runs:
            local = _command([*base, "-n", str(cluster_runs)], out)
            dask = _command([*base, "-n", str(cluster_runs), "--cluster", f"local:{workers}"], out)
            res.update(cluster_command_runs=cluster_runs, cluster_command_inprocess_wall_s=local["wall_s"],
                       cluster_command_wall_s=dask["wall_s"], cluster_start_s=dask["phases_s"]["cluster start"],
                       cluster_command_phases_s=dask["phases_s"],
                       cluster_wall_over_inprocess=dask["wall_s"] / local["wall_s"])
    res["load_after"] = os.getloadavg()[0]
    return res


def command_breakdown(vehicle, ref, settings, say, *, runs: int, cluster: bool, threads: int) -> dict:
    """The bench's part of issue 24: the lane batch on 1 and 2 threads (with 2 or more cores and SIMD lanes),
    then ``montecarlo -n runs`` taken apart, and with ``cluster`` (and ``runs`` >= 1000: not ``bench
    --quick``) 4000 runs in-process and on a LocalCluster of 2."""
    quick = runs < 1000
    out = {}
    if threads >= 2 and simd_supported():
        say(f"timing the lane batch alone on 1 and 2 threads ({THREAD_RUNS} runs, interleaved)")
        unc = np.random.default_rng(0).uniform(0.7, 1.3, size=(THREAD_RUNS, 2))
        out.update(measure_threads(vehicle, ref, settings, unc, rounds=2 if quick else 3))
    say(f"timing `montecarlo -n {runs} --no-plot` in a fresh interpreter, by phase"
        + ("" if quick or not cluster else ", then -n 4000 in-process and on --cluster local:2"))
    extra = ("--vehicle", str(vehicle.source), "--controller", settings.controller)
    out.update(measure_montecarlo_command(runs, None if quick or not cluster or not dask_available() else 4000,
                                          extra=extra))
    return out


def command_targets(r: dict) -> dict:
    """The rows of :data:`COMMAND_TARGETS` that ``r`` measured: ``{name: (target, measured, met)}``."""
    return target_rows(r, COMMAND_TARGET_ROWS, COMMAND_TARGETS)


def _met(met: dict, key: str) -> str:
    m = met.get(key)
    return f"target {m['target']}: {'met' if m['met'] else 'NOT MET'}" if m else ""


def print_command_breakdown(r: dict, met: dict) -> None:
    """The human lines of :func:`command_breakdown`'s measurements (nothing where they were not taken)."""
    if "thread_efficiency" in r:
        load = "/".join(f"{x:.1f}" for x in r["thread_load"])
        print(f"lane batch alone, {r['thread_runs']} runs: 1 thread {r['thread_ns_per_run_step_1']:.1f}, 2 threads "
              f"{r['thread_ns_per_run_step_2']:.1f} thread-ns per run-step: efficiency {100 * r['thread_efficiency']:.0f} % "
              f"({_met(met, 'thread_efficiency')}) at load {load}"
              + ("" if r["thread_efficiency_measurable"] else f" (above {QUIET_LOAD:g}: the other jobs' share, not ours)"))
        print(f"  CPU per run-step, 1 / 2 threads: {100 * r['thread_cpu_efficiency']:.0f} % (the threads do not slow "
              f"each other if ~100 %); CPU share of the 2-thread batch {100 * r['thread_cpu_share']:.0f} % of 2 cores; "
              f"other threads (OpenBLAS) {r['thread_openblas_cpu_s']:.2f} s CPU; the series' writes "
              f"{100 * r['thread_output_writes_share']:.0f} % of a run-step")
    if "montecarlo_wall_over_batch" in r:
        parts = ", ".join(f"{k} {v:.2f}" for k, v in r["montecarlo_command_phases_s"].items() if v)
        print(f"montecarlo -n {r['montecarlo_command_runs']} --no-plot: wall {r['montecarlo_command_wall_s']:.2f} s = "
              f"{r['montecarlo_wall_over_batch']:.2f}x its batch ({r['montecarlo_batch_s']:.2f} s; "
              f"{_met(met, 'montecarlo_wall_over_batch')})")
        print(f"  start-up {r['montecarlo_command_startup_s']:.2f} s, {parts}, rest {r['montecarlo_command_other_s']:.2f} s")
    if "cluster_wall_over_inprocess" in r:
        print(f"montecarlo -n {r['cluster_command_runs']} --no-plot: --cluster local:2 {r['cluster_command_wall_s']:.2f} s "
              f"/ in-process {r['cluster_command_inprocess_wall_s']:.2f} s = {r['cluster_wall_over_inprocess']:.2f}x "
              f"({_met(met, 'cluster_wall_over_inprocess')}); the cluster's start cost {r['cluster_start_s']:.2f} s "
              f"beyond what the command did meanwhile")
