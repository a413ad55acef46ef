"""A long lane function in parts (codegen.lane_parts): what passes between the parts, and the same bits."""

import numpy as np
import pytest
from auvdepth.codegen import library, simd
from auvdepth.codegen.lane_parts import PART_INSTRUCTIONS, PARTS_OPTIMISATION, Statement, library_flags, split
from auvdepth.codegen.run_structs import BatchArrays, Grid
from auvdepth.control.reference import composite
from auvdepth.scripts.simulation.settings import SimSettings, step_inputs


def _st(writes, *reads):
    return Statement(f"w{writes} = ...;", tuple(reads), (writes,))


def test_split_passes_what_a_later_part_reads_before_writing_it():
    # w0, w1 inputs; w2 = f(w0); part 2 reads w1 and w2; w0 is reused for a new value read in part 3 only
    statements = [_st(0), _st(1), _st(2, 0), _st(0, 2), _st(3, 1, 2), _st(4, 3, 0)]
    parts = split(statements, 2)
    assert [len(p.statements) for p in parts] == [2, 2, 2]
    assert parts[0].loads == () and parts[0].stores == (0, 1)        # w0 read by part 1, w1 by part 2
    assert parts[1].loads == (0,) and parts[1].stores == (0, 2)      # the new w0 and w2, both read in part 2
    assert parts[2].loads == (0, 1, 2) and parts[2].stores == ()
    assert parts[2].slots() == [0, 1, 2, 3, 4]


def test_split_keeps_a_value_that_skips_a_part_and_drops_an_overwritten_one():
    statements = [_st(0), _st(1, 0), _st(5), _st(1), _st(2, 0, 1)]
    parts = split(statements, 2)
    # w0 of part 0 is read in part 2 (part 1 leaves it alone); w1 of part 0 is overwritten in part 1 unread
    assert parts[0].stores == (0,)
    assert parts[1].loads == () and parts[1].stores == (1,)
    assert parts[2].loads == (0, 1)


def test_split_rejects_a_read_of_a_variable_nothing_wrote():
    with pytest.raises(ValueError, match="read before"):
        split([_st(1, 7)], 1)


def test_short_function_is_one_loop_and_long_one_is_parts(vehicle):
    f = library.step_spec(vehicle, "backstepping-ndo").functions[0]
    n_parts = len(split(simd._body(f, {n: n for n in simd.math_functions(f)}), 300))
    assert n_parts >= 8
    one, parts = simd.emit_lane_step(f), simd.emit_lane_step(f, part_size=300)
    assert one.count("#pragma omp simd") == 3 and "auv_lanes_avx2_p0" not in one
    assert parts.count("#pragma omp simd") == 3 * n_parts
    assert f"auv_lanes_avx2_p{n_parts - 1}(arg, res, s);" in parts


def test_a_library_with_a_function_in_parts_is_compiled_at_the_parts_level(vehicle):
    short = library.step_spec(vehicle, "pid").functions[0]
    assert short.n_instructions() <= PART_INSTRUCTIONS
    assert simd.lane_spec(short, "k").cflags == simd.CFLAGS                       # -O3, as before
    flags = library_flags(simd.CFLAGS, [short.n_instructions(), PART_INSTRUCTIONS + 1])
    assert "-O3" not in flags and flags[:len(PARTS_OPTIMISATION)] == PARTS_OPTIMISATION
    assert flags[len(PARTS_OPTIMISATION):] == simd.CFLAGS[1:]
    assert simd.lane_spec(short, "k", part_size=300).cflags == flags


def _lane_batch(lanes, cs, inputs, n_steps, isa):
    stacked, strides, n_runs = cs.stack(inputs)
    grid = Grid(t0=0.0, n_steps=n_steps, decimate=3, capacity=library.capacity(n_steps, 3), stats_from=1.0, k0=0)
    arrays = BatchArrays.allocate(n_runs, grid.capacity, cs.sizes["x"], cs.sizes["y"], True)
    used = lanes.batch(arrays.args(stacked, strides, grid), 1, isa=isa)
    return arrays.output(np.arange(grid.capacity) * 3.0, grid, used, simd=True)     # rows past n_written: NaN


@pytest.mark.compiles
@pytest.mark.skipif(not library.simd_supported(), reason="CPU without AVX2/FMA")
@pytest.mark.parametrize("isa", simd.ISA_NAMES)
def test_parts_give_the_one_loop_function_bit_for_bit(vehicle, isa):
    """Only loads and stores pass between the parts: the same runs to the bit, on every instruction set."""
    s = SimSettings(t_final=20.0)
    cs = library.compiled_step(vehicle, "backstepping-ndo")
    f = cs._spec.functions[0]
    inputs = [step_inputs(vehicle, composite(), s), dict(step_inputs(vehicle, composite(), s), unc=[1.3, 0.7]),
              dict(step_inputs(vehicle, composite(), s), unc=[0.7, 1.3])]
    one = _lane_batch(simd.lane_library(f, cs._spec.extra_key, math="exact"), cs, inputs, s.n_steps, isa)
    parts_lib = simd.lane_library(f, cs._spec.extra_key, math="exact", part_size=300)
    parts = _lane_batch(parts_lib, cs, inputs, s.n_steps, isa)
    assert parts_lib.build_result.path != simd.lane_library(f, cs._spec.extra_key, math="exact").build_result.path
    assert np.isfinite(one.x).any() and not np.all(one.x[0] == one.x[1])
    for name in ("x", "y", "x_final", "absmax", "rms", "n_stat", "n_written", "fail_code", "fail_time"):
        np.testing.assert_array_equal(getattr(parts, name), getattr(one, name), err_msg=name)
