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

import numpy as np

from ..control.environment_loop import CHANNELS, ENV_OUTPUT_NAMES, EOPT_NAMES, LAW_Y, environment_functions
from ..control.estimators import N_EPAR, N_XE, estimator_function
from ..errors import InputError, positive_int
from ..model.dynamics import IX
from ..model.parameters import Vehicle
from .batch_output import BatchOutput
from .compilation import BuildResult, BuildSpec, build
from .library import CFLAGS, RunOutput, capacity, default_threads, input_arrays
from .loading import bind, load
from .sources import THREADS_HEADER, package_source

#: Inputs of one environment run, in the order of the driver's ``in[]``.
ENV_INPUT_KEYS = ("x0", "xc0", "a0", "ref", "gains", "unc", "dist", "p", "opts", "eopts", "senv")
#: Sizes the library reports (auv_env_sizes).
ENV_SIZE_NAMES = ("x", "xc", "a0", "ref", "gains", "unc", "dist", "p", "opts", "eopts", "senv", "y")
#: Sensor groups and the group of each channel (:data:`CHANNELS`): one rate and one delay per group.
GROUPS = ("depth_sensor", "imu", "dvl")
CHANNEL_GROUP = (0, 1, 1, 1, 2, 2, 2, 1, 1, 1)
#: ``senv`` layout: (name, length).  seed and run are integers stored exactly as doubles (< 2^53).
SENV_FIELDS = (("seed", 1), ("run", 1), ("n_ctrl", 1), ("compute_delay", 1), ("n_sample", 3), ("n_delay", 3),
               ("sigma", len(CHANNELS)), ("bias", len(CHANNELS)), ("resolution", len(CHANNELS)), ("dropout", 1),
               ("current", 3), ("gm_phi", 3), ("gm_gain", 3), ("gm_sigma", 3),
               ("imu_average", 1), ("est", N_EPAR))
SENV_OFFSET = {}
_o = 0
for _name, _n in SENV_FIELDS:
    SENV_OFFSET[_name] = _o
    _o += _n
N_SENV = _o
#: Plant steps of true channel values the driver keeps (its ring buffer): a reading reaches back at
#: most a control period plus a sensor's delay plus its sample period.
RING_STEPS = 1024
#: The environment library's flags: those of the paper-setting step, and no FMA contraction
#: anywhere, so the generator and the sensors do the IEEE operations of their Python twin.
ENV_CFLAGS = CFLAGS + ("-ffp-contract=off",)

_DBL, _I64, _I32, _PTR = ctypes.c_double, ctypes.c_int64, ctypes.c_int32, ctypes.c_void_p
_N_IN = len(ENV_INPUT_KEYS)


class _EnvJob(ctypes.Structure):
    """``auv_env_job`` of env_driver.c."""

    _fields_ = [("inputs", _PTR * _N_IN), ("t0", _DBL), ("n_steps", _I64), ("decimate", _I64), ("capacity", _I64),
                ("t_out", _PTR), ("x_out", _PTR), ("y_out", _PTR), ("x_final", _PTR), ("absmax", _PTR),
                ("sumsq", _PTR), ("n_stat", _PTR), ("stats_from", _DBL), ("n_written", _I64), ("n_done", _I64),
                ("fail_code", _I32), ("fail_time", _DBL)]


class _EnvBatch(ctypes.Structure):
    """``auv_env_batch_args`` of env_driver.c."""

    _fields_ = [("n_runs", _I64), ("inputs", _PTR * _N_IN), ("stride", _I64 * _N_IN), ("t0", _DBL),
                ("n_steps", _I64), ("decimate", _I64), ("capacity", _I64), ("x_out", _PTR), ("y_out", _PTR),
                ("x_final", _PTR), ("absmax", _PTR), ("sumsq", _PTR), ("n_stat", _PTR), ("stats_from", _DBL),
                ("n_written", _PTR), ("n_done", _PTR), ("fail_code", _PTR), ("fail_time", _PTR), ("next", _I64)]


def env_library_name(controller: str, estimator: str = "none") -> str:
    """The name of an environment library: ``env_<controller>``, ``_est_<estimator>`` appended unless none."""
    return "env_" + controller.replace("-", "_") + ("" if estimator == "none" else "_est_" + estimator)


def env_spec(vehicle: Vehicle, controller: str, substeps: int = 1, estimator: str = "none") -> BuildSpec:
    """The build specification of one environment library (named by :func:`env_library_name`)."""
    ctrl, plant = environment_functions(vehicle, controller, substeps)
    est = estimator_function(estimator)
    name = env_library_name(controller, estimator)
    fns = (est, ctrl, plant)
    sizes = dict(NX=12, NXC=ctrl.numel_in(1), NA=plant.numel_in(1), NREF=plant.numel_in(6), NGAINS=ctrl.numel_in(4),
                 NUNC=plant.numel_in(7), NDIST=plant.numel_in(9), NP=plant.numel_in(8), NOPTS=plant.numel_in(11),
                 NEOPTS=plant.numel_in(12), NSENV=N_SENV, NY=plant.numel_out(2), NLAW=len(LAW_Y), NCH=len(CHANNELS),
                 NXE=N_XE, SZ_ARG=max(f.sz_arg() for f in fns), SZ_RES=max(f.sz_res() for f in fns),
                 SZ_IW=max(f.sz_iw() for f in fns), SZ_W=max(f.sz_w() for f in fns),
                 RING_STEPS=RING_STEPS, EOPT_H=EOPT_NAMES.index("h"), GROUP_DVL=GROUPS.index("dvl"),
                 GROUP_IMU=GROUPS.index("imu"))
    if plant.numel_out(2) != len(ENV_OUTPUT_NAMES):
        raise RuntimeError("env_plant's y does not match ENV_OUTPUT_NAMES")
    pre = [f"/* preamble written by auvdepth.codegen.env_library for {name} */",
           f"#define AUV_EST {est.name()}", f"#define AUV_CTRL {ctrl.name()}", f"#define AUV_PLANT {plant.name()}",
           f'#define AUV_HEADER "{name}.h"']
    pre += [f"#define AUV_{k} {v}" for k, v in sizes.items()]
    pre += [f"#define AUV_S_{k.upper()} {v}" for k, v in SENV_OFFSET.items()]
    pre.append("#define AUV_CHANNEL_STATE {" + ", ".join(str(IX[c]) for c in CHANNELS) + "}")
    pre.append("#define AUV_CHANNEL_GROUP {" + ", ".join(map(str, CHANNEL_GROUP)) + "}")
    extra_key = json.dumps({"nominal_vehicle": json.dumps(vehicle.params, sort_keys=True),
                            "substeps": int(substeps)}, sort_keys=True)
    return BuildSpec(name=name, functions=fns,
                     extra_sources=(("noise.h", package_source("noise.h")), (THREADS_HEADER, package_source(THREADS_HEADER)),
                                    ("env_driver.c", "\n".join(pre) + "\n\n" + package_source("env_driver.c"))),
                     extra_key=extra_key, cflags=ENV_CFLAGS)


class EnvStep:
    """A compiled environment loop, loaded and bound (from :func:`compiled_env`)."""

    def __init__(self, result: BuildResult, controller: str, estimator: str = "none"):
        self.build_result = result
        self.controller, self.estimator = controller, estimator
        lib = load(result)
        sizes = bind(lib, "auv_env_sizes", ctypes.c_int, [_PTR])
        self._run = bind(lib, "auv_env_run", _I64, [ctypes.POINTER(_EnvJob)])
        self._batch = bind(lib, "auv_env_batch", ctypes.c_int, [ctypes.POINTER(_EnvBatch), ctypes.c_int])
        self.normal = bind(lib, "auv_env_normal", _DBL, [ctypes.c_uint64] * 4)
        self.uniform = bind(lib, "auv_env_uniform", _DBL, [ctypes.c_uint64] * 4)
        out = np.zeros(len(ENV_SIZE_NAMES), dtype=np.int64)
        sizes(out.ctypes.data)
        self.sizes = dict(zip(ENV_SIZE_NAMES, out.tolist()))

    def _arrays(self, inputs: dict) -> list:
        est = inputs.get("estimator", "none")
        if est != self.estimator:            # senv carries that estimator's tuning: refuse, never mix
            raise InputError(f"the inputs are for the estimator '{est}' but this environment library runs "
                             f"'{self.estimator}'; build it with compiled_env(..., estimator='{est}')")
        return input_arrays(inputs, ENV_INPUT_KEYS, self._in_sizes(), "the environment loop")

    def _in_sizes(self):
        return tuple(self.sizes[k] for k in ENV_SIZE_NAMES[:-1])

    def run(self, inputs: dict, n_steps: int, decimate: int = 1) -> RunOutput:
        """One whole run in C: rows as :meth:`auvdepth.codegen.library.CompiledStep.run` (``xc`` is None)."""
        n_steps, decimate = positive_int(n_steps, "n_steps"), positive_int(decimate, "decimate")
        arrs = self._arrays(inputs)
        cap = capacity(n_steps, decimate)
        t, x, y = np.empty(cap), np.empty((cap, self.sizes["x"])), np.empty((cap, self.sizes["y"]))
        job = _EnvJob(inputs=(_PTR * _N_IN)(*(a.ctypes.data for a in arrs)), t0=0.0, n_steps=n_steps,
                      decimate=decimate, capacity=cap, t_out=t.ctypes.data, x_out=x.ctypes.data, y_out=y.ctypes.data)
        n = self._run(ctypes.byref(job))
        return RunOutput(t[:n], x[:n], None, y[:n], int(job.fail_code), float(job.fail_time))

    def batch(self, inputs: list, n_steps: int, decimate: int = 1, n_threads: int | None = None,
              series: bool = True, stats_from: float = 0.0) -> BatchOutput:
        """Many runs over threads (one dict of inputs per run); outputs as :class:`~.library.BatchOutput`."""
        n_steps, decimate = positive_int(n_steps, "n_steps"), positive_int(decimate, "decimate")
        if not inputs:
            raise InputError("a batch needs at least one run")
        n_runs = len(inputs)
        per_run = [self._arrays(r) for r in inputs]
        stacked, strides = [], []
        for m, size in enumerate(self._in_sizes()):
            col = np.array([r[m] for r in per_run])
            if np.array_equal(col, np.broadcast_to(col[0], col.shape)):
                stacked.append(np.ascontiguousarray(col[0])), strides.append(0)
            else:
                stacked.append(np.ascontiguousarray(col)), strides.append(size)
        h = float(stacked[ENV_INPUT_KEYS.index("eopts")].reshape(-1, self.sizes["eopts"])[0, EOPT_NAMES.index("h")])
        n_threads = default_threads() if n_threads is None else positive_int(n_threads, "n_threads")
        cap = capacity(n_steps, decimate)
        nx, ny = self.sizes["x"], self.sizes["y"]
        x = np.full((n_runs, cap, nx), np.nan) if series else None
        y = np.full((n_runs, cap, ny), np.nan) if series else None
        x_final = np.empty((n_runs, nx))
        absmax, sumsq, n_stat = np.empty((n_runs, nx + ny)), np.empty((n_runs, nx + ny)), np.empty(n_runs, np.int64)
        n_written, n_done = np.empty(n_runs, np.int64), np.empty(n_runs, np.int64)
        fail_code, fail_time = np.empty(n_runs, np.int32), np.empty(n_runs)
        ptr = lambda a: None if a is None else a.ctypes.data                                  # noqa: E731
        job = _EnvBatch(n_runs=n_runs, inputs=(_PTR * _N_IN)(*(a.ctypes.data for a in stacked)),
                        stride=(_I64 * _N_IN)(*strides), t0=0.0, n_steps=n_steps, decimate=decimate, capacity=cap,
                        x_out=ptr(x), y_out=ptr(y), x_final=ptr(x_final), absmax=ptr(absmax), sumsq=ptr(sumsq),
                        n_stat=ptr(n_stat), stats_from=float(stats_from), n_written=ptr(n_written),
                        n_done=ptr(n_done), fail_code=ptr(fail_code), fail_time=ptr(fail_time))
        used = self._batch(ctypes.byref(job), n_threads)
        with np.errstate(invalid="ignore", divide="ignore"):
            rms = np.sqrt(sumsq / n_stat[:, None])
        t = np.arange(cap) * decimate * h
        return BatchOutput(t=t, x=x, y=y, fail_code=fail_code.astype(int), fail_time=fail_time, n_written=n_written,
                           n_done=n_done, x_final=x_final, absmax=absmax, rms=rms, n_stat=n_stat, decimate=decimate,
                           n_steps=n_steps, threads=int(used), output_names=ENV_OUTPUT_NAMES)


#: Loaded environment libraries by cache key.
_LOADED: dict[str, EnvStep] = {}


def compiled_env(vehicle: Vehicle, controller: str, substeps: int = 1, estimator: str = "none") -> EnvStep:
    """Build (or reuse), load and bind the environment library of ``controller`` with ``estimator``."""
    result = build(env_spec(vehicle, controller, substeps, estimator))
    if result.key not in _LOADED:
        _LOADED[result.key] = EnvStep(result, controller, estimator)
    return _LOADED[result.key]
