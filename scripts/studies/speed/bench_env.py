"""The environment Monte Carlo in SIMD lanes beside its scalar driver and the plain SIMD Monte Carlo.

:func:`measure_env_lanes` runs the same Monte Carlo study (the bench's composite scenario, the same
drawn plants) three times, one right after the other in one process:

1. without an environment, in the plain SIMD lanes (:mod:`auvdepth.codegen.simd`);
2. with the ``realistic`` environment, its estimator and the depth-envelope supervisor on, in the
   environment lanes (:mod:`auvdepth.codegen.env_lanes`);
3. the same environment study on the scalar environment driver (``env_driver.c``).

The cost is the CPU time of the whole study (all threads; on a shared machine the wall time also
counts the other jobs), per run-step: ``env_simd_speedup`` is 3 over 2 (target >= 3),
``env_simd_vs_plain_simd`` is 2 over 1 (target <= 1.5). 2 and 3 are also compared run by run (the
same failures, metrics within the lanes' bound).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from ....codegen.simd import simd_supported
from ...simulation.environment import load_environment
from ..robustness.montecarlo import MonteCarloSpec, run_montecarlo

__all__ = ["ENV_LANE_KEYS", "ENV_LANE_TARGETS", "SUPERVISOR_ENVELOPE", "measure_env_lanes"]

#: The depth envelope of the supervised runs, m (the composite reference flies 5 to 30 m).
SUPERVISOR_ENVELOPE = (0.5, 100.0)
#: Most runs of each of the three studies (the scalar environment study is the long one).
MAX_RUNS = 256
#: Targets of issue 24 (reported against, never asserted).
ENV_LANE_TARGETS = {"env_simd_speedup_min": 3.0, "env_simd_vs_plain_simd_max": 1.5}
#: The keys :func:`measure_env_lanes` returns.
ENV_LANE_KEYS = ("env_lanes_runs", "env_lanes_estimator", "env_lanes_envelope", "plain_simd_cpu_s",
                 "env_simd_cpu_s", "env_scalar_cpu_s", "plain_simd_ns_per_run_step", "env_simd_ns_per_run_step",
                 "env_scalar_ns_per_run_step", "env_simd_speedup", "env_simd_vs_plain_simd",
                 "env_simd_same_failures", "env_simd_max_rel_metric_diff")


def _run_steps(res: dict, n_steps: int, dt: float) -> int:
    """Plant steps the study's runs took (a failed run stops at its failure)."""
    failed = res["fail_code"] != 0
    steps = np.where(failed, np.rint(np.nan_to_num(res["fail_time"]) / dt), n_steps)
    return int(steps.sum())


def _timed(vehicle, ref, settings, spec, simd) -> tuple:
    """One study's result and its CPU time, s."""
    start = time.process_time()
    res = run_montecarlo(vehicle, ref, settings, spec, simd=simd)
    return res, time.process_time() - start


def measure_env_lanes(vehicle, ref, settings, runs: int, seed: int = 0) -> dict:
    """The three studies of the module docstring, side by side; ``{}`` on a CPU without lanes.

    Parameters
    ----------
    vehicle, ref, settings
        The bench's vehicle, reference and (paper-setting) settings.
    runs : int
        Runs of each study (at most :data:`MAX_RUNS`).
    seed : int

    Returns
    -------
    dict
        :data:`ENV_LANE_KEYS`.
    """
    if not simd_supported():
        return {}
    spec = MonteCarloSpec(n=min(int(runs), MAX_RUNS), seed=seed)
    env = dataclasses.replace(settings, environment=load_environment("realistic"), envelope=SUPERVISOR_ENVELOPE)
    for s, simd in ((settings, True), (env, True), (env, False)):          # compile (or cache hit) untimed
        run_montecarlo(vehicle, ref, dataclasses.replace(s, t_final=1.0), dataclasses.replace(spec, n=2), simd=simd)
    plain, plain_cpu = _timed(vehicle, ref, settings, spec, True)
    lanes, lanes_cpu = _timed(vehicle, ref, env, spec, True)
    scalar, scalar_cpu = _timed(vehicle, ref, env, spec, False)
    per_step = [cpu / _run_steps(r, s.n_steps, s.dt) * 1e9 for r, cpu, s in
                ((plain, plain_cpu, settings), (lanes, lanes_cpu, env), (scalar, scalar_cpu, env))]
    metric = max(float(np.nanmax(np.abs(lanes[k] - scalar[k]) / np.maximum(np.abs(scalar[k]), 1e-6), initial=0.0))
                 for k in ("rms_error", "max_abs_error", "max_abs_pitch_deg", "max_abs_roll_deg"))
    return {"env_lanes_runs": spec.n, "env_lanes_estimator": env.estimator_used,
            "env_lanes_envelope": list(SUPERVISOR_ENVELOPE), "plain_simd_cpu_s": plain_cpu,
            "env_simd_cpu_s": lanes_cpu, "env_scalar_cpu_s": scalar_cpu, "plain_simd_ns_per_run_step": per_step[0],
            "env_simd_ns_per_run_step": per_step[1], "env_scalar_ns_per_run_step": per_step[2],
            "env_simd_speedup": per_step[2] / per_step[1], "env_simd_vs_plain_simd": per_step[1] / per_step[0],
            "env_simd_same_failures": bool(np.array_equal(lanes["fail_code"], scalar["fail_code"])
                                           and np.array_equal(lanes["fail_time"], scalar["fail_time"], equal_nan=True)),
            "env_simd_max_rel_metric_diff": metric}
