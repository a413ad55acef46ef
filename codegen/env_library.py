"""The compiled environment loop: sensors, control period, actuators and current, in generated C.

The two functions of :func:`auvdepth.control.environment_loop.environment_functions`
are generated together with ``codegen/env_driver.c`` (the loop) and
``codegen/noise.h`` (the counter-based generator, twin of :mod:`.noise`) into
one library per (controller, substeps, nominal vehicle), through the cache of
:mod:`.compilation`.  Everything else is a runtime input, so a Monte Carlo
over sensors, noise levels, actuators and currents never compiles.

Inputs of a run are the arrays :data:`ENV_INPUT_KEYS`; ``senv`` packs the
sensors, the timing and the random streams in the layout :data:`SENV_FIELDS`
(written into the C preamble, so nothing is typed twice).
"""

from __future__ import annotations

import ctypes
import json
import threading

import numpy as np

from ..control.environment_loop import CHANNELS, ENV_OUTPUT_NAMES, EOPTS, LAW_Y, environment_functions
from ..control.estimators import N_EPAR, N_XE, estimator_function
from ..errors import InputError, positive_int
from ..layout import Layout
from ..model.dynamics import IX
from ..model.parameters import Vehicle
from ..model.waves import MAX_WAVE_COMPONENTS, wave_table_size
from .batch_output import BatchOutput
from .compilation import BuildResult, BuildSpec, build
from .library import CFLAGS, RunOutput, capacity, default_threads, input_arrays
from .loading import bind, check_identity, identity, load
from .optimisation import large_function_cflags
from .run_structs import BatchArgs, BatchArrays, Grid, Job, job
from .shared_math import MATH_HEADER, REDIRECT_HEADER, redirect_header
from .sources import FAILURE_HEADER, RUN_HEADER, SEA_HEADER, THREADS_HEADER, package_source

#: Inputs of one environment run, in the order of the driver's ``in[]``.
ENV_INPUT_KEYS = ("x0", "xc0", "a0", "ref", "gains", "unc", "dist", "p", "opts", "eopts", "senv")
#: Sizes the library reports (auv_env_sizes).
ENV_SIZE_NAMES = ("x", "xc", "a0", "ref", "gains", "unc", "dist", "p", "opts", "eopts", "senv", "y")
#: Sensor groups and the group of each channel (:data:`CHANNELS`): one rate and one delay per group.
GROUPS = ("depth_sensor", "imu", "dvl")
#: Seconds between two looks at a stoppable run's ``stop`` (:meth:`EnvStep.run`).
STOP_POLL_S = 0.02
CHANNEL_GROUP = (0, 1, 1, 1, 2, 2, 2, 1, 1, 1)
#: ``senv`` layout: (name, length).  seed and run are integers stored exactly as doubles (< 2^53).
SENV_FIELDS = (("seed", 1), ("run", 1), ("n_ctrl", 1), ("compute_delay", 1), ("n_sample", 3), ("n_delay", 3),
               ("sigma", len(CHANNELS)), ("bias", len(CHANNELS)), ("resolution", len(CHANNELS)), ("dropout", 1),
               ("current", 3), ("gm_phi", 3), ("gm_gain", 3), ("gm_sigma", 3),
               ("imu_average", 1), ("est", N_EPAR),
               ("waves", 1), ("wave_direction", 2), ("wave_amplitude", MAX_WAVE_COMPONENTS),
               ("wave_low", MAX_WAVE_COMPONENTS), ("wave_high", MAX_WAVE_COMPONENTS))
#: The waves' fields: the components the run's library has (0: calm sea; at most MAX_WAVE_COMPONENTS), the
#: direction the waves travel to (cos, sin), each component's amplitude (m) and frequency bin (rad/s), the
#: first ``waves`` entries used; the driver draws each one's frequency in its bin and its phase (auv_init_sea
#: in env_driver.c).
#: The fields of ``senv``, read and written by name (``SENV.view(senv).n_ctrl``, ``SENV.pack(values)``).
SENV = Layout("senv", SENV_FIELDS)
N_SENV = SENV.size
#: Plant steps of true channel values the driver keeps (its ring buffer): a reading reaches back at
#: most a control period plus a sensor's delay plus its sample period.
RING_STEPS = 1024
#: The environment library's flags: those of the paper-setting step, and no FMA contraction
#: anywhere, so the generator and the sensors do the IEEE operations of their Python twin; and the
#: shared transcendentals (:mod:`.shared_math`) in place of glibc's, so that the lanes, which call
#: the same, agree with this driver to the bit.
ENV_CFLAGS = (*CFLAGS, "-ffp-contract=off", "-include", REDIRECT_HEADER)
#: The flags of a ``math="glibc"`` library: glibc's transcendentals, those of the interpreted CasADi twin.
GLIBC_ENV_CFLAGS = (*CFLAGS, "-ffp-contract=off")
#: The transcendentals an environment library calls: ``shared``, those of ``codegen/auv_math.h``, which the
#: environment lanes call too (every study's library); ``glibc``, glibc's, which CasADi's interpreter calls
#: (the library the interpreted twin is checked against to the bit: tests/scripts/test_env_simulate.py).
ENV_MATH = ("shared", "glibc")

_DBL, _I64, _PTR = ctypes.c_double, ctypes.c_int64, ctypes.c_void_p


def env_library_name(controller: str, estimator: str = "none", n_waves: int = 0) -> str:
    """The name of an environment library: ``env_<controller>``, ``_est_<estimator>`` appended unless none,
    ``_waves`` with waves."""
    return ("env_" + controller.replace("-", "_") + ("" if estimator == "none" else "_est_" + estimator)
            + ("_waves" if n_waves else ""))


def env_preamble(vehicle: Vehicle, controller: str, substeps: int = 1, estimator: str = "none",
                 n_waves: int = 0) -> tuple:
    """``(functions, lines, extra_key)``: the three functions of an environment library, the C preamble
    that wires them by name (sizes, senv layout, channel tables, slots) and what else keys its build.

    The scalar driver (:func:`env_spec`) and the lanes (:mod:`.env_lanes`) read the same preamble.
    """
    ctrl, plant = environment_functions(vehicle, controller, substeps, n_waves)
    est = estimator_function(estimator)
    fns = (est, ctrl, plant)
    sizes = dict(NX=12, NXC=ctrl.numel_in("xc"), NA=plant.numel_in("a"), NREF=plant.numel_in("ref"),
                 NGAINS=ctrl.numel_in("gains"), NUNC=plant.numel_in("unc"), NDIST=plant.numel_in("dist"),
                 NP=plant.numel_in("p"), NOPTS=plant.numel_in("opts"), NEOPTS=plant.numel_in("eopts"), NSENV=N_SENV,
                 NY=plant.numel_out("y"), NLAW=len(LAW_Y), NCH=len(CHANNELS),
                 NXE=N_XE, SZ_ARG=max(f.sz_arg() for f in fns), SZ_RES=max(f.sz_res() for f in fns),
                 SZ_IW=max(f.sz_iw() for f in fns), SZ_W=max(f.sz_w() for f in fns),
                 RING_STEPS=RING_STEPS, EOPT_H=EOPTS.offset["h"], GROUP_DVL=GROUPS.index("dvl"),
                 GROUP_IMU=GROUPS.index("imu"), NWAVES=n_waves, NSEA=plant.numel_in("sea"))
    if plant.numel_out("y") != len(ENV_OUTPUT_NAMES):
        raise RuntimeError("env_plant's y does not match ENV_OUTPUT_NAMES")
    pre = [f"#define AUV_{k} {v}" for k, v in sizes.items()]
    # The slot of each named input and output of the three functions: the driver wires them by name.
    roles = (("EST", est), ("CTRL", ctrl), ("PLANT", plant))
    pre += [f"#define AUV_{role}_{kind}_{n.upper()} {i}" for role, fn in roles
            for kind, names in (("IN", fn.name_in()), ("OUT", fn.name_out())) for i, n in enumerate(names)]
    pre += [f"#define AUV_{role}_N_{kind} {len(names)}" for role, fn in roles
            for kind, names in (("IN", fn.name_in()), ("OUT", fn.name_out()))]
    pre += [f"#define AUV_S_{k.upper()} {v}" for k, v in SENV.offset.items()]
    pre.append("#define AUV_CHANNEL_STATE {" + ", ".join(str(IX[c]) for c in CHANNELS) + "}")
    pre.append("#define AUV_CHANNEL_GROUP {" + ", ".join(map(str, CHANNEL_GROUP)) + "}")
    extra_key = json.dumps({"nominal_vehicle": vehicle.params_json(),
                            "substeps": int(substeps), "n_waves": int(n_waves)}, sort_keys=True)
    return fns, pre, extra_key


def env_spec(vehicle: Vehicle, controller: str, substeps: int = 1, estimator: str = "none",
             n_waves: int = 0, math: str = "shared") -> BuildSpec:
    """The build specification of one environment library (named by :func:`env_library_name`; ``math``:
    :data:`ENV_MATH`)."""
    if math not in ENV_MATH:
        raise InputError(f"math must be one of {', '.join(ENV_MATH)}, got {math!r}")
    fns, lines, extra_key = env_preamble(vehicle, controller, substeps, estimator, n_waves)
    est, ctrl, plant = fns
    name = env_library_name(controller, estimator, n_waves) + ("" if math == "shared" else "_glibc")
    pre = [f"/* preamble written by auvdepth.codegen.env_library for {name} */",
           f"#define AUV_EST {est.name()}", f"#define AUV_CTRL {ctrl.name()}", f"#define AUV_PLANT {plant.name()}",
           f'#define AUV_HEADER "{name}.h"', *lines]
    pre.append(f'#define AUV_IDENTITY "{identity(name, fns)}"')         # checked at load
    return BuildSpec(name=name, functions=fns,
                     extra_sources=(("noise.h", package_source("noise.h")), (THREADS_HEADER, package_source(THREADS_HEADER)),
                                    *_math_sources(math),
                                    (RUN_HEADER, package_source(RUN_HEADER)),
                                    (FAILURE_HEADER, package_source(FAILURE_HEADER)),
                                    (SEA_HEADER, package_source(SEA_HEADER)),
                                    ("env_driver.c", "\n".join(pre) + "\n\n" + package_source("env_driver.c"))),
                     extra_key=extra_key, cflags=ENV_CFLAGS if math == "shared" else GLIBC_ENV_CFLAGS,
                     generated_cflags=large_function_cflags(fns))


def _math_sources(math: str) -> tuple:
    """The shared transcendentals' headers a library of ``math`` (:data:`ENV_MATH`) is compiled with."""
    return ((MATH_HEADER, package_source(MATH_HEADER)), (REDIRECT_HEADER, redirect_header())) if math == "shared" else ()



def stack_env_inputs(inputs: list, arrays, in_sizes) -> tuple:
    """``(stacked, strides, h)``: a batch's per-run input arrays (``arrays(run)``, driver order) as the C
    batch takes them (an input equal in every run passed once, stride 0), and the plant step h of run 0."""
    if not inputs:
        raise InputError("a batch needs at least one run")
    per_run = [arrays(r) for r in inputs]
    stacked, strides = [], []
    for m, size in enumerate(in_sizes):
        col = np.array([r[m] for r in per_run])
        if np.array_equal(col, np.broadcast_to(col[0], col.shape)):
            stacked.append(np.ascontiguousarray(col[0])), strides.append(0)
        else:
            stacked.append(np.ascontiguousarray(col)), strides.append(size)
    eopts = stacked[ENV_INPUT_KEYS.index("eopts")].reshape(-1, in_sizes[ENV_INPUT_KEYS.index("eopts")])
    if np.any(eopts[:, EOPTS.offset["h"]] != eopts[0, EOPTS.offset["h"]]):
        raise InputError("all runs of a batch need the same plant step h (--dt): they share one time grid")
    return stacked, strides, float(EOPTS.view(eopts[0]).h)


class EnvStep:
    """A compiled environment loop, loaded and bound (from :func:`compiled_env`)."""

    def __init__(self, result: BuildResult, controller: str, estimator: str = "none", n_waves: int = 0):
        self.build_result = result
        self.controller, self.estimator, self.n_waves = controller, estimator, n_waves
        lib = load(result)
        sizes = bind(lib, "auv_env_sizes", ctypes.c_int, [_PTR])
        self._run = bind(lib, "auv_env_run", _I64, [ctypes.POINTER(Job)])
        self._stop = bind(lib, "auv_env_stop", None, [ctypes.c_int])
        self._batch = bind(lib, "auv_env_batch", ctypes.c_int, [ctypes.POINTER(BatchArgs), ctypes.c_int])
        self.normal = bind(lib, "auv_env_normal", _DBL, [ctypes.c_uint64] * 4)
        self.uniform = bind(lib, "auv_env_uniform", _DBL, [ctypes.c_uint64] * 4)
        self._sea = bind(lib, "auv_env_sea", ctypes.c_int, [_PTR, _PTR])
        self._first_reading = bind(lib, "auv_env_first_reading", ctypes.c_int, [_PTR, _PTR, _PTR])
        out = np.zeros(len(ENV_SIZE_NAMES), dtype=np.int64)
        sizes(out.ctypes.data)
        self.sizes = dict(zip(ENV_SIZE_NAMES, out.tolist(), strict=True))

    def _arrays(self, inputs: dict) -> list:
        est = inputs.get("estimator", "none")
        if est != self.estimator:            # senv carries that estimator's tuning: refuse, never mix
            raise InputError(f"the inputs are for the estimator '{est}' but this environment library runs "
                             f"'{self.estimator}'; build it with compiled_env(..., estimator='{est}')")
        waves = int(SENV.view(inputs["senv"]).waves)
        if waves != self.n_waves:            # a sea on a library without one (or the reverse): refuse
            raise InputError(f"the inputs have {waves} wave components but this environment library has "
                             f"{self.n_waves}; build it with compiled_env(..., n_waves={waves})")
        return input_arrays(inputs, ENV_INPUT_KEYS, self._in_sizes(), "the environment loop")

    def sea(self, senv) -> np.ndarray:
        """The sea table the C driver draws for a run's ``senv`` (auv_init_sea; the tests compare it with
        the Python twin's)."""
        senv = np.ascontiguousarray(senv, dtype=float)
        out = np.zeros(wave_table_size(self.n_waves))
        self._sea(senv.ctypes.data, out.ctypes.data)
        return out

    def first_reading(self, senv, x0) -> np.ndarray:
        """The channels the law reads at step 0 of a run (:data:`CHANNELS` order): the driver's first
        readings through the estimator (``auv_env_first_reading``; the interpreted twin is
        :func:`auvdepth.scripts.simulation.env_sensors.first_reading`)."""
        senv = np.ascontiguousarray(senv, dtype=float)
        x0 = np.ascontiguousarray(x0, dtype=float)
        if senv.shape != (N_SENV,) or x0.shape != (self.sizes["x"],):
            raise InputError(f"first_reading needs senv of {N_SENV} values and x0 of {self.sizes['x']}, "
                             f"got {senv.shape} and {x0.shape}")
        m_hat = np.empty(len(CHANNELS))
        if self._first_reading(senv.ctypes.data, x0.ctypes.data, m_hat.ctypes.data):
            raise InputError("the estimator could not evaluate the first readings of this run")
        return m_hat

    def _in_sizes(self):
        return tuple(self.sizes[k] for k in ENV_SIZE_NAMES[:-1])

    def run(self, inputs: dict, n_steps: int, decimate: int = 1, stop=None) -> RunOutput:
        """One whole run in C: rows as :meth:`auvdepth.codegen.library.CompiledStep.run` (``xc`` is None).

        ``stop``: a callable polled every :data:`STOP_POLL_S` while the run goes on (in a thread of its own,
        so that this thread takes the signals); once it returns true the run ends before its next step,
        with the rows so far (``fail_code`` 0, fewer steps than ``n_steps``).
        """
        n_steps, decimate = positive_int(n_steps, "n_steps"), positive_int(decimate, "decimate")
        arrs = self._arrays(inputs)
        cap = capacity(n_steps, decimate)
        t, x, y = np.empty(cap), np.empty((cap, self.sizes["x"])), np.empty((cap, self.sizes["y"]))
        grid = Grid(t0=0.0, n_steps=n_steps, decimate=decimate, capacity=cap, stats_from=0.0, k0=0)
        j = job(arrs, grid, t_out=t, x_out=x, y_out=y)
        n = self._run(ctypes.byref(j)) if stop is None else self._run_stoppable(j, stop)
        return RunOutput(t[:n], x[:n], None, y[:n], int(j.outcome.fail_code), float(j.outcome.fail_time))

    def _run_stoppable(self, j, stop) -> int:
        """``auv_env_run`` in a worker thread (ctypes releases the GIL) while this one polls ``stop``."""
        rows = []
        worker = threading.Thread(target=lambda: rows.append(self._run(ctypes.byref(j))), daemon=True)
        self._stop(0)
        worker.start()
        try:
            while worker.is_alive():
                worker.join(STOP_POLL_S)
                if stop():
                    self._stop(1)               # the driver ends before its next step
        finally:
            self._stop(1)                       # an exception here (e.g. a second Ctrl-C): end the run too
            worker.join()
            self._stop(0)
        return rows[0]

    def batch(self, inputs: list, n_steps: int, decimate: int = 1, n_threads: int | None = None,
              series: bool = True, stats_from: float = 0.0, lanes=None, isa: str | None = None) -> BatchOutput:
        """Many runs over threads (one dict of inputs per run); outputs as :class:`~.library.BatchOutput`.

        ``lanes``: an :class:`~.env_lanes.EnvLaneLibrary` of this loop to run the batch in SIMD lanes
        (the same outputs within the lanes' bounds; ``isa`` forces one of its instruction sets), or
        None for this scalar driver.
        """
        n_steps, decimate = positive_int(n_steps, "n_steps"), positive_int(decimate, "decimate")
        stacked, strides, h = stack_env_inputs(inputs, self._arrays, self._in_sizes())
        n_threads = default_threads() if n_threads is None else positive_int(n_threads, "n_threads")
        grid = Grid(t0=0.0, n_steps=n_steps, decimate=decimate, capacity=capacity(n_steps, decimate),
                    stats_from=float(stats_from), k0=0)
        arrays = BatchArrays.allocate(len(inputs), grid.capacity, self.sizes["x"], self.sizes["y"], series)
        args = arrays.args(stacked, strides, grid)
        used = lanes.batch(args, n_threads, isa) if lanes is not None else self._batch(ctypes.byref(args), n_threads)
        t = np.arange(grid.capacity) * decimate * h
        return arrays.output(t, grid, used, simd=lanes is not None, output_names=ENV_OUTPUT_NAMES)


#: Loaded environment libraries by cache key.
_LOADED: dict[str, EnvStep] = {}


def compiled_env(vehicle: Vehicle, controller: str, substeps: int = 1, estimator: str = "none",
                 n_waves: int = 0, math: str = "shared") -> EnvStep:
    """Build (or reuse), load and bind the environment library of ``controller`` with ``estimator`` (and
    ``n_waves`` wave components: 0, a calm sea, to :data:`~auvdepth.model.waves.MAX_WAVE_COMPONENTS`;
    ``math``: :data:`ENV_MATH`)."""
    spec = env_spec(vehicle, controller, substeps, estimator, n_waves, math)
    result = build(spec)
    if result.key not in _LOADED:
        check_identity(load(result), identity(spec.name, spec.functions), result.path)   # before binding
        _LOADED[result.key] = EnvStep(result, controller, estimator, n_waves)
    return _LOADED[result.key]
