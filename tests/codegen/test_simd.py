"""The lane-batched SIMD batch (codegen.simd, codegen/lanes.c) against the scalar batch, run by run."""

import dataclasses
import time

import casadi as ca
import numpy as np
import pytest
from auvdepth.codegen import library, simd
from auvdepth.codegen.run_structs import BatchArrays, Grid
from auvdepth.control.gains import CONTROLLERS
from auvdepth.control.reference import composite
from auvdepth.control.registry import LAWS
from auvdepth.errors import BuildError, InputError
from auvdepth.scripts.simulation.batch import run_batch
from auvdepth.scripts.simulation.settings import SimSettings, step_inputs
from auvdepth.scripts.studies.speed.simd_floor import ulp_differences

pytestmark = [pytest.mark.compiles,
              pytest.mark.skipif(not library.simd_supported(), reason="CPU without AVX2/FMA")]

#: Documented bound (docs/simd.md) on the relative state difference, per step,
#: between libmvec's vector sin/cos (up to 3 ulps) and glibc's scalar ones, relative to
#: max(|x|, 1): measured 2.4e-13 over 16 runs x 30,000 steps (docs/simd.md).
STATE_REL_BOUND = 1e-11
N_RUNS = 21          # not a multiple of the lane count: lanes refill and go idle


def _mixed_settings():
    """Runs that complete and runs that fail at different steps, for different reasons."""
    base = SimSettings(t_final=40.0)
    runs = []
    for i in range(N_RUNS):
        s = dataclasses.replace(base, fq_scale=1.0 + 0.02 * i, gq_scale=1.0 - 0.01 * i)
        if i % 5 == 1:
            s = dataclasses.replace(s, depth_max=2.0 + 0.5 * i)       # fails: depth limit (code 3)
        elif i % 5 == 3:
            s = dataclasses.replace(s, pitch_limit_deg=5.0 + i)       # fails: pitch limit (code 2)
        runs.append(s)
    return runs


@pytest.fixture(scope="module")
def mixed(vehicle):
    runs = _mixed_settings()
    kw = dict(decimate=7, stats_from=3.0, n_threads=2)
    scalar = run_batch(vehicle, composite(), runs, simd=False, **kw)
    lanes = run_batch(vehicle, composite(), runs, simd=True, **kw)
    return scalar, lanes


def test_mixed_batch_has_failures_and_completions(mixed):
    scalar, lanes = mixed
    assert not scalar.simd and lanes.simd
    codes = set(scalar.fail_code.tolist())
    assert {0, 2, 3} <= codes, codes
    assert len(set(scalar.fail_time[scalar.fail_code != 0].tolist())) > 3   # failures at different times


def test_failure_codes_times_and_counts_identical(mixed):
    scalar, lanes = mixed
    np.testing.assert_array_equal(lanes.fail_code, scalar.fail_code)
    np.testing.assert_array_equal(lanes.fail_time, scalar.fail_time)
    for name in ("n_written", "n_done", "n_stat"):
        np.testing.assert_array_equal(getattr(lanes, name), getattr(scalar, name))


def test_states_within_documented_bound(mixed):
    scalar, lanes = mixed
    assert np.array_equal(np.isnan(lanes.x), np.isnan(scalar.x))
    scale = np.maximum(np.abs(scalar.x), 1.0)               # relative, absolute near zero
    assert np.nanmax(np.abs(lanes.x - scalar.x) / scale) < STATE_REL_BOUND
    assert np.nanmax(np.abs(lanes.x_final - scalar.x_final) / np.maximum(np.abs(scalar.x_final), 1.0)) \
        < STATE_REL_BOUND


def test_metrics_within_1e_9(mixed):
    scalar, lanes = mixed
    for name in ("absmax", "rms"):
        a, b = getattr(scalar, name), getattr(lanes, name)
        assert np.array_equal(np.isnan(a), np.isnan(b))
        assert np.nanmax(np.abs(a - b) / np.maximum(np.abs(a), 1e-6)) < 1e-9, name


def test_exact_math_is_bit_identical(vehicle):
    """With glibc's scalar sin/cos in the lanes, every output equals the scalar batch to the bit."""
    runs = _mixed_settings()[:11]
    cs = library.compiled_step(vehicle, runs[0].controller)
    inputs = [step_inputs(vehicle, composite(), s) for s in runs]
    scalar = cs.batch(inputs, runs[0].n_steps, 5, simd=False, stats_from=1.0)
    exact = cs.batch(inputs, runs[0].n_steps, 5, simd=True, math="exact", stats_from=1.0)
    for name in ("x", "y", "x_final", "absmax", "rms", "fail_code", "fail_time", "n_written", "n_stat"):
        np.testing.assert_array_equal(getattr(exact, name), getattr(scalar, name), err_msg=name)


@pytest.mark.parametrize("isa", simd.ISA_NAMES)
def test_every_instruction_set_agrees(vehicle, isa, mixed):
    """A forced ISA (clamped to the CPU's best) gives the same failures and states within the bound."""
    scalar, _ = mixed
    runs = _mixed_settings()
    b = library.compiled_step(vehicle, runs[0].controller)
    inputs = [step_inputs(vehicle, composite(), s) for s in runs]
    out = b.batch(inputs, runs[0].n_steps, 7, simd=True, isa=isa, stats_from=3.0, n_threads=1)
    np.testing.assert_array_equal(out.fail_code, scalar.fail_code)
    np.testing.assert_array_equal(out.fail_time, scalar.fail_time)
    assert np.nanmax(np.abs(out.x - scalar.x) / np.maximum(np.abs(scalar.x), 1.0)) < STATE_REL_BOUND


def test_fewer_runs_than_lanes_and_nan_start(vehicle):
    """One run with a NaN initial state fails at its first step (code 1), alone in its lane group."""
    s = SimSettings(t_final=5.0)
    inputs = [step_inputs(vehicle, composite(), s) for _ in range(3)]
    inputs[1] = dict(inputs[1], x0=np.where(np.arange(12) == 2, np.nan, inputs[1]["x0"]))
    cs = library.compiled_step(vehicle, s.controller)
    a = cs.batch(inputs, s.n_steps, simd=False)
    b = cs.batch(inputs, s.n_steps, simd=True)
    assert a.fail_code.tolist() == [0, 1, 0]
    for name in ("fail_code", "fail_time", "n_written", "n_done"):
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name))


def _toy_step():
    """A small step with other sizes and every select-like operation, for the emitter alone."""
    x, xc, t, q = ca.SX.sym("x", 3), ca.SX.sym("xc", 2), ca.SX.sym("t"), ca.SX.sym("q", 5)
    x_next = ca.vertcat(ca.fmin(x[0], q[0]), ca.fmax(x[1], q[1]), ca.sign(x[2]) + ca.if_else(x[0] < q[2], x[1], 0))
    y = ca.vertcat(x[0] <= q[3], x[0] == q[4], ca.logic_and(x[0], q[1]), ca.logic_or(x[1], q[2]),
                   ca.logic_not(x[2]), ca.fabs(x[0]) * t, ca.sin(x[0]) + ca.cos(q[0]), ca.SX(1, 1))
    return ca.Function("toy", [x, xc, t, q], [x_next, xc + 1, y], ["x", "xc", "t", "opts"],
                       ["x_next", "xc_next", "y"])


def test_emitter_matches_casadi_on_edge_values():
    """Ties, signed zeros, NaN and inf: each lane's one step equals CasADi's own evaluation, bit for bit."""
    f = _toy_step()
    lib = simd.lane_library(f, "toy", math="exact")
    vals = [0.0, -0.0, 1.0, -1.0, np.nan, np.inf, -np.inf, 2.5]
    rng = np.random.default_rng(1)
    n = 40
    X = rng.choice(vals, size=(n, 3))
    Q = rng.choice(vals, size=(n, 5))
    Q[:, 0] = 0.0                                        # opts[dt index] = 0 for all runs: one shared dt
    grid = Grid(t0=0.0, n_steps=1, decimate=1, capacity=2, stats_from=0.0, k0=0)
    out = BatchArrays.allocate(n, grid.capacity, nx=3, ny=f.numel_out(2), series=True)
    inputs = [np.ascontiguousarray(X), np.zeros(2), np.ascontiguousarray(Q)]
    lib.batch(out.args(inputs, [3, 0, 5], grid), n_threads=1)
    for i in range(n):
        xn, _, y = (np.asarray(v).ravel() for v in f(X[i], np.zeros(2), 0.0, Q[i]))
        np.testing.assert_array_equal(out.x_final[i], xn)
        np.testing.assert_array_equal(np.signbit(out.x_final[i]), np.signbit(xn))
        np.testing.assert_array_equal(out.y[i, 0], y)


def test_unsupported_operation_is_one_clear_error():
    x = ca.SX.sym("x")
    f = ca.Function("bad", [x], [ca.erfinv(x)])
    with pytest.raises(InputError, match="OP_ERFINV"):
        simd.emit_lane_step(f)


def test_flop_count_adds_up(vehicle):
    f = library.step_spec(vehicle, "backstepping-ndo").functions[0]
    c = simd.flop_count(f)
    assert c["total"] + c["moves"] == f.n_instructions()
    assert c["transcendental"] >= 26 and c["div"] > 0


def test_libmvec_sin_cos_within_4_ulps_of_glibc():
    """glibc documents libmvec's sin/cos to 4 ulps; the bound of docs/simd.md rests on it."""
    d = ulp_differences(n=20_000)
    for by_isa in d.values():
        for fns in by_isa.values():
            for v in fns.values():
                assert 0 < v["max_ulp"] <= 4 and 0 < v["frac_differ"] < 1


def test_lanes_are_faster_than_the_scalar_batch_side_by_side(vehicle):
    """A ratio measured in one run, one thread each (the target, 2.5x on 2 cores, is reported by bench)."""
    s = SimSettings(t_final=30.0)
    cs = library.compiled_step(vehicle, s.controller)
    inp = dict(step_inputs(vehicle, composite(), s), unc=np.random.default_rng(0).uniform(0.7, 1.3, (32, 2)))
    cs.batch(inp, 10, simd=True, n_threads=1)
    walls = {True: [], False: []}
    for _ in range(3):
        for lanes in (False, True):
            start = time.perf_counter()
            cs.batch(inp, s.n_steps, series=False, simd=lanes, n_threads=1)
            walls[lanes].append(time.perf_counter() - start)
    assert min(walls[False]) / min(walls[True]) > 1.5


#: The laws whose batches take the lanes by default (``Law.lanes_by_default``): every registered law.  nmpc's
#: lane step (about 260 k SX instructions) is written in parts (codegen/lane_parts.py) and its lanes call glibc's
#: scalar transcendentals (``Law.lane_math = "exact"``): its fixed-iteration solver amplified libmvec's ulps to
#: 1.3e-2 relative on these runs (docs/simd.md), so for it the bound is the scalar batch's bits.
LANE_CONTROLLERS = tuple(c for c in CONTROLLERS if LAWS.get(c).lanes_by_default)


@pytest.mark.parametrize("controller", LANE_CONTROLLERS)
def test_every_controller_and_substeps_within_the_bound(vehicle, controller):
    """The emitter is generic: each law (los-pid adds atan) and 2 RK4 sub-steps agree with the scalar batch."""
    s = SimSettings(controller=controller, t_final=20.0, substeps=2 if controller == "pid" else 1)
    unc = np.array([[1.0, 1.0], [1.3, 0.7], [0.8, 1.2]])
    a = run_batch(vehicle, composite(), s, unc=unc, simd=False)
    b = run_batch(vehicle, composite(), s, unc=unc, simd=True)
    assert b.simd
    np.testing.assert_array_equal(b.fail_code, a.fail_code)
    np.testing.assert_array_equal(b.fail_time, a.fail_time)
    assert np.nanmax(np.abs(b.x - a.x) / np.maximum(np.abs(a.x), 1.0)) < STATE_REL_BOUND
    if LAWS.get(controller).lane_math == "exact":             # glibc's functions in the lanes: the same bits
        np.testing.assert_array_equal(b.x, a.x)
        np.testing.assert_array_equal(b.y, a.y)


def test_nmpc_is_among_the_lane_controllers():
    assert "nmpc" in LANE_CONTROLLERS and LAWS.get("nmpc").lane_math == "exact"


def test_default_falls_back_to_scalar_with_a_warning_when_lanes_cannot_build(vehicle, monkeypatch):
    """A toolchain without libmvec: the default batch warns and runs scalar; simd=True raises the BuildError."""
    def broken(*args, **kwargs):
        raise BuildError("compiling 'cl_x_lanes' failed (exit code 1); full log: /nowhere")
    cs = library.compiled_step(vehicle, "backstepping-ndo")
    monkeypatch.setattr(library.CompiledStep, "lanes", broken)
    s = SimSettings(t_final=1.0)
    inp = [step_inputs(vehicle, composite(), s)]
    with pytest.warns(RuntimeWarning, match="scalar batch"):
        b = cs.batch(inp, s.n_steps)
    assert not b.simd and b.fail_code.tolist() == [0]
    with pytest.raises(BuildError):
        cs.batch(inp, s.n_steps, simd=True)
