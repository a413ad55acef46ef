"""The ``nmpc`` law's solve time per control period, against the 20 Hz period (issue 23).

The law has a fixed amount of work per call (:mod:`auvdepth.control.nmpc`: fixed Gauss-Newton passes
and active-set steps, no solver loop), so its worst case is its time on any input plus the machine's
jitter.  :func:`measure_nmpc_solve` times each generated closed-loop step of the composite scenario at
the shifter speed given, called one by one from Python (the step is the law, the shifter model, the NDO
update and one RK4 step of the plant, whose cost is a few percent of the law's), and reports the worst
and the median as shares of the control period.  The machine is shared: the worst includes whatever
else ran at that moment; no test fails on it.

Keys: ``nmpc_solve_worst_ms``, ``nmpc_solve_median_ms``, ``nmpc_solve_p999_ms`` (the 99.9th
percentile: the worst without the rare preemption of a loaded machine), and the same over
:data:`CONTROL_PERIOD_S` as ``nmpc_solve_worst_period_ratio``, ``nmpc_solve_median_period_ratio`` and
``nmpc_solve_p999_period_ratio``; ``nmpc_solve_cpu_worst_ms`` and ``nmpc_solve_cpu_worst_period_ratio``:
the worst of the same steps timed again on this thread's CPU clock (no preemption counted); ``nmpc_steps_timed``,
``nmpc_shifter_speed_m_s``, ``nmpc_control_period_s``.
"""

from __future__ import annotations

import time

import numpy as np

from ....codegen.library import compiled_step
from ....control.closed_loop import FAIL_INDEX
from ....control.laws import NMPC_LAW
from ....control.reference import PRESET_T_FINAL, composite
from ....model.parameters import Vehicle
from ...simulation.settings import SimSettings, step_inputs

__all__ = ["CONTROL_PERIOD_S", "measure_nmpc_solve"]

#: The control period the solve time is reported against: 20 Hz (the ``realistic`` environment's).
CONTROL_PERIOD_S = 0.05


def step_times(cs, inp, n_steps: int, dt: float, clock=time.perf_counter) -> np.ndarray:
    """Time (s) of each of ``n_steps`` generated steps of a run, called one by one, on ``clock``.

    ``time.perf_counter`` (wall) counts a preemption by another process; ``time.thread_time`` (this
    thread's CPU) does not: the solve's own cost.
    """
    x, xc = inp["x0"].copy(), inp["xc0"].copy()
    times = []
    for k in range(n_steps):
        start = clock()
        x, xc, y = cs.step(x, xc, k * dt, inp)
        times.append(clock() - start)
        if y[FAIL_INDEX]:
            break
    return np.array(times)


def measure_nmpc_solve(vehicle: Vehicle, *, rate: float = 0.05, t_final: float | None = None) -> dict:
    """Worst and median time of the ``nmpc`` step over the composite run, as shares of the control period.

    Parameters
    ----------
    vehicle : Vehicle
    rate : float
        Shifter speed, m/s.
    t_final : float, optional
        Length of the timed run, s (default the composite's 300 s: every kink and the dive from the
        surface).

    Returns
    -------
    dict
        The keys of the module docstring.
    """
    t_final = PRESET_T_FINAL["composite"] if t_final is None else t_final
    settings = SimSettings(controller=NMPC_LAW, t_final=t_final, x_m_rate_max=rate)
    inp = step_inputs(vehicle, composite(), settings)
    cs = compiled_step(vehicle, NMPC_LAW, settings.substeps)
    step_times(cs, inp, 10, settings.dt)                                   # warm up
    times = step_times(cs, inp, settings.n_steps, settings.dt)
    cpu_worst = float(step_times(cs, inp, settings.n_steps, settings.dt, time.thread_time).max())
    worst, median, p999 = float(times.max()), float(np.median(times)), float(np.quantile(times, 0.999))
    return {"nmpc_solve_worst_ms": worst * 1e3, "nmpc_solve_median_ms": median * 1e3,
            "nmpc_solve_p999_ms": p999 * 1e3, "nmpc_solve_p999_period_ratio": p999 / CONTROL_PERIOD_S,
            "nmpc_solve_cpu_worst_ms": cpu_worst * 1e3, "nmpc_solve_cpu_worst_period_ratio": cpu_worst / CONTROL_PERIOD_S,
            "nmpc_solve_worst_period_ratio": worst / CONTROL_PERIOD_S,
            "nmpc_solve_median_period_ratio": median / CONTROL_PERIOD_S, "nmpc_steps_timed": int(times.size),
            "nmpc_shifter_speed_m_s": rate, "nmpc_control_period_s": CONTROL_PERIOD_S}
