"""One closed-loop run: :func:`simulate`, the only place where the backend is chosen.

``generated``: the compiled C library (:mod:`auvdepth.codegen.library`), the
fast path of ``auvdepth sim``.  ``interpreted``: the same CasADi step
function called from a Python loop, the reference for checking the
generated code.  Both give the same rows (the tests assert 1e-10 relative;
in practice they agree to the bit).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ...codegen.library import compiled_step
from ...control.closed_loop import FAIL_INDEX, N_Y, closed_loop_step
from ...control.reference import Reference
from ...errors import InputError
from ...model.parameters import Vehicle
from .env_simulate import simulate_environment
from .result import SimResult
from .settings import SimSettings, step_inputs

#: Simulation backends of :func:`simulate`.
BACKENDS = ("generated", "interpreted")


def simulate(vehicle: Vehicle, ref: Reference, settings: SimSettings, backend: str = "generated") -> SimResult:
    """Run the closed loop on the chosen backend.

    Parameters
    ----------
    vehicle : Vehicle
        Nominal vehicle: the controller's model (baked into generated code)
        and the plant's default parameters (``settings.plant_params`` override
        them at run time).
    ref : Reference
    settings : SimSettings
    backend : {"generated", "interpreted"}

    Returns
    -------
    SimResult
        ``t[k]``, the state at ``t[k]``, the diagnostics of the step from
        ``t[k]``, every ``settings.decimate``-th step; the run stops at the
        first non-zero failure code, and one more row holds the failing state.

    Raises
    ------
    InputError
        For an unknown backend, settings the vehicle cannot take, or a run too large for memory.
    BuildError
        If the generated library cannot be compiled.
    """
    if backend not in BACKENDS:
        raise InputError(f"unknown backend '{backend}'; choose one of {', '.join(BACKENDS)}")
    settings.check_storage()
    if settings.environment is not None:                   # sensors, control period, actuators, current
        return simulate_environment(vehicle, ref, settings, backend)
    if backend == "generated":
        return _simulate_generated(vehicle, ref, settings)
    return _simulate_interpreted(vehicle, ref, settings)


def _simulate_generated(vehicle: Vehicle, ref: Reference, s: SimSettings) -> SimResult:
    """The run in generated C (one call of the driver's whole run)."""
    inp = step_inputs(vehicle, ref, s)
    out = compiled_step(vehicle, s.controller, s.substeps).run(inp, s.n_steps, s.decimate)
    return SimResult(out.t, out.x, out.y, out.fail_code, out.fail_time, s, ref)


def _simulate_interpreted(vehicle: Vehicle, ref: Reference, s: SimSettings) -> SimResult:
    """Run the closed loop by calling the CasADi step function from a Python loop.

    The reference path for checking the generated code (about 25 us a step; ``auvdepth bench``).

    Parameters
    ----------
    vehicle : Vehicle
    ref : Reference
    s : SimSettings

    Returns
    -------
    SimResult
        Stops at the first step whose failure code is non-zero; the last row
        is then the failing state (see :class:`SimResult`).
    """
    inp = step_inputs(vehicle, ref, s)
    step = closed_loop_step(vehicle, s.controller, s.substeps)
    n = s.n_steps
    # Inputs fixed during the run are converted to DM once and the state stays a DM between steps:
    # converting numpy arrays on every call would cost ~4x the evaluation itself.
    fixed = [ca.DM(inp[k]) for k in ("ref", "gains", "unc", "dist", "p", "opts")]
    x, xc = ca.DM(inp["x0"]), ca.DM(inp["xc0"])
    ts, xs, ys = [], [], []
    fail, t_fail = 0, math.nan
    for k in range(n):
        t = k * s.dt
        x_next, xc_next, y = step.call([x, xc, ca.DM(t)] + fixed)
        code = float(y[FAIL_INDEX])
        if k % s.decimate == 0:
            ts.append(t), xs.append(x), ys.append(y)
        if code:                                            # the failing state, at t + dt (see SimResult)
            fail, t_fail = int(code), t + s.dt
            ts.append(t_fail), xs.append(x_next), ys.append(y)
            break
        x, xc = x_next, xc_next
    xs = np.array(ca.horzcat(*xs)).T if xs else np.zeros((0, 12))
    ys = np.array(ca.horzcat(*ys)).T if ys else np.zeros((0, N_Y))
    return SimResult(np.array(ts), xs, ys.reshape(-1, N_Y), fail, t_fail, s, ref)
