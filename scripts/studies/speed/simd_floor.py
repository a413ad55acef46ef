"""The floor of the closed-loop step in SIMD lanes: flops, cycles, fraction of peak, what bounds it.

:func:`run_floor` measures, in one process and on one thread:

- the operations of one step by kind (:func:`auvdepth.codegen.simd.flop_count`);
- the time-stamp counter's rate against ``time.perf_counter``, and the core
  clock against the TSC from a dependent chain of multiplications (4 core
  cycles each on Intel cores since Skylake): perf's cycle counter is not
  available in this VM, so core cycles are TSC cycles scaled by that ratio;
- the add/multiply peak, measured (independent chains of multiply-add over
  the lanes, flops per TSC tick: so the fraction of peak needs no core clock
  and includes any AVX-512 clock reduction);
- the TSC ticks and core cycles of one lane-step call (K runs, the lane step alone, no
  bookkeeping) for each instruction set the CPU has, and of two probes in
  which the transcendentals become the identity, and then the divisions
  multiplications too (wrong numbers, the same instruction stream otherwise):
  what each removes is what it costs;
- a whole batch in lanes and the scalar whole run, per step, for the
  driver's share;
- the environment loop in lanes, part by part (:func:`.simd_floor_env.run_env_floor`).

docs/simd.md reports the numbers and reads them.
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from ....codegen import simd
from ....codegen.library import compiled_step
from ....codegen.run_structs import BatchArrays, Grid
from ....control.closed_loop import closed_loop_step
from ....control.reference import PRESET_T_FINAL, composite
from ....model.parameters import Vehicle
from ...simulation.settings import SimSettings, step_inputs
from .simd_floor_env import run_env_floor

__all__ = ["run_floor", "state_agreement", "ulp_differences"]

#: Latency of a dependent double multiplication, core cycles (Skylake to Golden Cove).
MUL_LATENCY = 4
#: Probes: the step, without its transcendentals (sin -> identity), and without
#: its divisions too (x / y -> x * y).  Divisions alone are not probed: x * y
#: sends angles far out of range and libmvec's sin/cos into their slow
#: large-argument path, which would be timed instead.
_PROBES = {"full": (), "no_transcendental": ("transcendental",),
           "no_div_no_transcendental": ("div", "transcendental")}


def _tsc_ghz(lib) -> float:
    """TSC ticks per ns, over 0.2 s of perf_counter."""
    t0, c0 = time.perf_counter(), lib.tsc()
    while time.perf_counter() - t0 < 0.2:
        pass
    return (lib.tsc() - c0) / ((time.perf_counter() - t0) * 1e9)


def _sin_cos_step() -> ca.Function:
    """x -> (sin x0, cos x0) as a lane-driver step (x, xc, t, opts) -> (x_next, xc_next, y)."""
    x, xc, t, opts = ca.SX.sym("x", 2), ca.SX.sym("xc", 1), ca.SX.sym("t"), ca.SX.sym("opts", 1)
    return ca.Function("sincos_probe", [x, xc, t, opts], [ca.vertcat(ca.sin(x[0]), ca.cos(x[0])), xc, ca.SX(1, 1)])


def ulp_differences(n: int = 1_000_000, seed: int = 0) -> dict:
    """libmvec's vector sin/cos against glibc's scalar ones, in ulps of the scalar result.

    Parameters
    ----------
    n : int
        Arguments per range, uniform in [-pi, pi] (angles) and in [-100, 100].
    seed : int

    Returns
    -------
    dict
        ``{range: {isa: {"sin": {"max_ulp", "frac_differ"}, "cos": {...}}}}``, both
        functions evaluated by the lane driver (``math="libmvec"`` against ``math="exact"``).
    """
    f = _sin_cos_step()
    exact = simd.lane_library(f, "ulp-probe", math="exact")
    vector = simd.lane_library(f, "ulp-probe", math="libmvec")
    isas = ("avx2", "avx512") if simd.lane_isa() == "avx512" else (simd.lane_isa(),)
    rng = np.random.default_rng(seed)
    out = {}
    for name, half in (("[-pi, pi]", np.pi), ("[-100, 100]", 100.0)):
        x0 = np.column_stack([rng.uniform(-half, half, n), np.zeros(n)])

        def one_step(lib, isa=None, x0=x0):
            grid = Grid(t0=0.0, n_steps=1, decimate=1, capacity=2, stats_from=0.0, k0=0)
            res = BatchArrays.allocate(n, grid.capacity, nx=2, ny=1, series=False)
            lib.batch(res.args([x0, np.zeros(1), np.zeros(1)], [2, 0, 0], grid), n_threads=1, isa=isa)
            return res.x_final

        ref = one_step(exact)
        out[name] = {}
        for isa in isas:
            ulps = np.abs(one_step(vector, isa) - ref) / np.spacing(np.abs(ref))
            out[name][isa] = {fn: {"max_ulp": float(ulps[:, j].max()), "frac_differ": float(np.mean(ulps[:, j] > 0))}
                              for j, fn in enumerate(("sin", "cos"))}
    return out


def state_agreement(vehicle: Vehicle, n_runs: int = 16, seed: int = 0) -> dict:
    """Lanes (libmvec) against the scalar batch over every step of 300 s composite runs.

    Parameters
    ----------
    vehicle : Vehicle
    n_runs : int
        Runs, with the controller's model error drawn in +-30 % (as bench's batch).
    seed : int

    Returns
    -------
    dict
        ``max_rel_state_diff`` (max over runs, steps and states of |dx| / max(|x|, 1)),
        ``max_rel_metric_diff`` (absmax and rms of every state and diagnostic, relative),
        ``same_failures``, ``n_runs``, ``n_steps``.
    """
    settings = SimSettings(t_final=PRESET_T_FINAL["composite"])
    cs = compiled_step(vehicle, settings.controller, settings.substeps)
    rng = np.random.default_rng(seed)
    inputs = dict(step_inputs(vehicle, composite(), settings), unc=rng.uniform(0.7, 1.3, size=(n_runs, 2)))
    a = cs.batch(inputs, settings.n_steps, stats_from=60.0, simd=False)
    b = cs.batch(inputs, settings.n_steps, stats_from=60.0, simd=True)
    metric = max(float(np.nanmax(np.abs(getattr(a, k) - getattr(b, k)) / np.maximum(np.abs(getattr(a, k)), 1e-6)))
                 for k in ("absmax", "rms"))
    return {"max_rel_state_diff": float(np.nanmax(np.abs(a.x - b.x) / np.maximum(np.abs(a.x), 1.0))),
            "max_rel_metric_diff": metric, "n_runs": n_runs, "n_steps": settings.n_steps,
            "same_failures": bool(np.array_equal(a.fail_code, b.fail_code)
                                  and np.array_equal(a.fail_time, b.fail_time, equal_nan=True))}


def _batch_and_run_per_step(cs, inputs, settings, n_runs) -> tuple:
    """Seconds per run-step of a one-thread lane batch and of the scalar whole run (fastest of a few)."""
    rng = np.random.default_rng(0)
    batch_inputs = dict(inputs, unc=rng.uniform(0.7, 1.3, size=(n_runs, 2)))
    cs.batch(batch_inputs, 10, series=False, n_threads=1)
    best = float("inf")
    for _ in range(3):
        start = time.perf_counter()
        b = cs.batch(batch_inputs, settings.n_steps, series=False, n_threads=1, simd=True)
        best = min(best, (time.perf_counter() - start) / b.total_steps)
    run_best = float("inf")
    for _ in range(5):
        start = time.perf_counter()
        cs.run(inputs, settings.n_steps)
        run_best = min(run_best, (time.perf_counter() - start) / settings.n_steps)
    return best, run_best


def run_floor(vehicle: Vehicle, controller: str = "backstepping-ndo", n_runs: int = 64) -> dict:
    """Measure the floor of the lane step (module docstring).

    Parameters
    ----------
    vehicle : Vehicle
    controller : str
    n_runs : int
        Runs of the single-thread batch (300 s composite each).

    Returns
    -------
    dict
        ``ops`` (flop_count), ``tsc_ghz``, ``core_ghz`` (from the multiplication chain),
        ``lanes``, ``isa``, ``ticks_per_lane_step`` ({isa: {probe: TSC ticks per run-step}}),
        ``cycles_per_lane_step`` (the same in core cycles), ``peak_flops_per_tick`` and
        ``peak_flops_per_cycle`` (measured, per ISA), ``arith_fraction_of_peak`` (per ISA: the
        full step's add/sub/mul per tick over the measured peak), ``batch_ns_per_step`` and
        ``batch_cycles_per_step`` (SIMD batch, one thread, bookkeeping included),
        ``scalar_run_us_per_step``, ``scalar_run_cycles_per_step``, ``ulp_differences``
        (:func:`ulp_differences`), ``state_agreement`` (:func:`state_agreement`), ``environment``
        (:func:`.simd_floor_env.run_env_floor`).
    """
    settings = SimSettings(controller=controller, t_final=PRESET_T_FINAL["composite"])
    cs = compiled_step(vehicle, controller, settings.substeps)
    inputs = step_inputs(vehicle, composite(), settings)
    stacked, strides, _ = cs.stack([inputs])
    libs = {name: cs.lanes(ablate=frozenset(a)) for name, a in _PROBES.items()}
    full = libs["full"]
    ghz = _tsc_ghz(full)
    isas = ("avx2", "avx512") if simd.lane_isa() == "avx512" else (simd.lane_isa(),)
    k = full.lanes
    ticks = {isa: {name: lib.step_cycles(stacked, strides, isa) / k for name, lib in libs.items()} for isa in isas}
    peak = {isa: full.peak_flops_per_tick(isa) for isa in isas}
    core_per_tsc = MUL_LATENCY / full.mul_chain_ticks()              # core cycles per TSC tick
    ops = simd.flop_count(closed_loop_step(vehicle, controller, settings.substeps))
    batch_s, run_s = _batch_and_run_per_step(cs, inputs, settings, n_runs)
    for t in ticks.values():
        t["transcendentals"] = t["full"] - t["no_transcendental"]
        t["divisions"] = t["no_transcendental"] - t["no_div_no_transcendental"]
    core_ghz = ghz * core_per_tsc
    return {"ops": ops, "tsc_ghz": ghz, "core_ghz": core_ghz, "lanes": k, "isa": simd.lane_isa(),
            "ticks_per_lane_step": ticks,
            "cycles_per_lane_step": {isa: {n: v * core_per_tsc for n, v in t.items()} for isa, t in ticks.items()},
            "peak_flops_per_tick": peak,
            "peak_flops_per_cycle": {isa: p / core_per_tsc for isa, p in peak.items()},
            "arith_fraction_of_peak": {isa: ops["arith"] / t["full"] / peak[isa] for isa, t in ticks.items()},
            "batch_ns_per_step": batch_s * 1e9, "batch_cycles_per_step": batch_s * 1e9 * core_ghz,
            "scalar_run_us_per_step": run_s * 1e6, "scalar_run_cycles_per_step": run_s * 1e9 * core_ghz,
            "ulp_differences": ulp_differences(), "state_agreement": state_agreement(vehicle),
            "environment": run_env_floor(vehicle, ghz, controller)}
