"""Generated closed loop (codegen.library): agreement with the interpreted CasADi path,
failure detection, batches, the build cache, and ``auvdepth regen``.

Tests that check (re)build behaviour use ``AUVDEPTH_BUILD_DIR=tmp_path``; the
others share the default cache so the libraries are compiled once.
"""

import dataclasses
import json
import math

import numpy as np
import pytest
from auvdepth.codegen import library
from auvdepth.codegen.compilation import build, validate
from auvdepth.control import gains
from auvdepth.control.closed_loop import FAIL_CODES, N_Y, OUTPUT_NAMES, closed_loop_step
from auvdepth.control.reference import composite, constant, uncertain
from auvdepth.errors import BuildError, InputError
from auvdepth.model import PARAM_NAMES, STATE_NAMES, default_vehicle_path, load_vehicle
from auvdepth.scripts import cli
from auvdepth.scripts.simulation.batch import run_batch
from auvdepth.scripts.simulation.settings import SimSettings, step_inputs
from auvdepth.scripts.simulation.simulate import simulate
from numpy.testing import assert_allclose, assert_array_equal

pytestmark = pytest.mark.compiles          # compiles C (generated code or the C driver)

RTOL, ATOL = 1e-10, 1e-12



@pytest.fixture
def fresh_root(tmp_path, monkeypatch):
    """An empty build cache and an empty in-process cache."""
    monkeypatch.setenv("AUVDEPTH_BUILD_DIR", str(tmp_path))
    library.clear_cache()
    yield tmp_path
    library.clear_cache()


def folders(root, prefix="cl_"):
    return sorted(p.name for p in root.iterdir() if p.name.startswith(prefix))


def assert_same_run(gen, ref):
    """Generated and interpreted SimResults: same rows, same stop."""
    assert (gen.fail_code, gen.x.shape, gen.y.shape) == (ref.fail_code, ref.x.shape, ref.y.shape)
    assert_array_equal(gen.t, ref.t)
    assert_allclose(gen.x, ref.x, rtol=RTOL, atol=ATOL)
    assert_allclose(gen.y, ref.y, rtol=RTOL, atol=ATOL)
    if ref.fail_code:
        assert gen.fail_time == ref.fail_time
    else:
        assert math.isnan(gen.fail_time) and math.isnan(ref.fail_time)


# --------------------------------------------------------------------------- agreement


def test_whole_run_matches_interpreted_composite_300s(vehicle):
    s = SimSettings(controller="backstepping-ndo", t_final=300.0)
    gen = simulate(vehicle, composite(), s)
    ref = simulate(vehicle, composite(), s, backend="interpreted")
    assert ref.fail_code == 0 and len(ref.t) == 30000
    assert_same_run(gen, ref)
    # the run went somewhere: it tracks the composite reference's cosine part
    assert np.ptp(gen.col("z")) > 30.0


@pytest.mark.parametrize("controller, scenario, changes", [
    ("backstepping", uncertain, dict(fq_scale=0.7, gq_scale=1.3)),
    ("los-pid", composite, dict(pitch_torque=2.0)),
    ("pid", composite, dict(buoyancy_offset=-1.0, x_m_rate_max=0.05)),
    ("backstepping-ndo", uncertain, dict(fq_scale=1.35, gq_scale=0.65, substeps=2, decimate=9,
                                         plant_params={"I_yy": 3.8})),
])
def test_short_runs_match_interpreted(vehicle, controller, scenario, changes):
    s = SimSettings(controller=controller, t_final=40.0, **changes)
    gen = simulate(vehicle, scenario(), s, backend="generated")
    ref = simulate(vehicle, scenario(), s, backend="interpreted")
    assert len(ref.t) == -(-s.n_steps // s.decimate)
    assert_same_run(gen, ref)


@pytest.mark.parametrize("controller", gains.CONTROLLERS)
def test_generated_step_matches_casadi_on_random_inputs(vehicle, controller):
    rng = np.random.default_rng(7)
    f = closed_loop_step(vehicle, controller)
    cs = library.compiled_step(vehicle, controller)
    base = step_inputs(vehicle, composite(), SimSettings(controller=controller))
    steering = step_inputs(vehicle, composite(), SimSettings(controller=controller, heading_deg=30.0))["opts"]
    for k in range(25):
        x = rng.normal(scale=[5, 5, 20, 0.2, 0.5, 1, 1, 0.2, 0.3, 0.1, 0.2, 0.1])
        x[6] = abs(x[6]) + 0.2
        xc = rng.normal(scale=[1, 0.1, 5, 0.5, 0.1, 0.5], size=6)      # the last two: rudder, heading integral
        xc = np.append(xc, rng.choice([-1.0, 0.0, 1.0]))               # then the chatter count's direction
        t = rng.uniform(0, 300)
        gains = base["gains"] * rng.uniform(0.5, 2.0, size=base["gains"].size)
        unc = rng.uniform(0.6, 1.4, size=2)
        dist = rng.normal(scale=[3, 5], size=2)
        p = base["p"] * rng.uniform(0.9, 1.1, size=base["p"].size)
        args = (x, xc, t, base["ref"], gains, unc, dist, p, steering if k % 2 else base["opts"])
        expected = [np.array(v).ravel() for v in f(*args)]
        got = cs.step(x, xc, t, dict(zip(library.STEP_INPUTS[3:], args[3:], strict=True)))
        for e, g in zip(expected, got, strict=True):
            assert_allclose(g, e, rtol=RTOL, atol=ATOL)


def test_run_with_t0_matches_the_shifted_interpreted_steps(vehicle):
    """Step k runs at t0 + k dt; the reference is evaluated inside the loop."""
    s = SimSettings(t_final=1.0)
    inp = step_inputs(vehicle, composite(), s)
    f = closed_loop_step(vehicle, s.controller)
    out = library.compiled_step(vehicle, s.controller).run(inp, 100, decimate=1, t0=49.5)
    x, xc = inp["x0"], inp["xc0"]
    fixed = (inp["ref"], inp["gains"], inp["unc"], inp["dist"], inp["p"], inp["opts"])
    for k in range(100):
        x_next, xc_next, y = (np.array(v).ravel() for v in f(x, xc, 49.5 + k * s.dt, *fixed))
        assert_allclose(out.x[k], x, rtol=RTOL, atol=ATOL)
        assert_allclose(out.xc[k], xc, rtol=RTOL, atol=ATOL)
        assert_allclose(out.y[k], y, rtol=RTOL, atol=ATOL)
        x, xc = x_next, xc_next
    # the ramp segment switches at t = 50: z_d follows the table
    z_d = out.y[:, OUTPUT_NAMES.index("z_d")]
    assert_allclose(z_d, composite().evaluate(out.t)[0], rtol=1e-12)


# --------------------------------------------------------------------------- failures


X0_HUGE = tuple(1e300 if n == "u" else 0.0 for n in STATE_NAMES)   # overflows to inf in the first step


@pytest.mark.parametrize("changes, code", [
    (dict(depth_max=0.5), 3),
    (dict(depth_max=0.5, decimate=10), 3),
    (dict(pitch_limit_deg=5.0, decimate=3), 2),
    (dict(buoyancy_offset=1e5), 4),
    (dict(buoyancy_offset=1e308), 1),
    (dict(x0=X0_HUGE), 1),
])
def test_failures_are_detected_like_the_interpreted_path(vehicle, changes, code):
    s = SimSettings(t_final=30.0, **changes)
    gen = simulate(vehicle, composite(), s)
    ref = simulate(vehicle, composite(), s, backend="interpreted")
    assert ref.fail_code == code and code in FAIL_CODES
    assert_same_run(gen, ref)
    # the last row is the failing state, at the end of the failing step k
    k = round(gen.fail_time / s.dt) - 1
    assert gen.t[-1] == gen.fail_time and abs(gen.fail_time - (k + 1) * s.dt) < 1e-9
    inp = step_inputs(vehicle, composite(), s)
    full = library.compiled_step(vehicle, s.controller).run(inp, s.n_steps)
    assert len(full.t) == k + 2                                      # t_0..t_k, then the failing state
    assert_array_equal(gen.x[-1], full.x[-1])
    assert_array_equal(full.t[:-1], np.arange(k + 1) * s.dt)
    assert len(gen.t) == k // s.decimate + 2                         # the decimated grid + the failing state


def test_off_grid_failure_is_covered(vehicle):
    """The decimated depth case above really fails between grid points."""
    s = SimSettings(t_final=30.0, depth_max=0.5, decimate=10)
    gen = simulate(vehicle, composite(), s)
    assert (round(gen.fail_time / s.dt) - 1) % s.decimate != 0


# --------------------------------------------------------------------------- batches


def test_batch_equals_runs_one_by_one_and_counts_the_diverging_run(vehicle):
    s = SimSettings(t_final=20.0, decimate=4)
    p = np.tile(vehicle.vector(), (4, 1))
    p[2, PARAM_NAMES.index("M_qq")] *= 1.5
    x0 = np.zeros((4, 12))
    x0[0, 2], x0[3, 10] = 2.0, 0.05
    x0[1, 6] = 1e300                                                # overflows: diverges at once
    unc = np.array([[1.0, 1.0], [1.0, 1.0], [0.7, 1.3], [1.2, 0.8]])
    # the scalar driver is bit-identical to single runs (the SIMD lanes: tests/codegen/test_simd.py)
    batch = run_batch(vehicle, composite(), s, x0=x0, p=p, unc=unc, n_threads=2, simd=False)
    assert not batch.simd
    assert batch.x.shape == (4, library.capacity(s.n_steps, s.decimate), 12)
    assert batch.y.shape[2] == N_Y
    assert list(batch.fail_code) == [0, 1, 0, 0]
    assert batch.fail_time[1] == s.dt and np.isnan(batch.fail_time[[0, 2, 3]]).all()
    assert list(batch.n_done) == [s.n_steps, 1, s.n_steps, s.n_steps]
    for i in range(4):
        alone = simulate(vehicle, composite(), batch.settings[i])
        mine = batch.result(i)
        assert (mine.fail_code, len(mine.t)) == (alone.fail_code, int(batch.n_written[i]))
        assert_array_equal(mine.t, alone.t)
        assert_array_equal(mine.x, alone.x)
        assert_array_equal(mine.y, alone.y)
        assert np.isnan(batch.x[i, batch.n_written[i]:]).all()
    assert batch.settings[2].plant_params["M_qq"] == p[2, PARAM_NAMES.index("M_qq")]


def test_batch_threads_gains_and_summaries(vehicle):
    s = SimSettings(controller="pid", t_final=15.0)
    fam = gains.GAIN_NAMES["pid"]
    runs = [dict(zip(fam, (0.12 * f, 0.002, 0.2, 0.12, 0.02, 0.1, 0.8), strict=False)) for f in (0.5, 1.0, 2.0)]
    one = run_batch(vehicle, constant(10.0), s, gains=runs, n_threads=1, stats_from=2.0, simd=False)
    two = run_batch(vehicle, constant(10.0), s, gains=np.array([list(g.values()) for g in runs]),
                    n_threads=3, stats_from=2.0, simd=False)
    assert (one.threads, two.threads) == (1, 3)
    for name in ("x", "y", "fail_code", "x_final", "absmax", "rms", "n_stat"):
        assert_array_equal(getattr(one, name), getattr(two, name))
    assert not np.array_equal(one.x[0], one.x[2])                    # the gains reached the runs
    # summaries over every step from t >= 2 s, from the full-resolution rows
    cs = library.compiled_step(vehicle, "pid")
    for i in range(3):
        full = cs.run(step_inputs(vehicle, constant(10.0), one.settings[i]), s.n_steps)
        rows = np.hstack([full.x, full.y])[full.t >= 2.0]
        assert one.n_stat[i] == len(rows)
        assert_allclose(one.absmax[i], np.abs(rows).max(axis=0), rtol=1e-15)
        assert_allclose(one.rms[i], np.sqrt(np.mean(rows ** 2, axis=0)), rtol=1e-12)
        assert_array_equal(one.x_final[i], cs.run(step_inputs(vehicle, constant(10.0), one.settings[i]),
                                                  s.n_steps + 1).x[-1])
    e = one.stat("e", "absmax")
    assert e.shape == (3,) and np.all(e > 0)


def test_batch_without_series_and_stacked_inputs(vehicle):
    s = SimSettings(t_final=5.0)
    cs = library.compiled_step(vehicle, s.controller)
    inputs = [step_inputs(vehicle, composite(), dataclasses.replace(s, fq_scale=f)) for f in (0.8, 1.0, 1.2)]
    listed = cs.batch(inputs, s.n_steps, decimate=5)
    stacked = dict(inputs[0], unc=np.array([i["unc"] for i in inputs]))
    summary = cs.batch(stacked, s.n_steps, decimate=5, series=False)
    assert summary.x is None and summary.y is None
    assert_array_equal(summary.x_final, listed.x_final)
    assert_array_equal(summary.absmax, listed.absmax)
    assert_array_equal(listed.t, np.arange(listed.x.shape[1]) * 5 * s.dt)
    with pytest.raises(InputError, match="without time series"):
        summary.col("z")


def test_batch_input_errors(vehicle):
    s = SimSettings(t_final=1.0)
    with pytest.raises(InputError, match=r"x0 must have shape \(N, 12\)"):
        run_batch(vehicle, composite(), s, x0=np.zeros((2, 11)))
    with pytest.raises(InputError, match="runs"):
        run_batch(vehicle, composite(), s, x0=np.zeros((2, 12)), unc=np.ones((3, 2)))
    with pytest.raises(InputError, match="share controller"):
        run_batch(vehicle, composite(), [s, dataclasses.replace(s, t_final=2.0)])
    with pytest.raises(InputError, match="unknown gain"):
        run_batch(vehicle, composite(), s, gains=[{"Kp": 1.0}])
    with pytest.raises(InputError, match="decimate"):
        simulate(vehicle, composite(), dataclasses.replace(s, decimate=0))
    with pytest.raises(InputError, match="unknown backend"):
        simulate(vehicle, composite(), s, backend="matlab")


# --------------------------------------------------------------------------- build cache


def test_second_call_is_a_cache_hit_and_binds_once(fresh_root, vehicle, monkeypatch):
    first = library.compiled_step(vehicle, "pid")
    assert (first.build_result.rebuilt, first.build_result.reason) == (True, "not built before")
    assert first.build_result.folder.parent == fresh_root
    assert first.build_result.folder.name.startswith("cl_pid-")
    bound = []
    monkeypatch.setattr(library, "bind", lambda *a: bound.append(a))
    second = library.compiled_step(vehicle, "pid")
    assert (second.build_result.rebuilt, second.build_result.reason) == (False, "cache hit")
    assert second.build_result.path == first.build_result.path
    assert second._lib is first._lib and bound == []                # argtypes set once per library


def test_runtime_inputs_never_rebuild(fresh_root, vehicle):
    s = SimSettings(controller="pid", t_final=2.0)
    base = simulate(vehicle, composite(), s)
    lib_path = library.compiled_step(vehicle, "pid").build_result.path
    mtime = lib_path.stat().st_mtime_ns
    changed = dataclasses.replace(s, gains={"Kz": 0.3}, fq_scale=0.7, gq_scale=1.2, x0=(0,) * 2 + (3.0,) + (0,) * 9,
                                  plant_params={"M_qq": -20.0, "m_m": 6.0}, pitch_torque=1.0, depth_max=50.0)
    other = simulate(vehicle, uncertain(), changed)
    assert not np.array_equal(other.x, base.x)
    assert folders(fresh_root) == [lib_path.parent.name]
    assert lib_path.stat().st_mtime_ns == mtime
    assert library.compiled_step(vehicle, "pid").build_result.reason == "cache hit"


def test_changed_vehicle_or_substeps_rebuilds_only_that_library(fresh_root, vehicle, tmp_path_factory):
    base = library.compiled_step(vehicle, "pid").build_result
    heavier = library.compiled_step(vehicle.replace(I_yy=vehicle["I_yy"] * 1.1), "pid").build_result
    assert heavier.rebuilt and heavier.folder != base.folder
    assert validate(base.folder, base.key) is None                  # the old library is untouched
    sub2 = library.compiled_step(vehicle, "pid", substeps=2).build_result
    assert sub2.rebuilt and sub2.folder not in (base.folder, heavier.folder)
    # a copy of the vehicle file: same values -> same library; an edited value -> a new one
    files = tmp_path_factory.mktemp("vehicles")
    text = default_vehicle_path().read_text()
    (files / "same.toml").write_text(text)
    assert library.compiled_step(load_vehicle(files / "same.toml"), "pid").build_result.reason == "cache hit"
    edited = text.replace("I_yy = 3.45 ", "I_yy = 3.6 ", 1)
    assert edited != text
    (files / "edited.toml").write_text(edited)
    res = library.compiled_step(load_vehicle(files / "edited.toml"), "pid").build_result
    assert res.rebuilt and res.reason == "not built before"
    assert len(folders(fresh_root)) == 4
    # the other controllers were never built: one library per controller, on demand
    assert all(name.startswith("cl_pid-") for name in folders(fresh_root))


def test_truncated_library_is_detected_and_rebuilt(fresh_root, vehicle):
    spec = library.step_spec(vehicle, "los-pid")
    first = build(spec)                                              # built, never loaded
    data = first.path.read_bytes()
    first.path.write_bytes(data[: len(data) // 3])
    library.clear_cache()
    cs = library.compiled_step(vehicle, "los-pid")
    assert cs.build_result.rebuilt and "manifest hash" in cs.build_result.reason
    assert cs.build_result.path == first.path and cs.build_result.path.read_bytes() == data
    inp = step_inputs(vehicle, composite(), SimSettings(controller="los-pid"))
    expected = closed_loop_step(vehicle, "los-pid")(inp["x0"], inp["xc0"], 1.0, inp["ref"], inp["gains"],
                                                     inp["unc"], inp["dist"], inp["p"], inp["opts"])
    got = cs.step(inp["x0"], inp["xc0"], 1.0, inp)
    assert_allclose(got[0], np.array(expected[0]).ravel(), rtol=RTOL, atol=ATOL)


def test_missing_compiler_is_one_build_error(fresh_root, vehicle, monkeypatch, capsys):
    monkeypatch.setenv("CC", "no-such-cc-auvdepth")
    with pytest.raises(BuildError, match="C compiler 'no-such-cc-auvdepth' not found"):
        library.compiled_step(vehicle, "pid")
    assert cli.main(["regen", "--controller", "pid"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not found" in err and "Traceback" not in err


# --------------------------------------------------------------------------- auvdepth regen


def test_regen_command_reports_what_it_built_and_why(fresh_root, tmp_path_factory, capsys):
    assert cli.main(["regen", "--controller", "pid", "los-pid", "--json"]) == 0
    first = json.loads(capsys.readouterr().out)["libraries"]
    vehicle_file = default_vehicle_path()
    assert [(e["controller"], e["function"], e["rebuilt"], e["reason"]) for e in first] == [
        ("pid", "cl_pid", True, f"not built before (no earlier build of cl_pid for {vehicle_file})"),
        ("los-pid", "cl_los_pid", True, f"not built before (no earlier build of cl_los_pid for {vehicle_file})")]
    assert all(e["folder"].startswith(str(fresh_root)) for e in first)

    assert cli.main(["regen", "--controller", "pid"]) == 0
    out = capsys.readouterr().out
    assert "cache hit" in out and first[0]["folder"] in out

    folder = tmp_path_factory.mktemp("veh")
    edited, other = folder / "mine.toml", folder / "other.toml"
    text = default_vehicle_path().read_text()
    edited.write_text(text.replace("I_yy = 3.45 ", "I_yy = 3.5 ", 1))
    assert cli.main(["regen", "--vehicle", str(edited), "--controller", "pid", "--json"]) == 0
    (entry,) = json.loads(capsys.readouterr().out)["libraries"]
    assert entry["rebuilt"] and f"no earlier build of cl_pid for {edited}" in entry["reason"]
    # another vehicle built in between is not what the next rebuild of mine.toml replaces (issue 26)
    other.write_text(text.replace("I_xx = 0.177 ", "I_xx = 0.2 ", 1))
    assert cli.main(["regen", "--vehicle", str(other), "--controller", "pid"]) == 0
    capsys.readouterr()
    edited.write_text(text.replace("I_yy = 3.45 ", "I_yy = 3.6 ", 1))
    assert cli.main(["regen", "--vehicle", str(edited), "--controller", "pid", "--json"]) == 0
    (entry,) = json.loads(capsys.readouterr().out)["libraries"]
    assert entry["rebuilt"] and entry["reason"].endswith("(changed since the build it replaces: I_yy 3.5 -> 3.6)")
    assert entry["folder"] != first[0]["folder"]

    assert cli.main(["regen", "--controller", "pid", "--substeps", "0"]) == 2
    assert "substeps" in capsys.readouterr().err


def test_only_nmpcs_step_is_compiled_at_O0():
    """nmpc's step (hundreds of thousands of SX instructions) would take GCC tens of minutes at -O3."""
    vehicle = load_vehicle()
    assert library.step_spec(vehicle, "nmpc").generated_cflags == ("-O0",)
    assert library.step_spec(vehicle, "backstepping-ndo-rate").generated_cflags == ()
