"""One closed-loop run: :func:`simulate`, the only place where the backend is chosen.

``generated``: the compiled C library (:mod:`auvdepth.codegen.library`), the
fast path of ``auvdepth sim``.  ``interpreted``: the same CasADi step
function called from a Python loop, the reference for checking the
generated code.  Both give the same rows (the tests assert 1e-10 relative;
in practice they agree to the bit).
"""

from __future__ import annotations

import contextlib
import math
import signal
import threading

import casadi as ca
import numpy as np

from ...codegen.library import capacity, compiled_step
from ...control.closed_loop import FAIL_INDEX, N_Y, OUTPUT_NAMES, closed_loop_step
from ...control.reference import Reference
from ...errors import InputError
from ...model.dynamics import IX
from ...model.parameters import Vehicle
from .env_simulate import simulate_environment
from .metrics import METRIC_COLUMNS, FullColumns
from .result import RunInterrupted, SimResult
from .settings import SimSettings, step_inputs

#: Simulation backends of :func:`simulate`.
BACKENDS = ("generated", "interpreted")


def simulate(vehicle: Vehicle, ref: Reference, settings: SimSettings, backend: str = "generated", *,
             keep_last: bool = False) -> SimResult:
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
    keep_last : bool
        A decimated run without an environment also keeps the row of its last step (as a decimated
        CSV does): how ``sim`` stores a long run at its CSV's stride (``result.last_kept``).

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
    RunInterrupted
        On SIGINT or SIGTERM (a KeyboardInterrupt): the run stops within a chunk of
        :data:`CHUNK_STEPS` steps; its ``result`` holds the rows so far (``interrupted=True``).
    BuildError
        If the generated library cannot be compiled.
    """
    if backend not in BACKENDS:
        raise InputError(f"unknown backend '{backend}'; choose one of {', '.join(BACKENDS)}")
    settings.check_storage()
    if settings.environment is not None:                   # sensors, control period, actuators, current
        with _stop_on_signal() as stopped:
            result = simulate_environment(vehicle, ref, settings, backend, stop=stopped)
            signum = stopped()
        if signum:
            raise RunInterrupted(result, signum)
        return result
    if backend == "generated":
        return _simulate_generated(vehicle, ref, settings, keep_last)
    return _simulate_interpreted(vehicle, ref, settings, keep_last)


#: Steps of one call of the C driver (divided by the sub-steps): about 30 ms of C, so that a signal
#: (Ctrl-C, SIGTERM) stops a run within a fraction of a second; the chunks give the rows of one call.
CHUNK_STEPS = 1 << 16


@contextlib.contextmanager
def _stop_on_signal():
    """Yield a callable giving the number of the SIGINT or SIGTERM that arrived (0: none); the run then
    stops between chunks.

    Outside the main thread (where handlers cannot be set) it never reports a signal.
    """
    hits = []
    if threading.current_thread() is not threading.main_thread():
        yield lambda: 0
        return
    old = {sig: signal.signal(sig, lambda signum, frame: hits.append(signum)) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield lambda: hits[0] if hits else 0
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


def _finish(ts, xs, ys, fail, t_fail, s, ref, full, stopped, keep_last=False) -> SimResult:
    t = ts[0] if len(ts) == 1 else np.concatenate(ts) if ts else np.zeros(0)
    x = xs[0] if len(xs) == 1 else np.concatenate(xs) if xs else np.zeros((0, 12))
    y = ys[0] if len(ys) == 1 else np.concatenate(ys) if ys else np.zeros((0, N_Y))
    result = SimResult(t=t, x=x, y=y, fail_code=fail, fail_time=t_fail, settings=s, reference=ref,
                       full=full.finish() if full is not None else None,
                       interrupted=bool(stopped), last_kept=keep_last and full is not None)
    if stopped:
        raise RunInterrupted(result, stopped)
    return result


def _simulate_generated(vehicle: Vehicle, ref: Reference, s: SimSettings, keep_last: bool = False) -> SimResult:
    """The run in generated C, in chunks of :data:`CHUNK_STEPS` (each chunk starts where the last ended).

    Undecimated, each chunk writes straight into its rows of the whole run's arrays; decimated, into
    one reused chunk buffer, from which the metric columns and every decimate-th row are taken.
    """
    inp = step_inputs(vehicle, ref, s)
    cs = compiled_step(vehicle, s.controller, s.substeps)
    chunk = max(1, CHUNK_STEPS // s.substeps)
    full = FullColumns(ref, s) if s.decimate > 1 else None
    sizes = [(), (cs.sizes["x"],), (cs.sizes["xc"],), (cs.sizes["y"],)]
    whole = [np.empty((capacity(s.n_steps, s.decimate), *c)) for c in sizes]
    scratch = [np.empty((capacity(chunk, 1), *c)) for c in sizes] if full is not None else None
    rows, fail, t_fail, k0 = 0, 0, math.nan, 0
    x0, xc0 = inp["x0"], inp["xc0"]
    with _stop_on_signal() as stopped:
        while k0 < s.n_steps and not fail and not stopped():
            n = min(chunk, s.n_steps - k0)
            buf = scratch if full is not None else [a[rows:] for a in whole]
            out = cs.run(dict(inp, x0=x0, xc0=xc0), n, 1 if full is not None else s.decimate, k0=k0, out=buf)
            if full is not None:                 # every step for the metrics, every decimate-th row kept
                t, x, y = out.t, out.x, out.y
                full.add(t, {n_: (x[:, IX[n_]] if n_ in IX else y[:, OUTPUT_NAMES.index(n_)])
                             for n_ in METRIC_COLUMNS})
                keep = np.nonzero((k0 + np.arange(len(t))) % s.decimate == 0)[0]
                last = out.fail_code or (keep_last and k0 + n == s.n_steps)
                if last and (not len(keep) or keep[-1] != len(t) - 1):
                    keep = np.append(keep, len(t) - 1)     # the failing state's row (and the last, if asked)
                for a, part in zip(whole, (t, x, out.xc, y), strict=True):
                    a[rows:rows + len(keep)] = part[keep]
                rows += len(keep)
            else:
                rows += len(out.t)
            fail, t_fail = out.fail_code, out.fail_time
            x0, xc0, k0 = out.x_final, out.xc_final, k0 + n
        return _finish([whole[0][:rows]], [whole[1][:rows]], [whole[3][:rows]], fail, t_fail, s, ref, full,
                       stopped(), keep_last)


def _simulate_interpreted(vehicle: Vehicle, ref: Reference, s: SimSettings, keep_last: bool = False) -> SimResult:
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
    ts, xs, ys, rows = [], [], [], []
    fail, t_fail = 0, math.nan
    with _stop_on_signal() as stopped:
        for k in range(n):
            if stopped():
                break
            t = k * s.dt
            x_next, xc_next, y = step.call([x, xc, ca.DM(t), *fixed])
            code = float(y[FAIL_INDEX])
            if s.decimate > 1:
                rows.append((t, x, y))
            if k % s.decimate == 0 or (keep_last and k == n - 1):
                ts.append(t), xs.append(x), ys.append(y)
            if code:                                        # the failing state, at t + dt (see SimResult)
                fail, t_fail = int(code), t + s.dt
                ts.append(t_fail), xs.append(x_next), ys.append(y)
                if s.decimate > 1:
                    rows.append((t_fail, x_next, y))
                break
            x, xc = x_next, xc_next
        interrupted = stopped()
    full = None
    if s.decimate > 1:
        full = FullColumns(ref, s)
        if rows:
            X, Y = (np.array(ca.horzcat(*[r[i] for r in rows])).T for i in (1, 2))
            full.add([r[0] for r in rows], {n_: (X[:, IX[n_]] if n_ in IX else Y[:, OUTPUT_NAMES.index(n_)])
                                            for n_ in METRIC_COLUMNS})
    xs = np.array(ca.horzcat(*xs)).T if xs else np.zeros((0, 12))
    ys = np.array(ca.horzcat(*ys)).T if ys else np.zeros((0, N_Y))
    return _finish([np.array(ts)], [xs], [ys.reshape(-1, N_Y)], fail, t_fail, s, ref, full, interrupted, keep_last)
