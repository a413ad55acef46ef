"""nmpc in SIMD lanes: what its lane library costs to compile, how it agrees with the scalar driver, its speed.

nmpc's step is the largest the lane emitter writes (about 260 k SX instructions); the emitter writes it in
parts (:mod:`auvdepth.codegen.lane_parts`), and its plain lanes call glibc's scalar transcendentals once
per lane (``Law.lane_math = "exact"``), so they give the scalar library's runs to the bit.

- :func:`lane_compile_cost`: one fresh build of the plain lane library (forced, into the build cache), the
  compiler's CPU seconds and peak memory (``getrusage`` of the child processes);
- :func:`plain_lanes_against_scalar`: one batch of composite runs with model error in the lanes and in the
  scalar driver, run by run (bit identity, the largest relative state difference, failures) and their
  speed side by side on one thread (runs per second, the fastest of a few alternating rounds).

- :func:`environment_lanes_against_scalar` (``--environment``): the same for the environment lanes and the
  scalar environment driver (realistic, complementary estimator).

``python -m auvdepth.scripts.studies.speed.nmpc_lanes --runs 8 --t-final 60 --compile --environment`` prints
them as JSON (docs/simd.md, "nmpc in lanes"); a Monte Carlo's agreement is ``env_agreement --laws nmpc``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import resource
import time

import numpy as np

from ....codegen import simd
from ....codegen.compilation import build
from ....codegen.env_lanes import env_lane_library
from ....codegen.env_library import compiled_env
from ....codegen.lane_parts import PART_INSTRUCTIONS
from ....codegen.library import compiled_step, lane_math
from ....control.laws import NMPC_LAW
from ....control.reference import composite
from ....errors import InputError, one_line_errors
from ....model import load_vehicle
from ....model.parameters import Vehicle
from ...simulation.env_inputs import env_step_inputs
from ...simulation.environment import load_environment
from ...simulation.settings import SimSettings, step_inputs

__all__ = ["environment_lanes_against_scalar", "lane_compile_cost", "main", "plain_lanes_against_scalar"]


def lane_compile_cost(vehicle: Vehicle, controller: str = NMPC_LAW) -> dict:
    """CPU seconds, wall seconds and peak memory of one fresh build of ``controller``'s plain lane library.

    Returns
    -------
    dict
        ``compile_cpu_s`` (user + system of the compiler processes), ``compile_wall_s``,
        ``compile_max_rss_mb`` (the largest child process of this process so far: the compiler, unless an
        earlier child was larger), ``sx_instructions``, ``part_instructions``, ``math``.
    """
    cs = compiled_step(vehicle, controller)
    f = cs._spec.functions[0]
    math = lane_math(controller)
    spec = simd.lane_spec(f, cs._spec.extra_key, math=math)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    build(spec, force=True)                  # into the build cache: the batches after it load this library
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"compile_cpu_s": cpu, "compile_wall_s": wall, "compile_max_rss_mb": after.ru_maxrss / 1024,
            "sx_instructions": f.n_instructions(), "part_instructions": PART_INSTRUCTIONS, "math": math}


def plain_lanes_against_scalar(vehicle: Vehicle, controller: str = NMPC_LAW, runs: int = 8,
                               t_final: float = 60.0, rounds: int = 2) -> dict:
    """``runs`` composite runs (model error drawn in +-20 %, seed 0) in the lanes and in the scalar driver.

    Returns
    -------
    dict
        ``bit_identical`` (every state, output, statistic, failure code and time), ``max_rel_state_diff``
        (over runs, steps and states, relative to max(|x|, 1)), ``fail_codes``; ``scalar_runs_per_s``,
        ``lanes_runs_per_s`` and ``lanes_over_scalar`` on one thread, the fastest of ``rounds``
        alternating rounds; ``runs``, ``n_steps``, ``math``, ``isa``.
    """
    s = SimSettings(controller=controller, t_final=t_final)
    cs = compiled_step(vehicle, controller, s.substeps)
    unc = np.random.default_rng(0).uniform(0.8, 1.2, size=(runs, 2))
    inputs = dict(step_inputs(vehicle, composite(), s), unc=unc)
    lanes = cs.lanes()                                         # built before any clock starts
    walls, out = {False: [], True: []}, {}
    for _ in range(rounds):
        for use_lanes in (False, True):
            started = time.perf_counter()
            out[use_lanes] = cs.batch(inputs, s.n_steps, stats_from=min(60.0, t_final / 2), simd=use_lanes,
                                      n_threads=1)
            walls[use_lanes].append(time.perf_counter() - started)
    a, b = out[False], out[True]
    same = all(np.array_equal(getattr(a, k), getattr(b, k), equal_nan=True)
               for k in ("x", "y", "x_final", "absmax", "rms", "fail_code", "fail_time", "n_written", "n_stat"))
    scalar_rate, lanes_rate = runs / min(walls[False]), runs / min(walls[True])
    return {"bit_identical": bool(same), "max_rel_state_diff": float(np.nanmax(np.abs(b.x - a.x) / np.maximum(np.abs(a.x), 1.0))),
            "fail_codes": a.fail_code.tolist(), "scalar_runs_per_s": scalar_rate, "lanes_runs_per_s": lanes_rate,
            "lanes_over_scalar": lanes_rate / scalar_rate, "runs": runs, "n_steps": s.n_steps, "math": lanes.math,
            "isa": lanes.isa}


def environment_lanes_against_scalar(vehicle: Vehicle, controller: str = NMPC_LAW, runs: int = 8,
                                     t_final: float = 60.0, rounds: int = 2) -> dict:
    """``runs`` composite runs under ``realistic`` with the complementary estimator (seed 1, runs 0..runs-1)
    in the environment lanes and on the scalar environment driver, one thread each, side by side.

    Returns
    -------
    dict
        ``env_bit_identical`` (final states, statistics, failure codes and times, steps done),
        ``env_scalar_cpu_s`` and ``env_lanes_cpu_s`` (this process's CPU, the fastest of ``rounds``
        alternating rounds), ``env_lanes_over_scalar``, ``env_fail_codes``.
    """
    s = SimSettings(controller=controller, t_final=t_final, environment=load_environment("realistic"),
                    estimator="complementary", seed=1)
    inputs = [env_step_inputs(vehicle, composite(), dataclasses.replace(s, run_index=i)) for i in range(runs)]
    env = compiled_env(vehicle, controller, s.substeps, s.estimator_used)
    lanes = env_lane_library(vehicle, controller, s.substeps, s.estimator_used)    # built before any clock starts
    cpu, out = {"scalar": [], "lanes": []}, {}
    for _ in range(rounds):
        for name, library in (("scalar", None), ("lanes", lanes)):
            started = time.process_time()
            out[name] = env.batch(inputs, s.n_steps, series=False, lanes=library, n_threads=1)
            cpu[name].append(time.process_time() - started)
    a, b = out["scalar"], out["lanes"]
    same = all(np.array_equal(getattr(a, k), getattr(b, k), equal_nan=True)
               for k in ("x_final", "absmax", "rms", "fail_code", "fail_time", "n_done"))
    return {"env_bit_identical": bool(same), "env_scalar_cpu_s": min(cpu["scalar"]), "env_lanes_cpu_s": min(cpu["lanes"]),
            "env_lanes_over_scalar": min(cpu["scalar"]) / min(cpu["lanes"]), "env_fail_codes": a.fail_code.tolist()}


def main(argv=None) -> int:
    """Print :func:`plain_lanes_against_scalar` (and, with ``--compile``, :func:`lane_compile_cost`) as JSON."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=8, help="runs of the batch (default 8)")
    p.add_argument("--t-final", type=float, default=60.0, help="seconds per run (default 60)")
    p.add_argument("--compile", action="store_true", help="also time one fresh build of the lane library")
    p.add_argument("--environment", action="store_true",
                   help="also the environment lanes against the scalar environment driver (realistic)")
    args = p.parse_args(argv)
    return one_line_errors(p.prog, _run, args)


def _run(args) -> int:
    if args.runs < 1:
        raise InputError(f"--runs must be at least 1, got {args.runs}")
    if not args.t_final > 0:
        raise InputError(f"--t-final must be positive, got {args.t_final}")
    vehicle = load_vehicle()
    res = {}
    if args.compile:
        res.update(lane_compile_cost(vehicle))
    res.update(plain_lanes_against_scalar(vehicle, runs=args.runs, t_final=args.t_final))
    if args.environment:
        res.update(environment_lanes_against_scalar(vehicle, runs=args.runs, t_final=args.t_final))
    print(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
