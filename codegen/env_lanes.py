"""The environment loop in SIMD lanes: ``codegen/env_lanes.c`` around the emitted lane functions.

The scalar environment library (:mod:`.env_library`) compiles CasADi's C code of the estimator,
the law and the plant step, and ``env_driver.c`` runs one run per thread.  This library emits the
same three SX functions as lane functions with the emitter of the plain lanes
(:func:`auvdepth.codegen.simd.emit_lane_functions`) and runs K runs per lane group in
``env_lanes.c``: the sensors (rates, delays, quantisation, dropouts, the IMU average), the
counter-based noise (``noise_lanes.h``: the numbers of ``noise.h``, vectorised, bit for bit), the
estimator, the supervisor and heading autopilot inside the law, the actuators, the current and the
waves (each run's sea drawn at its start, by ``auv_sea.h``, as in ``env_driver.c``), with
per-lane masks where the lanes' control steps differ.

It takes the batch arguments of the scalar driver (``auv_env_batch``) and writes the same outputs.
Arithmetic rounds as in the scalar library (no FMA contraction, no reassociation), and with
``math="shared"`` (the default) the transcendentals are the scalar library's too: both call the
functions of ``codegen/auv_math.h`` (:mod:`.shared_math`), so the lanes are bit-identical to the
scalar driver at lane speed.  ``math="libmvec"`` (libmvec's vector functions) and ``math="exact"``
(glibc's scalar functions, once per lane) round differently from the scalar driver's shared
functions, a few ulps; they are kept to measure what the shared functions cost and change.
"""

from __future__ import annotations

import ctypes
import json

import numpy as np

from ..errors import InputError
from ..model.parameters import Vehicle
from .compilation import BuildResult, BuildSpec, build
from .env_library import env_library_name, env_preamble
from .lane_parts import library_flags
from .library import default_lanes
from .loading import bind, check_identity, identity, load
from .run_structs import BatchArgs
from .shared_math import MATH_HEADER
from .simd import CFLAGS as LANE_CFLAGS
from .simd import DEFAULT_LANES, ISAS, LIBS, MATH_MODES, LoadedLanes, emit_lane_functions, isa_level, lanes_or_scalar
from .sources import RUN_HEADER, SEA_HEADER, THREADS_HEADER, package_source

__all__ = ["EnvLaneLibrary", "env_lane_library", "env_lane_spec", "env_lanes_for"]

#: The lane functions' C names, by the role of the function (env_preamble's order: est, ctrl, plant).
LANE_PREFIXES = ("auv_est_lanes", "auv_ctrl_lanes", "auv_plant_lanes")
#: What auv_env_lane_time times (its ``which``): the three lane functions, and K x 10 normal numbers.
TIMED = ("estimator", "law", "plant", "normals")
_P, _D, _I64 = ctypes.c_void_p, ctypes.c_double, ctypes.c_int64
#: The plain lanes' flags and -fno-trapping-math: without it GCC keeps floor() a libm call (the
#: shifter's position grid and the sensors' resolution round with it), which stops the
#: vectorisation of the whole plant step; with it floor is vroundpd/vrndscalepd, the same values.
#: The flag is about floating-point exception traps, which nothing here enables; it allows no
#: reassociation or contraction (the lanes stay bit-identical to the scalar driver: a test).
ENV_LANE_CFLAGS = (*LANE_CFLAGS, "-fno-trapping-math")


def _targets() -> list[str]:
    """The preamble's ``AUV_TARGET_<ISA>`` attributes and ``AUV_ISA_<ISA>_TEST`` checks, from :data:`ISAS`."""
    out = []
    for isa, target, test in ISAS:
        attr = f'__attribute__((target("{target}")))' if target else ""
        out += [f"#define AUV_TARGET_{isa.upper()} {attr}", f"#define AUV_ISA_{isa.upper()}_TEST ({test})"]
    return out


def env_lane_spec(vehicle: Vehicle, controller: str, substeps: int = 1, estimator: str = "none",
                  lanes: int = DEFAULT_LANES, math: str = "shared", n_waves: int = 0) -> BuildSpec:
    """The build specification of the lane library of one environment loop.

    Returns
    -------
    BuildSpec
        ``<env library name>_lanes``: no CasADi-generated code; the emitted ``env_lane_step.h``,
        ``noise.h``, ``noise_lanes.h``, ``env_lane_sensors.h`` and ``env_lanes.c`` behind env_library's
        preamble.
    """
    fns, lines, key = env_preamble(vehicle, controller, substeps, estimator, n_waves)
    name = env_library_name(controller, estimator, n_waves) + "_lanes"
    pre = [f"/* preamble written by auvdepth.codegen.env_lanes for {name} */", *lines, *_targets(),
           f'#define AUV_IDENTITY "{identity(name, fns)}"']
    step = emit_lane_functions(dict(zip(LANE_PREFIXES, fns, strict=True)), lanes, math)
    return BuildSpec(name=name, functions=(),
                     extra_sources=(("env_lane_step.h", step), ("noise.h", package_source("noise.h")),
                                    ("noise_lanes.h", package_source("noise_lanes.h")),
                                    (MATH_HEADER, package_source(MATH_HEADER)),
                                    ("env_lane_sensors.h", package_source("env_lane_sensors.h")),
                                    (THREADS_HEADER, package_source(THREADS_HEADER)),
                                    (RUN_HEADER, package_source(RUN_HEADER)),
                                    (SEA_HEADER, package_source(SEA_HEADER)),
                                    ("env_lanes.c", "\n".join(pre) + "\n\n" + package_source("env_lanes.c"))),
                     extra_key=json.dumps({"env": key, "lanes": lanes, "math": math}, sort_keys=True),
                     cflags=library_flags(ENV_LANE_CFLAGS, [f.n_instructions() for f in fns]), libs=LIBS)


class EnvLaneLibrary(LoadedLanes):
    """A loaded environment lane library (built by :func:`env_lane_library`): the lane batch of
    :class:`~.simd.LoadedLanes` (``auv_env_lane_batch``, the scalar driver's ``auv_env_batch`` on lane
    groups), the vectorised generator and the floor's timer."""

    prefix = "auv_env_lane"

    def __init__(self, result: BuildResult, math: str):
        super().__init__(result, math)
        self._normals = bind(self._lib, "auv_env_lane_normals", ctypes.c_int, [_I64, _P, _P, _P, ctypes.c_int])
        self._time = bind(self._lib, "auv_env_lane_time", _D, [ctypes.POINTER(BatchArgs), ctypes.c_int,
                                                                ctypes.c_int, _I64])

    def normals(self, keys, counters, isa: str | None = None) -> np.ndarray:
        """The vectorised generator: ``auv_normal(keys[i], counters[i])`` for every i (for the tests)."""
        keys = np.ascontiguousarray(keys, dtype=np.uint64)
        counters = np.ascontiguousarray(counters, dtype=np.uint64)
        z = np.empty(len(keys))
        if self._normals(len(keys), keys.ctypes.data, counters.ctypes.data, z.ctypes.data, isa_level(isa)):
            raise MemoryError("the vectorised generator could not allocate its scratch")
        return z

    def ticks(self, args: BatchArgs, which: str, isa: str | None = None, reps: int = 500, rounds: int = 20) -> float:
        """TSC ticks of one call of a lane function alone (:data:`TIMED`), all K lanes on run 0 of ``args``;
        the fastest of ``rounds`` (a preempted round only reads slower)."""
        level, code = isa_level(isa), TIMED.index(which)
        best = min(self._time(ctypes.byref(args), level, code, int(reps)) for _ in range(rounds))
        if best < 0:
            raise MemoryError("the environment lane timer could not allocate its lane buffers")
        return best


_LOADED: dict[str, EnvLaneLibrary] = {}
_SPECS: dict[tuple, BuildSpec] = {}


def env_lane_library(vehicle: Vehicle, controller: str, substeps: int = 1, estimator: str = "none",
                     math: str = "shared", n_waves: int = 0) -> EnvLaneLibrary:
    """Build (or reuse) and load the environment lane library (:func:`env_lane_spec`; ``n_waves`` wave
    components, as :func:`~.env_library.compiled_env`).

    Raises
    ------
    InputError
        For an unknown ``math``.
    BuildError
        If the compile fails.
    """
    if math not in MATH_MODES:
        raise InputError(f"math must be one of {', '.join(MATH_MODES)}, got {math!r}")
    spec_key = (vehicle.params_json(), controller, int(substeps), estimator, math, int(n_waves))
    if spec_key not in _SPECS:                       # emitting takes ~50 ms; the build cache is checked every call
        _SPECS[spec_key] = env_lane_spec(vehicle, controller, substeps, estimator, math=math, n_waves=n_waves)
    spec = _SPECS[spec_key]
    result = build(spec)
    if result.key not in _LOADED:
        fns, _, _ = env_preamble(vehicle, controller, substeps, estimator, n_waves)
        check_identity(load(result), identity(spec.name, fns), result.path)
        _LOADED[result.key] = EnvLaneLibrary(result, math)
    return _LOADED[result.key]


def env_lanes_for(vehicle: Vehicle, controller: str, substeps: int = 1, estimator: str = "none",
                  simd: bool | None = None, math: str = "shared", n_waves: int = 0) -> EnvLaneLibrary | None:
    """The lane library an environment batch runs in, as the plain batch chooses its lanes.

    Parameters
    ----------
    simd : bool, optional
        None (default): the lanes where the CPU has AVX2 and FMA (:func:`~.simd.simd_supported`), and
        the scalar driver, with a warning, if they cannot be built; True: the lanes (a failed build
        raises); False: None, the scalar environment driver.

    Returns
    -------
    EnvLaneLibrary or None
    """
    if simd is False or (simd is None and not default_lanes(controller)):
        return None
    return lanes_or_scalar(lambda: env_lane_library(vehicle, controller, substeps, estimator, math, n_waves),
                           bool(simd), "environment", "scalar environment driver")
