"""How far the environment lanes' Monte Carlo is from the scalar environment driver's, law by law.

:func:`law_agreement` runs one environment Monte Carlo per registered law twice, in the lanes (their
default transcendentals, codegen/auv_math.h's, which the scalar driver calls too) and on the scalar
driver, with the same drawn plants and sensors, and compares them run by run: the
failure codes and times, and each run's metrics (relative difference), and as a study (the mean of each
metric against its standard error over the runs).  ``python -m
auvdepth.scripts.studies.speed.env_agreement --runs 32 --t-final 300`` prints the table of docs/simd.md
(realistic environment, the complementary estimator); ``--math-cost`` times the lanes' transcendental
modes against the scalar driver (:func:`math_mode_cost`).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np

from ....codegen.env_lanes import env_lane_library
from ....codegen.env_library import compiled_env
from ....control.gains import CONTROLLERS
from ....control.reference import composite
from ....errors import InputError, one_line_errors
from ....model import load_vehicle
from ...simulation.env_inputs import env_step_inputs
from ...simulation.environment import load_environment
from ...simulation.settings import SimSettings
from ..robustness.montecarlo import MonteCarloSpec, run_montecarlo

__all__ = ["METRICS", "law_agreement", "main", "math_mode_cost"]

#: The per-run metrics compared.
METRICS = ("rms_error", "max_abs_error", "max_abs_pitch_deg")


def _compare(lanes: dict, scalar: dict) -> dict:
    """Run-by-run and study-level differences of two Monte Carlo results of the same runs."""
    row = {"same_codes": bool(np.array_equal(lanes["fail_code"], scalar["fail_code"])),
           "same_times": bool(np.array_equal(lanes["fail_time"], scalar["fail_time"], equal_nan=True))}
    for k in METRICS:
        a, b = np.asarray(lanes[k], dtype=float), np.asarray(scalar[k], dtype=float)
        both = np.isfinite(a) & np.isfinite(b)            # a metric a short run has not reached is NaN in both
        a, b = a[both], b[both]
        rel = np.abs(a - b) / np.maximum(np.abs(b), 1e-6)
        std_error = float(np.std(b) / np.sqrt(len(b))) if len(b) else 0.0
        row[f"{k}_max_rel"] = float(np.max(rel, initial=0.0))
        row[f"{k}_mean_diff_over_std_error"] = float(abs(a.mean() - b.mean()) / std_error) if std_error > 0 else 0.0
    return row


def law_agreement(vehicle, laws=CONTROLLERS, runs: int = 32, t_final: float = 300.0, seed: int = 1,
                  environment: str = "realistic", estimator: str = "complementary") -> dict:
    """Per law: :func:`_compare` of its environment Monte Carlo in the lanes and on the scalar driver, and the
    CPU seconds of each (one after the other, so a ratio of the two is side by side).

    Returns
    -------
    dict
        ``{law: {"same_codes", "same_times", "<metric>_max_rel", "<metric>_mean_diff_over_std_error",
        "lanes_cpu_s", "scalar_cpu_s"}}``.
    """
    spec = MonteCarloSpec(n=int(runs), seed=seed)
    out = {}
    for law in laws:
        s = SimSettings(controller=law, t_final=t_final, environment=load_environment(environment),
                        estimator=estimator)
        started = time.process_time()
        lanes = run_montecarlo(vehicle, composite(), s, spec, simd=None)
        middle = time.process_time()
        scalar = run_montecarlo(vehicle, composite(), s, spec, simd=False)
        out[law] = {**_compare(lanes, scalar), "lanes_cpu_s": middle - started,
                    "scalar_cpu_s": time.process_time() - middle}
    return out


def math_mode_cost(vehicle, law: str = "backstepping-ndo-rate", runs: int = 32, t_final: float = 300.0) -> dict:
    """CPU ns per run-step of one environment batch (realistic, complementary estimator, seeds as a Monte
    Carlo's runs) on the scalar driver and in the lanes with each transcendental mode, one after the other:
    ``shared`` (the default, ``codegen/auv_math.h``: the scalar driver's bits), ``libmvec`` and ``exact``
    (glibc's scalar functions per lane); and whether each lane mode's series equal the scalar driver's to
    the bit (``<mode>_bit_identical``: final states, statistics of every state and output, codes, times)."""
    s = SimSettings(controller=law, t_final=t_final, environment=load_environment("realistic"),
                    estimator="complementary", seed=1)
    inputs = [env_step_inputs(vehicle, composite(), dataclasses.replace(s, run_index=i)) for i in range(int(runs))]
    env = compiled_env(vehicle, law, s.substeps, s.estimator_used)
    libraries = {"scalar": None, **{m: env_lane_library(vehicle, law, s.substeps, s.estimator_used, math=m)
                                    for m in ("shared", "libmvec", "exact")}}
    out, series = {}, {}
    for name, lanes in libraries.items():
        started = time.process_time()
        b = env.batch(inputs, s.n_steps, series=False, lanes=lanes)
        out[f"{name}_ns_per_run_step"] = (time.process_time() - started) / (len(inputs) * s.n_steps) * 1e9
        series[name] = b
    for name in ("shared", "libmvec", "exact"):
        a, b = series[name], series["scalar"]
        out[f"{name}_bit_identical"] = all(np.array_equal(getattr(a, k), getattr(b, k), equal_nan=True) for k in
                                           ("x_final", "absmax", "rms", "fail_code", "fail_time", "n_done"))
    return out


def main(argv=None) -> int:
    """Print :func:`law_agreement` as a markdown table (``--json``: the dict)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=32)
    p.add_argument("--t-final", type=float, default=300.0)
    p.add_argument("--laws", default=",".join(c for c in CONTROLLERS if c != "nmpc"),
                   help="comma-separated registered laws (default: all but nmpc, whose lane library compiles "
                        "for minutes and whose scalar runs are slow: --laws nmpc)")
    p.add_argument("--json", action="store_true")
    p.add_argument("--math-cost", action="store_true",
                   help="instead: each lane transcendental mode's cost against the scalar driver's (backstepping-ndo-rate)")
    args = p.parse_args(argv)
    return one_line_errors(p.prog, _run, args)


def _run(args) -> int:
    if args.runs < 1:
        raise InputError(f"--runs must be at least 1, got {args.runs}")
    if args.math_cost:
        print(json.dumps(math_mode_cost(load_vehicle(), runs=args.runs, t_final=args.t_final), indent=1))
        return 0
    res = law_agreement(load_vehicle(), args.laws.split(","), args.runs, args.t_final)
    if args.json:
        print(json.dumps(res, indent=1))
        return 0
    print("| law | codes, times | per-run max rel. diff (rms, max error) | mean diff / std error (rms) |\n|---|---|---|---|")
    for law, r in res.items():
        same = "identical" if r["same_codes"] and r["same_times"] else "**differ**"
        print(f"| {law} | {same} | {r['rms_error_max_rel']:.1e}, {r['max_abs_error_max_rel']:.1e} | "
              f"{r['rms_error_mean_diff_over_std_error']:.1e} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
