"""Honest tuning of the baseline controllers on the constant-depth case.

The paper compares against Tran et al. (2019), whose law it does not print,
so the baselines here are reconstructions: ``los-smc`` of that law
(:mod:`auvdepth.control.los_smc`), and this project's ``los-pid`` and ``pid``
(:mod:`auvdepth.control.laws`).
To compare fairly they are tuned by a grid search on the case they are
designed for, the constant-depth dive of Fig. 5 (20 m from rest, 100 s),
with one cost fixed before looking at the results:

    J = integral of |e| dt over the run  +  100 s x overshoot (m)

(a metre of overshoot weighs as much as 100 m s of integrated error).  The
grid runs through the generated batch function; ``auvdepth tune`` prints the
ranking, and the chosen gains are the defaults in ``DEFAULT_GAINS``.
"""

from __future__ import annotations

import itertools

import numpy as np

from ....control.gains import DEFAULT_GAINS
from ....control.reference import CONSTANT_DEPTH_M, constant
from ...simulation import metrics
from ...simulation.batch import run_batch
from ...simulation.settings import SimSettings

#: Grids per baseline (gain name -> candidate values).
GRIDS = {
    "los-smc": {"lambda": (0.25, 0.5, 1.0, 2.0), "K": (0.25, 0.5, 1.0, 2.0), "Phi": (0.1, 0.3, 1.0),
                "lookahead": (1.0, 2.0, 3.0, 4.0), "theta_max": (1.0, 1.1, 1.2)},
    "los-pid": {"Kp": (0.12, 0.24, 0.48), "Ki": (0.04, 0.08, 0.16), "Kd": (0.1, 0.2, 0.4),
                "lookahead": (2.0, 3.0, 4.0, 6.0), "theta_max": (1.0, 1.1, 1.2)},
    "pid": {"Kz": (0.3, 0.5, 0.8), "Kzi": (0.0, 0.001), "Kzd": (0.0, 0.5, 1.0), "Kp": (0.12, 0.24, 0.48),
            "Ki": (0.02, 0.04, 0.08), "Kd": (0.05, 0.1, 0.2), "theta_max": (1.0, 1.1, 1.2)},
}
# los-smc: the boundary layer Phi stops at 1 rad/s, a layer of the size of the pitch rates in a dive; wider
# ones make the law a linear pitch loop by construction (Phi = 3 costs the same within 0.01 %).  Even at the
# optimum (Phi = 1) |s| stays below 0.6 rad/s in the dive: the cost surface is flat (Phi = 0.1, K = 2 is
# within 0.2 %), because the dive is limited by the counterweight's pitch authority, not by the gains.
OVERSHOOT_WEIGHT_S = 100.0
TUNING_DEPTH_M = CONSTANT_DEPTH_M
TUNING_T_FINAL_S = 100.0


def tune_baseline(vehicle, controller: str, grid: dict | None = None, top: int = 5) -> dict:
    """Grid-search the gains of a baseline on the constant-depth case.

    Parameters
    ----------
    vehicle : Vehicle
    controller : str
        A key of :data:`GRIDS`: ``los-smc``, ``los-pid`` or ``pid``.
    grid : dict, optional
        Gain name -> candidate values (default :data:`GRIDS`); names not in
        the grid keep their default.
    top : int
        How many of the best candidates to return.

    Returns
    -------
    dict
        ``best`` (gains), ``ranking`` (list of {gains, cost, iae, overshoot_m,
        settling_time_s, failed}), ``n_candidates``, ``cost`` (the formula).

    Notes
    -----
    Runs that fail (envelope exit) get an infinite cost and are counted.
    """
    grid = GRIDS[controller] if grid is None else grid
    names = list(grid)
    candidates = [dict(zip(names, vals)) for vals in itertools.product(*(grid[n] for n in names))]
    base = SimSettings(controller=controller, t_final=TUNING_T_FINAL_S, decimate=10)
    ref = constant(TUNING_DEPTH_M)
    batch = run_batch(vehicle, ref, base, gains=candidates)
    rows = []
    for i, cand in enumerate(candidates):
        r = batch.result(i)
        failed = bool(batch.fail_code[i])
        if failed:
            rows.append({"gains": cand, "cost": float("inf"), "iae": None, "overshoot_m": None,
                         "settling_time_s": None, "failed": True})
            continue
        m = metrics.compute_metrics(r)
        dt = r.t[1] - r.t[0]
        iae = float(np.sum(np.abs(r.col("e"))) * dt)
        rows.append({"gains": cand, "cost": iae + OVERSHOOT_WEIGHT_S * m["overshoot_m"], "iae": iae,
                     "overshoot_m": m["overshoot_m"], "settling_time_s": m["settling_time_s"], "failed": False})
    rows.sort(key=lambda row: row["cost"])
    best = dict(DEFAULT_GAINS[controller], **rows[0]["gains"])
    return {"controller": controller, "best": best, "ranking": rows[:top], "n_candidates": len(candidates),
            "n_failed": sum(r["failed"] for r in rows),
            "cost": f"integral |e| dt + {OVERSHOOT_WEIGHT_S:g} s x overshoot, constant {TUNING_DEPTH_M:g} m, "
                    f"{TUNING_T_FINAL_S:g} s"}
