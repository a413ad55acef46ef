"""The compiled closed-loop library: one step, whole runs and batches of runs, in generated C.

The CasADi step function of :func:`auvdepth.control.closed_loop.closed_loop_step`
(control law, actuator limits, NDO update, plant RK4 with the counterweight
held) is generated to C together with a small hand-written driver
(``codegen/driver.c``) and compiled into one library per (controller,
substeps, nominal vehicle parameters) through the cache of
:mod:`auvdepth.codegen.compilation`:

- the controller's nominal vehicle parameters are baked into the step as
  constants, so they (and ``substeps``) are part of the cache key;
- everything else -- plant parameters ``p``, gains, reference table,
  uncertainty factors, disturbances, options, initial states -- is a runtime
  input, so changing it never compiles anything (Monte Carlo over plant
  parameters runs on one library).

The driver loops over the generated step in C, writes the time series into
caller-provided arrays, stops a run at its first non-zero failure code, and
spreads batches of runs over POSIX threads.  The binding passes one C struct
per call (:class:`~.run_structs.Job`, :class:`~.run_structs.BatchArgs`), declared once for
every driver in ``auv_run.h``.  Inputs are plain arrays keyed by :data:`INPUT_KEYS`; the
settings that produce them live above this layer (``auvdepth.scripts.simulation``).
"""

from __future__ import annotations

import collections
import ctypes
import json
import os
import sys

import numpy as np

from ..control.closed_loop import OPTS, closed_loop_step
from ..control.registry import LAWS
from ..errors import InputError, positive_int
from ..model.parameters import Vehicle
from . import simd as simd_lanes
from .batch_output import BatchOutput
from .compilation import BuildResult, BuildSpec, build
from .loading import bind, check_identity, identity, load
from .optimisation import large_function_cflags
from .run_structs import BatchArgs, BatchArrays, Grid, Job, job, pointer_array
from .simd import simd_supported
from .sources import FAILURE_HEADER, RUN_HEADER, THREADS_HEADER, package_source

#: Keys of a run's input dict, in the order of the C driver's inputs (x0 and xc0 are the
#: initial state and controller state; the others are the step function's inputs of that name).
INPUT_KEYS = ("x0", "xc0", "ref", "gains", "unc", "dist", "p", "opts")
#: Sizes the library reports (auv_sizes): those of the inputs INPUT_KEYS (x0 and xc0 as x, xc), then y.
SIZE_NAMES = ("x", "xc", "ref", "gains", "unc", "dist", "p", "opts", "y")
#: The step function's inputs and outputs, in order (checked against the CasADi function's names).
STEP_INPUTS = ("x", "xc", "t", "ref", "gains", "unc", "dist", "p", "opts")
STEP_OUTPUTS = ("x_next", "xc_next", "y")
#: Slot of dt in the options vector.
DT_INDEX = OPTS.offset["dt"]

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


def _spec_id(vehicle: Vehicle, controller: str, substeps: int) -> tuple:
    return vehicle.params_json(), controller, int(substeps)


#: Build specifications received from elsewhere (:func:`install_step`), by (nominal vehicle, controller, substeps).
_SHIPPED: dict[str, BuildSpec] = {}


def step_spec(vehicle: Vehicle, controller: str, substeps: int = 1) -> BuildSpec:
    """The build specification of one closed-loop library.

    Parameters
    ----------
    vehicle : Vehicle
        The controller's nominal vehicle (its parameters are baked in).
    controller : str
        One of :data:`auvdepth.control.gains.CONTROLLERS`.
    substeps : int
        RK4 sub-steps per control period.

    Returns
    -------
    BuildSpec
        Named after the step function (``cl_<controller>``): the generated step
        plus ``driver.c`` behind a preamble of sizes derived from the function;
        ``extra_key`` holds the nominal parameters (sorted JSON) and substeps.
    """
    shipped = _SHIPPED.get(_spec_id(vehicle, controller, substeps))
    if shipped is not None:                                   # sent with a task: do not derive it again
        return shipped
    f = closed_loop_step(vehicle, controller, substeps)       # checks controller and substeps
    names = tuple(f.name_in())
    if names != STEP_INPUTS or tuple(f.name_out()) != STEP_OUTPUTS or f.numel_in("t") != 1:
        raise RuntimeError(f"closed_loop_step has inputs {names}; the C driver expects {STEP_INPUTS}")
    sizes = {f"N{k.upper()}": f.numel_in(k) for k in STEP_INPUTS if k != "t"}
    sizes.update(NY=f.numel_out("y"), SZ_ARG=f.sz_arg(), SZ_RES=f.sz_res(), SZ_IW=f.sz_iw(), SZ_W=f.sz_w(),
                 DT_INDEX=DT_INDEX)
    preamble = [f"/* preamble written by auvdepth.codegen.library for {f.name()} */",
                f"#define AUV_STEP {f.name()}", f'#define AUV_HEADER "{f.name()}.h"']
    preamble += [f"#define AUV_{k} {v}" for k, v in sizes.items()]
    preamble.append(f'#define AUV_IDENTITY "{identity(f.name(), (f,))}"')       # checked at load
    extra_key = json.dumps({"nominal_vehicle": vehicle.params_json(),
                            "substeps": int(substeps)}, sort_keys=True)
    return BuildSpec(name=f.name(), functions=(f,),
                     extra_sources=((THREADS_HEADER, package_source(THREADS_HEADER)),
                                    (RUN_HEADER, package_source(RUN_HEADER)),
                                    (FAILURE_HEADER, package_source(FAILURE_HEADER)),
                                    ("driver.c", "\n".join(preamble) + "\n\n" + package_source("driver.c"))),
                     extra_key=extra_key, cflags=CFLAGS, generated_cflags=large_function_cflags((f,)))


def register_spec(vehicle: Vehicle, controller: str, substeps: int, spec: BuildSpec) -> None:
    """Make :func:`step_spec` (and so :func:`compiled_step`) return ``spec`` for these arguments.

    Used by :mod:`auvdepth.codegen.shipping` for a library received with a task, so a worker
    builds what the sender built instead of deriving the function again.
    """
    _SHIPPED[_spec_id(vehicle, controller, substeps)] = spec


def is_registered(vehicle: Vehicle, controller: str, substeps: int) -> bool:
    """True if :func:`register_spec` was called for these arguments in this process."""
    return _spec_id(vehicle, controller, substeps) in _SHIPPED


class _Library:
    """A loaded closed-loop library with its C functions bound once."""

    def __init__(self, result: BuildResult, expected_identity: str):
        lib = self.lib = load(result)
        check_identity(lib, expected_identity, result.path)      # before any other symbol is looked up
        p, d = _PTR, _DBL
        sizes = bind(lib, "auv_sizes", ctypes.c_int, [p])
        self.step = bind(lib, "auv_step", ctypes.c_int, [p, d, p])
        self.run = bind(lib, "auv_run", _I64, [ctypes.POINTER(Job)])
        self.batch = bind(lib, "auv_batch", ctypes.c_int, [ctypes.POINTER(BatchArgs), ctypes.c_int])
        self.struct_sizes = bind(lib, "auv_struct_sizes", ctypes.c_int, [p])
        out = np.zeros(len(SIZE_NAMES), dtype=np.int64)
        sizes(out.ctypes.data)
        self.sizes = dict(zip(SIZE_NAMES, out.tolist(), strict=True))


#: Loaded and bound libraries by resolved path (argtypes are set once, here).
_LIBRARIES: dict[str, _Library] = {}
#: Compiled steps by cache key (the process cache of :func:`compiled_step`).
_COMPILED: dict[str, CompiledStep] = {}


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
    _SHIPPED.clear()


def capacity(n_steps: int, decimate: int) -> int:
    """Most rows a run of ``n_steps`` keeping every ``decimate``-th row writes: the grid plus the failing-state row."""
    return -(-n_steps // decimate) + 1


def _check_counts(n_steps, decimate) -> tuple[int, int]:
    return positive_int(n_steps, "n_steps"), positive_int(decimate, "decimate")


def default_threads() -> int:
    """Threads a batch uses by default: the CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def input_arrays(inputs: dict, keys, sizes, what: str) -> list:
    """Each of ``inputs[key]`` as a contiguous float vector of its library's size (one :class:`InputError` if not)."""
    arrs = []
    for key, size in zip(keys, sizes, strict=True):
        a = np.ascontiguousarray(inputs[key], dtype=float).ravel()
        if a.size != size:
            raise InputError(f"input '{key}' has {a.size} values; {what} needs {size}")
        arrs.append(a)
    return arrs


#: Result of :meth:`CompiledStep.run`.
#: ``x_final``, ``xc_final``: the state after the last step (None where a driver does not report it).
RunOutput = collections.namedtuple("RunOutput", "t x xc y fail_code fail_time x_final xc_final", defaults=(None, None))


class CompiledStep:
    """A compiled closed-loop step, loaded and bound.

    Built by :func:`compiled_step`; do not construct directly.

    Attributes
    ----------
    build_result : BuildResult
        What :func:`auvdepth.codegen.compilation.build` did for this call (path,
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
        self._in_ptr = pointer_array(self._in)
        self._out_ptr = pointer_array(self._out)

    def _with_result(self, build_result: BuildResult) -> CompiledStep:
        return CompiledStep(build_result, self.controller, self.substeps, self._lib, self._spec)

    def lanes(self, math: str | None = None, ablate=frozenset()) -> simd_lanes.LaneLibrary:
        """The lane library of this step (:func:`auvdepth.codegen.simd.lane_library`; built or reused);
        ``math`` None: the law's own (:func:`lane_math`)."""
        math = lane_math(self.controller) if math is None else math
        return simd_lanes.lane_library(self._spec.functions[0], self._spec.extra_key, math=math, ablate=ablate)

    def stack(self, inputs) -> tuple:
        """``(arrays, strides, n_runs)``: batch inputs as the C drivers take them (see :meth:`batch`)."""
        return self._stack(inputs)

    def step(self, x, xc, t, fixed):
        """One generated step, called from Python.

        Parameters
        ----------
        x, xc : array_like
            State and controller state.
        t : float
            Time, s.
        fixed : mapping
            The step's other inputs by name (``ref, gains, unc, dist, p, opts``, as in
            :data:`STEP_INPUTS`); a :func:`~auvdepth.scripts.simulation.settings.step_inputs` dict will do.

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
        b = self._in                                   # x, xc, then INPUT_KEYS[2:] (unrolled: a hot loop)
        b[0][:], b[1][:], b[2][:], b[3][:], b[4][:], b[5][:], b[6][:], b[7][:] = (
            x, xc, fixed["ref"], fixed["gains"], fixed["unc"], fixed["dist"], fixed["p"], fixed["opts"])
        self._lib.step(self._in_ptr, float(t), self._out_ptr)     # auv_step(in, t, out): driver.c
        return self._out[0].copy(), self._out[1].copy(), self._out[2].copy()

    def _inputs(self, inputs: dict) -> list:
        return input_arrays(inputs, INPUT_KEYS, self._in_sizes(), "the step")

    def _in_sizes(self):
        return tuple(self.sizes[k] for k in SIZE_NAMES[:-1])

    def run(self, inputs: dict, n_steps: int, decimate: int = 1, t0: float = 0.0, k0: int = 0,
            out=None) -> RunOutput:
        """One whole run in C.

        Parameters
        ----------
        inputs : dict
            As returned by :func:`auvdepth.scripts.simulation.settings.step_inputs`
            (``x0, xc0, ref, gains, unc, dist, p, opts``).
        n_steps : int
            Number of control periods; step k starts at ``t0 + k dt``.
        decimate : int
            Keep the rows of the steps with ``k % decimate == 0``.
        t0 : float
            Start time, s.
        k0 : int
            Index of the first step (t = t0 + (k0 + k) dt; rows kept where (k0 + k) % decimate == 0):
            a long run done in chunks, each starting from the previous chunk's ``x_final, xc_final``,
            gives the rows of one call, to the bit.
        out : tuple of numpy.ndarray, optional
            ``(t, x, xc, y)`` C-contiguous float arrays of at least :func:`capacity` rows to write
            into (a chunk writes into its part of the whole run's arrays: no copy); default new ones.

        Returns
        -------
        RunOutput
            ``(t, x, xc, y, fail_code, fail_time, x_final, xc_final)``: ``t`` (n,), ``x`` (n, 12)
            the state at ``t``, ``xc`` (n, 4) the controller state, ``y`` (n, N_Y)
            the diagnostics of the step from ``t``; ``fail_code`` (int, 0 if the
            run completed) and ``fail_time`` (when the failing state is reached: the end
            of the failing step; NaN if none).

        Notes
        -----
        Rows are those of the interpreted path:
        the run stops at the first step with a non-zero failure code, and one
        more row, always written, holds the failing state (at ``fail_time``) in ``x``
        and ``xc``.
        """
        n_steps, decimate = _check_counts(n_steps, decimate)
        arrs = dict(zip(INPUT_KEYS, self._inputs(inputs), strict=True))
        cap = capacity(n_steps, decimate)
        if out is None:
            t, x, xc, y = (np.empty(cap), np.empty((cap, self.sizes["x"])), np.empty((cap, self.sizes["xc"])),
                           np.empty((cap, self.sizes["y"])))
        else:
            t, x, xc, y = out
            for a, cols in ((t, None), (x, "x"), (xc, "xc"), (y, "y")):
                if (len(a) < cap or a.dtype != np.float64 or not a.flags.c_contiguous
                        or (cols and a.shape[1:] != (self.sizes[cols],))):
                    raise InputError(f"run(out=...): each buffer needs {cap} C-contiguous float rows")
        x_final, xc_final = np.empty(self.sizes["x"]), np.empty(self.sizes["xc"])
        grid = Grid(t0=float(t0), n_steps=n_steps, decimate=decimate, capacity=cap, stats_from=0.0, k0=int(k0))
        j = job([arrs[key] for key in INPUT_KEYS], grid, t_out=t, x_out=x, xc_out=xc, y_out=y, x_final=x_final,
                xc_final=xc_final)
        n = self._lib.run(ctypes.byref(j))
        # views, not copies (the buffer's capacity includes the row of a failing state)
        return RunOutput(t=t[:n], x=x[:n], xc=xc[:n], y=y[:n], fail_code=int(j.outcome.fail_code), fail_time=float(j.outcome.fail_time),
                         x_final=x_final, xc_final=xc_final)

    def batch(self, inputs, n_steps: int, decimate: int = 1, *, n_threads: int | None = None,
              series: bool = True, stats_from: float = 0.0, t0: float = 0.0, simd: bool | None = None,
              isa: str | None = None, math: str | None = None) -> BatchOutput:
        """Many independent runs in one call, spread over threads.

        Parameters
        ----------
        inputs : list of dict or dict
            Either one :func:`~auvdepth.scripts.simulation.settings.step_inputs` dict per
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
            With ``simd``: force one of :data:`auvdepth.codegen.simd.ISA_NAMES`
            (clamped to the CPU's best).
        math : {"libmvec", "exact", "shared"}, optional
            With ``simd``: the lanes' transcendentals (``exact``: bit-identical
            to the scalar path, and slower); default the law's (:func:`lane_math`).

        Returns
        -------
        BatchOutput
            ``simd`` tells which path ran.

        Raises
        ------
        InputError
            If the runs disagree in number or in ``dt``, or an input has the wrong length.
        """
        n_steps, decimate = _check_counts(n_steps, decimate)
        stacked, strides, n_runs = self._stack(inputs)
        dts = stacked[INPUT_KEYS.index("opts")].reshape(-1, self.sizes["opts"])[:, DT_INDEX]
        if np.any(dts != dts[0]):
            raise InputError("all runs of a batch need the same dt (they share one time grid)")
        n_threads = default_threads() if n_threads is None else positive_int(n_threads, "n_threads")
        grid = Grid(t0=float(t0), n_steps=n_steps, decimate=decimate, capacity=capacity(n_steps, decimate),
                    stats_from=float(stats_from), k0=0)
        arrays = BatchArrays.allocate(n_runs, grid.capacity, self.sizes["x"], self.sizes["y"], series)
        args = arrays.args(stacked, strides, grid)
        use_simd = default_lanes(self.controller) if simd is None else bool(simd)
        lanes = (simd_lanes.lanes_or_scalar(lambda: self.lanes(math), simd is not None, "SIMD", "scalar batch")
                 if use_simd else None)
        used = lanes.batch(args, n_threads, isa=isa) if lanes is not None else self._lib.batch(ctypes.byref(args), n_threads)
        t = t0 + (np.arange(grid.capacity) * decimate) * float(dts[0])
        return arrays.output(t, grid, used, simd=lanes is not None)

    def _stack(self, inputs):
        """Contiguous per-input arrays and strides (0 = shared) for the C batch."""
        sizes = dict(zip(INPUT_KEYS, self._in_sizes(), strict=True))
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


def default_lanes(controller: str) -> bool:
    """Whether a batch of ``controller`` runs in SIMD lanes when not told (``simd=None``).

    Where the CPU has them, unless the law is registered with ``lanes_by_default=False`` (no law is today:
    nmpc's lane step of ~260 k instructions is written in parts and compiles in minutes, docs/simd.md); then
    one line on stderr says that the scalar driver runs and how to ask for the lanes.
    """
    if not simd_supported():
        return False
    if controller not in LAWS or LAWS.get(controller).lanes_by_default:
        return True
    print(f"auvdepth: {controller} runs its batch in the scalar driver, not in SIMD lanes (its lane library "
          f"compiles for minutes; simd=True asks for them)", file=sys.stderr, flush=True)
    return False


def lane_math(controller: str) -> str:
    """The transcendentals of ``controller``'s plain lanes when not told: its registered ``Law.lane_math``
    (``exact`` for a law whose runs amplify libmvec's ulps), ``libmvec`` for a step not in the registry."""
    return LAWS.get(controller).lane_math if controller in LAWS else "libmvec"


def compiled_step(vehicle: Vehicle, controller: str, substeps: int = 1) -> CompiledStep:
    """Build (or reuse), load and bind the closed-loop library of ``controller``.

    Parameters
    ----------
    vehicle : Vehicle
        The controller's nominal vehicle (baked into the library).
    controller : str
        One of :data:`auvdepth.control.gains.CONTROLLERS`.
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
    Every call checks the on-disk cache (:func:`auvdepth.codegen.compilation.build`:
    a missing, truncated or foreign library is rebuilt); the loaded library
    and its bound functions are kept in-process by cache key, so repeated
    calls never reload or rebind.
    """
    spec = step_spec(vehicle, controller, substeps)
    result = build(spec, label=f"{spec.name} for {vehicle.name.split(' (')[0]}")
    cached = _COMPILED.get(result.key)
    if cached is not None:
        return cached._with_result(result)
    path = str(result.path.resolve())
    expected = identity(spec.name, spec.functions)
    if path not in _LIBRARIES:
        _LIBRARIES[path] = _Library(result, expected)
    compiled = CompiledStep(result, controller, int(substeps), _LIBRARIES[path], spec)
    compiled.identity = expected
    _COMPILED[result.key] = compiled
    return compiled
