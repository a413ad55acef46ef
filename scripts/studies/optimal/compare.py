"""Every law against the bound: RMS ratios and where each one's squared error lies (issue 23).

The decomposition splits ``int e^2 dt`` over the metrics window into the parts of the reference that
behave differently: for the composite, the tail of the kink at t = 50 s (60-70 s), the smooth ramp
(70-95 s), the kink at t = 100 s (95-110 s; the optimum moves 5-6.5 s early) and the smooth cosine
(110-300 s). A law's excess over the bound in a smooth part is a loss of the law's design (the shifter
is not at its limit there); in a kink it is mostly the actuator's.
"""

from __future__ import annotations

import numpy as np

from ....control.registry import LAWS
from ...simulation.metrics import compute_metrics
from ...simulation.settings import SimSettings
from ...simulation.simulate import simulate
from .bound import ratio_to_bound

#: Parts of the scored window per reference name: part -> [start, end) s.
PARTS = {"composite": {"kink_50": (60.0, 70.0), "ramp": (70.0, 95.0), "kink_100": (95.0, 110.0),
                       "cosine": (110.0, float("inf"))}}
#: The parts of a reference not listed above: the whole window.
WHOLE = {"window": (60.0, float("inf"))}


def decompose(t: np.ndarray, e: np.ndarray, reference_name: str, from_s: float = 60.0) -> dict:
    """``int e^2 dt`` per part of the window (m^2 s) and each part's share of the total.

    Parameters
    ----------
    t, e : numpy.ndarray
        Uniform samples of the error.
    reference_name : str
        Selects the parts (:data:`PARTS`; any other reference: one part).
    from_s : float
        Start of the window, s.

    Returns
    -------
    dict
        ``{part: {"integral_m2s": ..., "share": ...}}``.
    """
    dt = float(np.median(np.diff(t)))
    parts = PARTS.get(reference_name, WHOLE)
    window = t >= from_s - 1e-9
    total = float(np.sum(e[window] ** 2) * dt)
    out = {}
    for name, (a, b) in parts.items():
        sel = window & (t >= a - 1e-9) & (t < b - 1e-9)
        part = float(np.sum(e[sel] ** 2) * dt)
        out[name] = {"integral_m2s": part, "share": part / total if total > 0 else None}
    return out


def law_rows(vehicle, ref, rate: float, t_final: float, bound_rms: float, bound_parts: dict,
             controllers=None) -> list[dict]:
    """Each law's RMS, ratio to the bound and decomposition at one shifter speed (default gains, nominal plant).

    ``controllers`` defaults to every law registered (:data:`auvdepth.control.registry.LAWS`) at call time.
    """
    rows = []
    for c in controllers or LAWS.names():
        run = simulate(vehicle, ref, SimSettings(controller=c, t_final=t_final, x_m_rate_max=rate))
        m = compute_metrics(run)
        parts = decompose(run.t, run.col("e"), ref.name)
        excess = {k: parts[k]["integral_m2s"] - bound_parts[k]["integral_m2s"] for k in parts}
        rows.append({"controller": c, "rate_m_s": rate, "failure": run.failure_message(),
                     "rms_error_m": m["rms_error_m"], "max_abs_error_m": m["max_abs_error_m"],
                     "ratio_to_bound": ratio_to_bound(m["rms_error_m"], bound_rms),
                     "parts": parts, "excess_over_bound_m2s": excess})
    return rows
