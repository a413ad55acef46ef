"""The closed loop in generated C: one step, whole runs and batches of runs.

The CasADi step function of :func:`auvdepth.control.closed_loop.closed_loop_step`
(control law, actuator limits, NDO update, plant RK4 with the counterweight
held) is generated to C together with a small hand-written driver
(``codegen/driver.c``) and compiled into one library per (controller,
substeps, nominal vehicle parameters) through the cache of
:mod:`auvdepth.codegen.build`:

- the controller's nominal vehicle parameters are baked into the step as
  constants, so they (and ``substeps``) are part of the cache key;
- everything else -- plant parameters ``p``, gains, reference table,
  uncertainty factors, disturbances, options, initial states -- is a runtime
  input, so changing it never compiles anything (Monte Carlo over plant
  parameters runs on one library).

The driver loops over the generated step in C (never an unrolled fold),
writes the time series into caller-provided arrays with the row layout of
:func:`auvdepth.control.simulate.simulate_interpreted`, stops a run at its
first non-zero failure code, and spreads batches of runs over POSIX threads.

Public API: :func:`compiled_step` (-> :class:`CompiledStep` with ``step``,
``run`` and ``batch``), :func:`simulate_generated`, :func:`simulate`,
:func:`run_batch` (-> :class:`BatchResult`) and :func:`regen`.
"""

from __future__ import annotations

import collections
import ctypes
import dataclasses
import json
import os
import time
from importlib import resources

import numpy as np

from ..control import laws
from ..control.closed_loop import N_Y, OPT_NAMES, OUTPUT_NAMES, closed_loop_step
from ..control.reference import Reference
from ..control.simulate import (MAX_STORED_BYTES, SimResult, SimSettings, simulate_interpreted, step_inputs,
                                validate_settings)
from ..errors import InputError, positive_int
from ..model.dynamics import STATE_NAMES
from ..model.parameters import PARAM_NAMES, Vehicle
from . import simd as lanes_mod
from .build import BuildResult, BuildSpec, bind, build, load

__all__ = ["CompiledStep", "RunOutput", "BatchResult", "RegenEntry", "INPUT_KEYS", "step_spec",
           "compiled_step", "clear_cache", "simulate_generated", "simulate", "run_batch", "regen",
           "BACKENDS", "STAT_NAMES", "CFLAGS"]

#: Keys of a :func:`auvdepth.control.simulate.step_inputs` dict, in the order
#: of the C driver's run and batch inputs.
INPUT_KEYS = ("x0", "xc0", "ref", "gains", "unc", "dist", "p", "opts")
#: Sizes the library reports (auv_sizes): those of the inputs INPUT_KEYS (x0 and xc0 as x, xc), then y.
_SIZE_NAMES = ("x", "xc", "ref", "gains", "unc", "dist", "p", "opts", "y")
#: The step function's inputs, in order (checked against the CasADi function).
_STEP_INPUTS = ("x", "xc", "t", "ref", "gains", "unc", "dist", "p", "opts")
#: Simulation backends of :func:`simulate`.
BACKENDS = ("generated", "interpreted")
_FAIL = OUTPUT_NAMES.index("fail")
_DT = OPT_NAMES.index("dt")
#: Statistics columns of a batch: the states, then the diagnostics.
STAT_NAMES = STATE_NAMES + OUTPUT_NAMES

#: Compiler flags of the closed-loop libraries: -O3 without fast-math (no
#: reassociation, no FMA contraction: the same operations as the interpreted
#: CasADi path, to the bit); hidden visibility lets the generated helpers
#: (casadi_sq, casadi_fabs, ...) inline instead of going through the PLT,
#: GCC_HASCLASSVISIBILITY keeps CasADi's API exported. No -march=native: the
#: build cache does not key on the CPU.
CFLAGS = ("-O3", "-fPIC", "-shared", "-pthread", "-fvisibility=hidden", "-DGCC_HASCLASSVISIBILITY")

_DBL = ctypes.c_double
_I64 = ctypes.c_int64
_PTR = ctypes.c_void_p


def _driver_source() -> str:
    return (resources.files("auvdepth.codegen") / "driver.c").read_text()


def step_spec(vehicle: Vehicle, controller: str, substeps: int = 1) -> BuildSpec:
    """The build specification of one closed-loop library.

    Parameters
    ----------
    vehicle : Vehicle
        The controller's nominal vehicle (its parameters are baked in).
    controller : str
        One of :data:`auvdepth.control.laws.CONTROLLERS`.
    substeps : int
        RK4 sub-steps per control period.

    Returns
    -------
    BuildSpec
        Named after the step function (``cl_<controller>``): the generated step
        plus ``driver.c`` behind a preamble of sizes derived from the function;
        ``extra_key`` holds the nominal parameters (sorted JSON) and substeps.
    """
    f = closed_loop_step(vehicle, controller, substeps)       # checks controller and substeps
    names = tuple(f.name_in())
    if names != _STEP_INPUTS or f.n_out() != 3 or f.numel_in(2) != 1:
        raise RuntimeError(f"closed_loop_step has inputs {names}; the C driver expects {_STEP_INPUTS}")
    sizes = dict(NX=f.numel_in(0), NXC=f.numel_in(1), NREF=f.numel_in(3), NGAINS=f.numel_in(4),
                 NUNC=f.numel_in(5), NDIST=f.numel_in(6), NP=f.numel_in(7), NOPTS=f.numel_in(8),
                 NY=f.numel_out(2), SZ_ARG=f.sz_arg(), SZ_RES=f.sz_res(), SZ_IW=f.sz_iw(),
                 SZ_W=f.sz_w(), DT_INDEX=_DT)
    preamble = [f"/* preamble written by auvdepth.codegen.runner for {f.name()} */",
                f"#define AUV_STEP {f.name()}", f'#define AUV_HEADER "{f.name()}.h"']
    preamble += [f"#define AUV_{k} {v}" for k, v in sizes.items()]
    extra_key = json.dumps({"nominal_vehicle": json.dumps(vehicle.params, sort_keys=True),
                            "substeps": int(substeps)}, sort_keys=True)
    return BuildSpec(name=f.name(), functions=(f,),
                     extra_sources=(("driver.c", "\n".join(preamble) + "\n\n" + _driver_source()),),
                     extra_key=extra_key, cflags=CFLAGS)


class _Library:
    """A loaded closed-loop library with its C functions bound once."""

    def __init__(self, result: BuildResult):
        lib = load(result)
        p, d, i64 = _PTR, _DBL, _I64
        sizes = bind(lib, "auv_sizes", ctypes.c_int, [p])
        self.step = bind(lib, "auv_step", ctypes.c_int, [p, p, d, p, p, p, p, p, p, p, p, p])
        self.run = bind(lib, "auv_run", i64, [p, p, d, p, p, p, p, p, p, i64, i64, i64,
                                               p, p, p, p, p, p, p, p, p, d, p, p, p])
        self.batch = bind(lib, "auv_batch", ctypes.c_int,
                          [i64, p, p, p, p, p, p, p, p, p, d, i64, i64, i64, ctypes.c_int,
                           p, p, p, p, p, p, d, p, p, p, p])
        out = np.zeros(9, dtype=np.int64)
        sizes(out.ctypes.data)
        self.sizes = dict(zip(_SIZE_NAMES, out.tolist()))


#: Loaded and bound libraries by resolved path (argtypes are set once, here).
_LIBRARIES: dict[str, _Library] = {}
#: Compiled steps by cache key (the process cache of :func:`compiled_step`).
_COMPILED: dict[str, "CompiledStep"] = {}


def clear_cache() -> None:
    """Forget the in-process cache of :func:`compiled_step`.

    Notes
    -----
    Libraries already opened stay mapped (a shared object cannot be safely
    unloaded); the next :func:`compiled_step` checks the build cache again and
    binds afresh.
    """
    _COMPILED.clear()
    _LIBRARIES.clear()


def _ptr(a) -> int | None:
    return None if a is None else a.ctypes.data


def _capacity(n_steps: int, decimate: int) -> int:
    """Most rows a run can write: the decimated grid plus the failing-state row."""
    return -(-n_steps // decimate) + 1


def _check_counts(n_steps, decimate) -> tuple[int, int]:
    return positive_int(n_steps, "n_steps"), positive_int(decimate, "decimate")


#: Result of :meth:`CompiledStep.run`.
RunOutput = collections.namedtuple("RunOutput", "t x xc y fail_code fail_time")


class CompiledStep:
    """A compiled closed-loop step, loaded and bound.

    Built by :func:`compiled_step`; do not construct directly.

    Attributes
    ----------
    build_result : BuildResult
        What :func:`auvdepth.codegen.build.build` did for this call (path,
        folder, key, whether it compiled, and why).
    controller : str
    substeps : int
    sizes : dict
        Lengths of the inputs ``x, xc, ref, gains, unc, dist, p, opts`` and of ``y``.
    """

    def __init__(self, build_result: BuildResult, controller: str, substeps: int, library: _Library,
                 spec: BuildSpec):
        self.build_result = build_result
        self._spec = spec
        self.controller = controller
        self.substeps = substeps
        self._lib = library
        self.sizes = dict(library.sizes)
        self._in = [np.zeros(n) for n in self._in_sizes()]
        self._out = [np.zeros(self.sizes[k]) for k in ("x", "xc", "y")]
        self._in_ptr = [a.ctypes.data for a in self._in]
        self._out_ptr = [a.ctypes.data for a in self._out]

    def _with_result(self, build_result: BuildResult) -> "CompiledStep":
        return CompiledStep(build_result, self.controller, self.substeps, self._lib, self._spec)

    def step(self, x, xc, t, ref, gains, unc, dist, p, opts):
        """One generated step, called from Python.

        Parameters
        ----------
        x, xc, t, ref, gains, unc, dist, p, opts : array_like or float
            The inputs of :func:`auvdepth.control.closed_loop.closed_loop_step`.

        Returns
        -------
        tuple of numpy.ndarray
            ``(x_next, xc_next, y)``.

        Notes
        -----
        The inputs are copied into buffers preallocated once per object and the
        bound C function is called on them (no argtypes set per call); meant for
        Python-side loops such as the benchmark "generated step in a Python loop".
        The buffers make one object unsafe to share between Python threads
        (each :func:`compiled_step` call returns its own object).
        """
        b = self._in
        b[0][:], b[1][:], b[2][:], b[3][:], b[4][:], b[5][:], b[6][:], b[7][:] = (
            x, xc, ref, gains, unc, dist, p, opts)
        ip, op = self._in_ptr, self._out_ptr
        self._lib.step(ip[0], ip[1], float(t), ip[2], ip[3], ip[4], ip[5], ip[6], ip[7], op[0], op[1], op[2])
        return self._out[0].copy(), self._out[1].copy(), self._out[2].copy()

    def _inputs(self, inputs: dict) -> list:
        arrs = []
        for key, size in zip(INPUT_KEYS, self._in_sizes()):
            a = np.ascontiguousarray(inputs[key], dtype=float).ravel()
            if a.size != size:
                raise InputError(f"input '{key}' has {a.size} values; the step needs {size}")
            arrs.append(a)
        return arrs

    def _in_sizes(self):
        return tuple(self.sizes[k] for k in _SIZE_NAMES[:-1])

    def run(self, inputs: dict, n_steps: int, decimate: int = 1, t0: float = 0.0) -> RunOutput:
        """One whole run in C.

        Parameters
        ----------
        inputs : dict
            As returned by :func:`auvdepth.control.simulate.step_inputs`
            (``x0, xc0, ref, gains, unc, dist, p, opts``).
        n_steps : int
            Number of control periods; step k starts at ``t0 + k dt``.
        decimate : int
            Keep the rows of the steps with ``k % decimate == 0``.
        t0 : float
            Start time, s.

        Returns
        -------
        RunOutput
            ``(t, x, xc, y, fail_code, fail_time)``: ``t`` (n,), ``x`` (n, 12)
            the state at ``t``, ``xc`` (n, 4) the controller state, ``y`` (n, N_Y)
            the diagnostics of the step from ``t``; ``fail_code`` (int, 0 if the
            run completed) and ``fail_time`` (when the failing state is reached: the end
            of the failing step; NaN if none).

        Notes
        -----
        Rows are those of :func:`auvdepth.control.simulate.simulate_interpreted`:
        the run stops at the first step with a non-zero failure code, and one
        more row, always written, holds the failing state (at ``fail_time``) in ``x``
        and ``xc``.
        """
        n_steps, decimate = _check_counts(n_steps, decimate)
        arrs = self._inputs(inputs)
        cap = _capacity(n_steps, decimate)
        t = np.empty(cap)
        x = np.empty((cap, self.sizes["x"]))
        xc = np.empty((cap, self.sizes["xc"]))
        y = np.empty((cap, self.sizes["y"]))
        code, tf, done = np.zeros(1, np.int32), np.zeros(1), np.zeros(1, np.int64)
        n = self._lib.run(*(a.ctypes.data for a in arrs[:2]), float(t0),
                          *(a.ctypes.data for a in arrs[2:]), n_steps, decimate, cap,
                          t.ctypes.data, x.ctypes.data, xc.ctypes.data, y.ctypes.data,
                          None, None, None, None, None, 0.0, code.ctypes.data, tf.ctypes.data, done.ctypes.data)
        # views, not copies (the buffer's capacity includes the row of a failing state)
        return RunOutput(t[:n], x[:n], xc[:n], y[:n], int(code[0]), float(tf[0]))

    def batch(self, inputs, n_steps: int, decimate: int = 1, n_threads: int | None = None,
              series: bool = True, stats_from: float = 0.0, t0: float = 0.0, simd: bool | None = None,
              isa: str | None = None, math: str = "libmvec") -> "BatchResult":
        """Many independent runs in one call, spread over threads.

        Parameters
        ----------
        inputs : list of dict or dict
            Either one :func:`~auvdepth.control.simulate.step_inputs` dict per
            run, or one dict whose entries are 1-D (shared by all runs) or 2-D
            with one row per run.
        n_steps : int
            Control periods per run (the same for all runs).
        decimate : int
            Keep every ``decimate``-th row of the time series.
        n_threads : int, optional
            Threads; default the CPUs this process may use.
        series : bool
            Store the time series (False: only the per-run summaries).
        stats_from : float
            Start time of the per-run statistics (``absmax``, ``rms``), s.
        t0 : float
            Start time of every run, s.
        simd : bool, optional
            Run K runs per SIMD lane group (:mod:`auvdepth.codegen.simd`);
            default: when the CPU has AVX2 and FMA (:func:`simd_supported`).
            False: the scalar driver, one run per thread at a time.
        isa : str, optional
            With ``simd``: force one of ``auvdepth.codegen.simd.ISA_NAMES`` (clamped to the CPU's best).
        math : {"libmvec", "exact"}
            With ``simd``: the lanes' transcendentals (``exact``: bit-identical
            to the scalar path, slower).

        Returns
        -------
        BatchResult
            With ``settings`` and ``references`` None; ``simd`` tells which path ran.

        Raises
        ------
        InputError
            If the runs disagree in number or in ``dt``, or an input has the wrong length.
        """
        n_steps, decimate = _check_counts(n_steps, decimate)
        stacked, strides, n_runs = self._stack(inputs)
        dts = stacked[INPUT_KEYS.index("opts")].reshape(-1, self.sizes["opts"])[:, _DT]
        if np.any(dts != dts[0]):
            raise InputError("all runs of a batch need the same dt (they share one time grid)")
        dt = float(dts[0])
        n_threads = _default_threads() if n_threads is None else positive_int(n_threads, "n_threads")
        cap = _capacity(n_steps, decimate)
        nx, ny, ns = self.sizes["x"], self.sizes["y"], self.sizes["x"] + self.sizes["y"]
        x = np.full((n_runs, cap, nx), np.nan) if series else None
        y = np.full((n_runs, cap, ny), np.nan) if series else None
        x_final = np.empty((n_runs, nx))
        absmax, sumsq, n_stat = np.empty((n_runs, ns)), np.empty((n_runs, ns)), np.empty(n_runs, np.int64)
        n_written, n_done = np.empty(n_runs, np.int64), np.empty(n_runs, np.int64)
        fail_code, fail_time = np.empty(n_runs, np.int32), np.empty(n_runs)
        use_simd = simd_supported() if simd is None else bool(simd)
        if use_simd:
            lanes = lanes_mod.lane_library(self._spec.functions[0], self._spec.extra_key, math=math)
            out = dict(x_out=x, y_out=y, x_final=x_final, absmax=absmax, sumsq=sumsq, n_stat=n_stat,
                       n_written=n_written, n_done=n_done, fail_code=fail_code, fail_time=fail_time)
            used = lanes.batch(n_runs, stacked, strides, t0, n_steps, decimate, cap, n_threads, out, stats_from,
                               isa=isa)
        else:
            stride = np.asarray(strides, dtype=np.int64)
            used = self._lib.batch(n_runs, *(a.ctypes.data for a in stacked), stride.ctypes.data, float(t0),
                                   n_steps, decimate, cap, n_threads, _ptr(x), _ptr(y), x_final.ctypes.data,
                                   absmax.ctypes.data, sumsq.ctypes.data, n_stat.ctypes.data, float(stats_from),
                                   n_written.ctypes.data, n_done.ctypes.data, fail_code.ctypes.data,
                                   fail_time.ctypes.data)
        with np.errstate(invalid="ignore", divide="ignore"):
            rms = np.sqrt(sumsq / n_stat[:, None])
        t = t0 + (np.arange(cap) * decimate) * dt
        return BatchResult(t=t, x=x, y=y, fail_code=fail_code.astype(int), fail_time=fail_time,
                           n_written=n_written, n_done=n_done, x_final=x_final, absmax=absmax, rms=rms,
                           n_stat=n_stat, decimate=decimate, n_steps=n_steps, threads=int(used), simd=use_simd)

    def _stack(self, inputs):
        """Contiguous per-input arrays and strides (0 = shared) for the C batch."""
        sizes = dict(zip(INPUT_KEYS, self._in_sizes()))
        if isinstance(inputs, dict):
            n_runs, cols = None, {}
            for key in INPUT_KEYS:
                a = np.asarray(inputs[key], dtype=float)
                if a.ndim == 2:
                    if n_runs is not None and a.shape[0] != n_runs:
                        raise InputError(f"input '{key}' has {a.shape[0]} runs, others {n_runs}")
                    n_runs = a.shape[0]
                elif a.ndim != 1:
                    raise InputError(f"input '{key}' must be 1-D (shared) or 2-D (one row per run)")
                cols[key] = a
            if n_runs is None:
                n_runs = 1
        else:
            rows = list(inputs)
            if not rows:
                raise InputError("a batch needs at least one run")
            n_runs = len(rows)
            cols = {key: np.array([np.asarray(r[key], dtype=float).ravel() for r in rows]) for key in INPUT_KEYS}
            for key, a in cols.items():                 # same values in every run: pass once (stride 0)
                if a.ndim == 2 and np.array_equal(a, np.broadcast_to(a[0], a.shape)):
                    cols[key] = a[0]
        stacked, strides = [], []
        for key in INPUT_KEYS:
            a = np.ascontiguousarray(cols[key], dtype=float)
            if a.shape[-1] != sizes[key]:
                raise InputError(f"input '{key}' has {a.shape[-1]} values per run; the step needs {sizes[key]}")
            stacked.append(a)
            strides.append(sizes[key] if a.ndim == 2 else 0)
        return stacked, strides, n_runs


def simd_supported() -> bool:
    """Whether this CPU runs the lane-batched batch fast (AVX2 and FMA, or AVX-512).

    Returns
    -------
    bool
        False where the CPU flags cannot be read (then the scalar batch runs).
    """
    return lanes_mod.lane_isa() != "baseline"


def _default_threads() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def compiled_step(vehicle: Vehicle, controller: str, substeps: int = 1) -> CompiledStep:
    """Build (or reuse), load and bind the closed-loop library of ``controller``.

    Parameters
    ----------
    vehicle : Vehicle
        The controller's nominal vehicle (baked into the library).
    controller : str
        One of :data:`auvdepth.control.laws.CONTROLLERS`.
    substeps : int
        RK4 sub-steps per control period.

    Returns
    -------
    CompiledStep
        Its ``build_result`` tells what this call did (``rebuilt``, ``reason``).

    Raises
    ------
    BuildError
        If the C compiler is missing or the compile fails (one message naming the log).
    InputError
        For an unknown controller.

    Notes
    -----
    Every call checks the on-disk cache (:func:`auvdepth.codegen.build.build`:
    a missing, truncated or foreign library is rebuilt); the loaded library
    and its bound functions are kept in-process by cache key, so repeated
    calls never reload or rebind.
    """
    spec = step_spec(vehicle, controller, substeps)
    result = build(spec)
    cached = _COMPILED.get(result.key)
    if cached is not None:
        return cached._with_result(result)
    path = str(result.path.resolve())
    if path not in _LIBRARIES:
        _LIBRARIES[path] = _Library(result)
    compiled = CompiledStep(result, controller, int(substeps), _LIBRARIES[path], spec)
    _COMPILED[result.key] = compiled
    return compiled


def simulate_generated(vehicle: Vehicle, ref: Reference, settings: SimSettings) -> SimResult:
    """Run the closed loop in generated C (the fast path of ``auvdepth sim``).

    Parameters
    ----------
    vehicle : Vehicle
        Nominal vehicle: the controller's model (baked in) and the plant's
        default parameters (``settings.plant_params`` override them at run time).
    ref : Reference
    settings : SimSettings

    Returns
    -------
    SimResult
        The same rows as :func:`auvdepth.control.simulate.simulate_interpreted`:
        ``t[k]``, the state at ``t[k]``, the diagnostics of the step from
        ``t[k]``, every ``settings.decimate``-th step; the run stops at the
        first non-zero failure code, whose step is the last row and holds the
        failing state.

    Raises
    ------
    InputError
        For invalid settings.
    BuildError
        If the library cannot be compiled.
    """
    validate_settings(settings)
    inp = step_inputs(vehicle, ref, settings)
    out = compiled_step(vehicle, settings.controller, settings.substeps).run(inp, settings.n_steps,
                                                                              settings.decimate)
    return SimResult(out.t, out.x, out.y, out.fail_code, out.fail_time, settings, ref)


def simulate(vehicle: Vehicle, ref: Reference, settings: SimSettings, backend: str = "generated") -> SimResult:
    """Run the closed loop on the chosen backend.

    Parameters
    ----------
    vehicle : Vehicle
    ref : Reference
    settings : SimSettings
    backend : {"generated", "interpreted"}
        ``generated``: compiled C (:func:`simulate_generated`); ``interpreted``:
        the CasADi step in a Python loop
        (:func:`auvdepth.control.simulate.simulate_interpreted`). Both give the
        same rows to rounding.

    Returns
    -------
    SimResult

    Raises
    ------
    InputError
        For an unknown backend or invalid settings.
    """
    if backend == "generated":
        return simulate_generated(vehicle, ref, settings)
    if backend == "interpreted":
        return simulate_interpreted(vehicle, ref, settings)
    raise InputError(f"unknown backend '{backend}'; choose one of {', '.join(BACKENDS)}")


# --------------------------------------------------------------------------- batches


@dataclasses.dataclass
class BatchResult:
    """Outcome of a batch of runs (:func:`run_batch`, :meth:`CompiledStep.batch`).

    Attributes
    ----------
    t : numpy.ndarray
        Sample grid, shape (n_samples,): ``t[j] = t0 + j decimate dt``. Row
        ``j < n_written[i]`` of run i is at ``t[j]``, except the last written
        row of a failed run, which is its failing state at ``fail_time[i]``
        (``t[j-1] < fail_time[i] <= t[j]``).
    x : numpy.ndarray or None
        States, shape (N, n_samples, 12); rows past ``n_written`` are NaN.
        None when run with ``series=False``.
    y : numpy.ndarray or None
        Diagnostics (:data:`~auvdepth.control.closed_loop.OUTPUT_NAMES`),
        shape (N, n_samples, N_Y), NaN past ``n_written``.
    fail_code : numpy.ndarray
        (N,) int: 0 if run i completed, else its
        :data:`~auvdepth.control.closed_loop.FAIL_CODES` code.
    fail_time : numpy.ndarray
        (N,) time at which the failing state is reached (end of the failing step), NaN for completed runs.
    n_written : numpy.ndarray
        (N,) rows written per run.
    n_done : numpy.ndarray
        (N,) steps taken per run (n_steps, or up to and including the failing one).
    x_final : numpy.ndarray
        (N, 12) state after the last step taken (the failing state if failed).
    absmax, rms : numpy.ndarray
        (N, 12 + N_Y) max |value| and root mean square of every state and
        diagnostic (columns :data:`STAT_NAMES`) over every step from
        ``stats_from`` on, at full resolution (the rows ``decimate = 1``
        would give: for a failed run, the failing state counts as one more sample).
    n_stat : numpy.ndarray
        (N,) steps in the statistics.
    decimate, n_steps : int
    threads : int
        Threads the batch ran on.
    simd : bool
        True if the lane-batched SIMD driver ran it (:mod:`auvdepth.codegen.simd`).
    settings : list of SimSettings or None
        Per-run settings (:func:`run_batch`); each reproduces its run alone.
    references : list of Reference or None
    """

    t: np.ndarray
    x: np.ndarray | None
    y: np.ndarray | None
    fail_code: np.ndarray
    fail_time: np.ndarray
    n_written: np.ndarray
    n_done: np.ndarray
    x_final: np.ndarray
    absmax: np.ndarray
    rms: np.ndarray
    n_stat: np.ndarray
    decimate: int
    n_steps: int
    threads: int = 1
    simd: bool = False
    settings: list | None = None
    references: list | None = None

    @property
    def n_runs(self) -> int:
        """Number of runs."""
        return len(self.fail_code)

    @property
    def total_steps(self) -> int:
        """Steps computed over all runs."""
        return int(np.sum(self.n_done))

    def col(self, name: str) -> np.ndarray:
        """Time series of a state or diagnostic by name.

        Parameters
        ----------
        name : str
            A state (:data:`~auvdepth.model.STATE_NAMES`) or diagnostic
            (:data:`~auvdepth.control.closed_loop.OUTPUT_NAMES`) name.

        Returns
        -------
        numpy.ndarray
            Shape (N, n_samples), NaN past each run's ``n_written``.
        """
        if self.x is None:
            raise InputError("this batch was run without time series (series=False)")
        if name in STATE_NAMES:
            return self.x[:, :, STATE_NAMES.index(name)]
        return self.y[:, :, OUTPUT_NAMES.index(name)]

    def stat(self, name: str, kind: str = "absmax") -> np.ndarray:
        """Per-run statistic of a state or diagnostic.

        Parameters
        ----------
        name : str
            One of :data:`STAT_NAMES`.
        kind : {"absmax", "rms"}

        Returns
        -------
        numpy.ndarray
            Shape (N,).
        """
        if kind not in ("absmax", "rms"):
            raise InputError(f"statistic must be absmax or rms, got {kind!r}")
        return getattr(self, kind)[:, STAT_NAMES.index(name)]

    def result(self, i: int) -> SimResult:
        """One run of the batch as a single-run result.

        Parameters
        ----------
        i : int
            Run index.

        Returns
        -------
        SimResult
            The rows :func:`simulate_generated` gives for ``settings[i]`` alone
            (the failing row at ``fail_time``).
        """
        if self.x is None:
            raise InputError("this batch was run without time series (series=False)")
        n = int(self.n_written[i])
        t = self.t[:n].copy()
        if self.fail_code[i]:
            t[-1] = self.fail_time[i]
        s = self.settings[i] if self.settings is not None else None
        r = self.references[i] if self.references is not None else None
        return SimResult(t, self.x[i, :n].copy(), self.y[i, :n].copy(), int(self.fail_code[i]),
                         float(self.fail_time[i]), s, r)


def _per_run(name, values, n_cols, n_runs):
    """Validate an (N, n_cols) override; return (array or None, N)."""
    if values is None:
        return None, n_runs
    a = np.asarray(values, dtype=float)
    if a.ndim != 2 or a.shape[1] != n_cols:
        raise InputError(f"{name} must have shape (N, {n_cols}), got {a.shape}")
    if n_runs is not None and a.shape[0] != n_runs:
        raise InputError(f"{name} has {a.shape[0]} runs, other per-run inputs {n_runs}")
    return a, a.shape[0]


def run_batch(vehicle: Vehicle, ref, settings, *, x0=None, p=None, gains=None, unc=None, dist=None,
              n_runs: int | None = None, decimate: int | None = None, series: bool = True,
              stats_from: float = 0.0, n_threads: int | None = None, simd: bool | None = None) -> BatchResult:
    """N closed-loop runs in one call of the generated code, over all cores.

    Each run may differ in its plant parameters, initial state, gains,
    uncertainty factors, disturbances, reference and settings; only the
    controller, ``substeps``, ``dt`` and ``t_final`` are common (one library,
    one time grid). Each run stops at its own first failure and the batch
    goes on with the others.

    Parameters
    ----------
    vehicle : Vehicle
        Nominal vehicle: the controllers' model (baked into the one library)
        and the plants' default parameters.
    ref : Reference or sequence of Reference
        One reference for all runs, or one per run.
    settings : SimSettings or sequence of SimSettings
        Base settings for every run, or one per run.
    x0 : array_like, optional
        (N, 12) initial states (replacing ``settings.x0``; the NDO state is
        initialised from it as in a single run).
    p : array_like, optional
        (N, len(PARAM_NAMES)) plant parameter vectors in
        :data:`~auvdepth.model.PARAM_NAMES` order (replacing the vehicle's
        and ``settings.plant_params``). The controller keeps the nominal model.
    gains : array_like or sequence of dict, optional
        (N, k) gains in ``laws.GAIN_NAMES[family]`` order, or one dict of gain
        overrides per run (merged on ``settings.gains``).
    unc : array_like, optional
        (N, 2) ``(fq_scale, gq_scale)``, the controller's model error.
    dist : array_like, optional
        (N, 2) ``(pitch_torque, buoyancy_offset)``, N m and N.
    n_runs : int, optional
        Number of runs when nothing else sets it (identical runs).
    decimate : int, optional
        Keep every ``decimate``-th row (default ``settings.decimate``).
    series : bool
        Store the time series; False keeps only the per-run summaries
        (fail code and time, final state, absmax/rms), e.g. for large Monte
        Carlo batches (1000 runs x 30,000 steps x 31 columns is 7 GB).
    stats_from : float
        Start time of the absmax/rms statistics, s (e.g. after the transient).
    n_threads : int, optional
        Threads; default the CPUs this process may use.
    simd : bool, optional
        Lane-batched SIMD runs (default: when the CPU supports them, see
        :meth:`CompiledStep.batch`); False forces the scalar driver.

    Returns
    -------
    BatchResult
        ``t`` (n_samples,), ``x`` (N, n_samples, 12), ``y`` (N, n_samples, N_Y),
        ``fail_code`` (N,), ``fail_time`` (N,), ``n_written`` (N,), and the
        summaries; ``settings[i]`` reproduces run i alone with
        :func:`simulate` (``result(i)`` gives it as a SimResult).

    Raises
    ------
    InputError
        For inconsistent shapes, runs that differ in controller, substeps, dt
        or t_final, or invalid settings or gains.
    BuildError
        If the library cannot be compiled.

    Notes
    -----
    Every run's inputs come from :func:`auvdepth.control.simulate.step_inputs`
    of its own settings, so a batch run and the same run done alone are the
    same computation (equal to the last bit). Inputs equal in every run are
    passed once. Threads take the next run when free, so early failures do
    not leave cores idle.
    """
    base = list(settings) if isinstance(settings, (list, tuple)) else None
    n = len(base) if base is not None else None
    if base is not None and not base:
        raise InputError("a batch needs at least one run")
    refs = list(ref) if isinstance(ref, (list, tuple)) else None
    if refs is not None:
        if n is not None and len(refs) != n:
            raise InputError(f"{len(refs)} references for {n} runs")
        n = len(refs)
    x0, n = _per_run("x0", x0, len(STATE_NAMES), n)
    p, n = _per_run("p", p, len(PARAM_NAMES), n)
    unc, n = _per_run("unc", unc, 2, n)
    dist, n = _per_run("dist", dist, 2, n)
    s0 = base[0] if base is not None else settings
    fam_names = laws.GAIN_NAMES[laws.family(s0.controller)] if s0.controller in laws.CONTROLLERS else ()
    if gains is not None and not (len(gains) and isinstance(gains[0], dict)):
        gains, n = _per_run("gains", gains, len(fam_names), n)
        gains = [dict(zip(fam_names, row.tolist())) for row in gains]
    elif gains is not None:
        if n is not None and len(gains) != n:
            raise InputError(f"gains has {len(gains)} runs, other per-run inputs {n}")
        n = len(gains)
    if n_runs is not None:
        if n is not None and n != n_runs:
            raise InputError(f"n_runs = {n_runs} but the per-run inputs have {n} runs")
        n = int(n_runs)
    n = 1 if n is None else n
    if n < 1:
        raise InputError(f"a batch needs at least one run, got n_runs = {n}")

    runs, run_refs, inputs = [], [], []
    for i in range(n):
        s = base[i] if base is not None else settings
        change = {}
        if x0 is not None:
            change["x0"] = tuple(x0[i].tolist())
        if p is not None:
            change["plant_params"] = dict(zip(PARAM_NAMES, p[i].tolist()))
        if gains is not None:
            change["gains"] = dict(s.gains, **gains[i])
        if unc is not None:
            change["fq_scale"], change["gq_scale"] = unc[i].tolist()
        if dist is not None:
            change["pitch_torque"], change["buoyancy_offset"] = dist[i].tolist()
        s = dataclasses.replace(s, **change) if change else s
        r = refs[i] if refs is not None else ref
        validate_settings(s, check_memory=False)             # the batch checks its own storage below
        for what in ("controller", "substeps", "dt", "t_final"):
            if getattr(s, what) != getattr(s0, what):
                raise InputError(f"run {i} has {what} = {getattr(s, what)!r}, run 0 {getattr(s0, what)!r}; "
                                 f"all runs of a batch share controller, substeps, dt and t_final")
        runs.append(s), run_refs.append(r), inputs.append(step_inputs(vehicle, r, s))
    dec = s0.decimate if decimate is None else decimate
    _, dec = _check_counts(1, dec)
    stored = n * _capacity(s0.n_steps, dec) * (len(STATE_NAMES) + N_Y) * 8 if series else 0
    if stored > MAX_STORED_BYTES:
        raise InputError(f"a batch of {n} runs of {s0.t_final:g} s would store {stored / 1e9:.3g} GB of time series; "
                         f"use fewer runs per batch, a larger decimation, or series=False")
    cs = compiled_step(vehicle, s0.controller, s0.substeps)
    out = cs.batch(inputs, s0.n_steps, dec, n_threads=n_threads, series=series, stats_from=stats_from, simd=simd)
    out.settings, out.references = runs, run_refs
    return out


# --------------------------------------------------------------------------- regen


@dataclasses.dataclass(frozen=True)
class RegenEntry:
    """What :func:`regen` did for one controller.

    Attributes
    ----------
    controller : str
    function : str
        The generated step function and library name, e.g. ``cl_backstepping_ndo``.
    result : BuildResult
        Folder, key, whether it compiled and why.
    seconds : float
        Wall time of the build call (generation and compile, or the cache check).
    detail : str
        For a library not built before: what differs from the newest other
        build of the same function in the cache (e.g. the vehicle parameters
        that changed), else empty.
    """

    controller: str
    function: str
    result: BuildResult
    seconds: float
    detail: str = ""

    @property
    def why(self) -> str:
        """The build's reason, with :attr:`detail` if any."""
        return f"{self.result.reason} ({self.detail})" if self.detail else self.result.reason


def _changes_since_previous(spec: BuildSpec, result: BuildResult) -> str:
    """Describe how ``spec`` differs from the newest other cached build of the same function."""
    previous = []
    for folder in result.folder.parent.glob(f"{spec.name}-*"):
        if folder == result.folder:
            continue
        try:
            manifest = json.loads((folder / "manifest.json").read_text())
            previous.append((manifest["created"], json.loads(manifest["extra_key"])))
        except (OSError, ValueError, KeyError, TypeError):
            continue
    if not previous:
        return ""
    old = max(previous, key=lambda item: item[0])[1]
    new = json.loads(spec.extra_key)
    try:
        old_p, new_p = json.loads(old["nominal_vehicle"]), json.loads(new["nominal_vehicle"])
        changed = [f"{k} {old_p.get(k)!r} -> {new_p.get(k)!r}" for k in sorted(set(old_p) | set(new_p))
                   if old_p.get(k) != new_p.get(k)]
        if old.get("substeps") != new.get("substeps"):
            changed.append(f"substeps {old.get('substeps')} -> {new.get('substeps')}")
    except (KeyError, TypeError, ValueError):
        return ""
    if not changed:
        return "vehicle and substeps as in the newest other build; the generated code, driver or compiler changed"
    shown = ", ".join(changed[:6]) + (f", and {len(changed) - 6} more" if len(changed) > 6 else "")
    return "changed since the newest other build: " + shown


def regen(vehicle: Vehicle, controllers=None, substeps: int = 1, force: bool = False) -> list[RegenEntry]:
    """Build the closed-loop libraries of several controllers (what ``auvdepth regen`` does).

    Parameters
    ----------
    vehicle : Vehicle
        Nominal vehicle (baked in).
    controllers : sequence of str, optional
        Default: all of :data:`auvdepth.control.laws.CONTROLLERS`.
    substeps : int
        RK4 sub-steps per control period.
    force : bool
        Recompile even when the cache is valid.

    Returns
    -------
    list of RegenEntry
        One per controller, in order.

    Raises
    ------
    InputError
        For an unknown controller or a bad substeps value.
    BuildError
        If a compile fails.
    """
    controllers = [laws.check_controller(c) for c in controllers] if controllers else list(laws.CONTROLLERS)
    positive_int(substeps, "--substeps")                 # all checked before anything is built
    entries = []
    for c in controllers:
        start = time.perf_counter()
        spec = step_spec(vehicle, c, substeps)
        result = build(spec, force=force)
        seconds = time.perf_counter() - start
        detail = _changes_since_previous(spec, result) if result.reason == "not built before" else ""
        entries.append(RegenEntry(c, spec.name, result, seconds, detail))
    return entries

