"""Which perturbed plants a slow shifter cannot hold, and why (issue 20's Monte Carlo at 0.02 m/s).

``python -m auvdepth.scripts.studies.robustness.slow_shifter_plants RUNS.csv`` reads the per-run table of an
``auvdepth montecarlo ... --environment NAME --rate R`` study, draws its plants again from the study's
seed, and for each plant over the requirement (RMS > ``--rms-max``, or failed):

- its pitch/heave growth rate: the real part of the unstable theta/w eigenvalue of the plant
  linearised at level trim by AD (:func:`auvdepth.model.modes.linearise`), against the same for the
  plants that are held;
- the slowest shifter speed of :data:`SPEED_LADDER` at which its composite run (the study's
  environment with its nominal sensors, the plant's own noise streams) meets the requirement.

It prints the fraction of plants affected, the growth rates of both groups and the speeds needed.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib

import numpy as np

from ....control.reference import Reference
from ....errors import AuvdepthError
from ....model import load_vehicle
from ....model.modes import linearise
from ....model.schema import PARAM_NAMES
from ...simulation.batch import run_batch
from ...simulation.saved_run import settings_from_record
from .chunks import parse_rows
from .montecarlo_records import CSV_PREFIX, CSV_RECORD_KEY
from .plants import MonteCarloSpec, draw_samples

#: Shifter speeds tried for each plant over the requirement, m/s.
SPEED_LADDER = (0.02, 0.025, 0.03, 0.04, 0.05, 0.07, 0.1)


def growth_rate(vehicle, params: dict) -> float:
    """Largest real part among the theta/w (pitch/heave) modes of the plant ``params``, 1/s (nan: no trim)."""
    try:
        lin = linearise(vehicle.replace(**params))
    except AuvdepthError:
        return float("nan")
    rates = [m.eigenvalue.real for m in lin.modes if "theta" in m.name or "w" in m.name.split("/")]
    return float(max(rates)) if rates else float("nan")


def _table(path):
    lines = pathlib.Path(path).read_text().splitlines()
    record = json.loads(next(ln for ln in lines if ln.startswith(CSV_PREFIX + CSV_RECORD_KEY + ":")).split(":", 1)[1])
    columns, rows = parse_rows("\n".join(ln for ln in lines if not ln.startswith("#")))
    return record, columns, rows


def analyse(path, rms_max: float = 0.15) -> dict:
    """The analysis of one Monte Carlo table (see the module docstring)."""
    record, columns, rows = _table(path)
    vehicle = load_vehicle(record["vehicle"]["path"])
    col = {c: np.array([r[columns.index(c)] for r in rows]) for c in ("run", "rms_error_m", "fail_code")}
    bad = (col["fail_code"] != 0) | ~(col["rms_error_m"].astype(float) <= rms_max)
    spec = MonteCarloSpec(**record["spec"])
    runs = [int(r) for r in col["run"]]
    P, dist, X0 = draw_samples(vehicle, spec, runs=runs)
    perturbed = [c[2:] for c in columns if c.startswith("p_")]
    params = [{n: float(P[i, PARAM_NAMES.index(n)]) for n in perturbed} for i in range(len(runs))]
    growth = np.array([growth_rate(vehicle, p) for p in params])
    base = settings_from_record(record["settings"])
    idx = np.nonzero(bad)[0]
    needed = {}
    for rate in SPEED_LADDER:
        todo = [i for i in idx if i not in needed]
        if not todo:
            break
        s = [dataclasses.replace(base, x_m_rate_max=rate, run_index=runs[i]) for i in todo]
        b = run_batch(vehicle, base_reference(record), s, series=False, stats_from=60.0, p=P[todo], x0=X0[todo],
                      dist=np.column_stack([np.full(len(todo), base.pitch_torque), base.buoyancy_offset + dist[todo, 1]]))
        ok = (b.fail_code == 0) & (b.stat("e", "rms") <= rms_max)
        for i, good in zip(todo, ok, strict=True):
            if good:
                needed[i] = rate
    min_speed = np.array([needed.get(i, np.nan) for i in idx])
    return {"runs": len(runs), "affected": int(bad.sum()), "fraction_affected": float(bad.mean()),
            "rms_max_m": rms_max, "rate_m_s": base.x_m_rate_max,
            "growth_affected_1_s": _stats(growth[bad]), "growth_held_1_s": _stats(growth[~bad]),
            "min_speed_m_s": {f"{r:g}": int(np.sum(min_speed == r)) for r in SPEED_LADDER}
            | {"none of the ladder": int(np.sum(np.isnan(min_speed)))},
            "per_plant": [{"run": runs[i], "growth_1_s": float(growth[i]), "min_speed_m_s": needed.get(i)}
                          for i in idx]}


def base_reference(record) -> Reference:
    """The study's reference from its record."""
    return Reference(record["reference"]["name"], tuple(tuple(r) for r in record["reference"]["rows"]))


def _stats(a) -> dict:
    a = a[np.isfinite(a)]
    if not a.size:
        return {}
    q = np.percentile(a, [5, 50, 95])
    return {"n": int(a.size), "p5": float(q[0]), "p50": float(q[1]), "p95": float(q[2]), "max": float(a.max())}


def main(argv=None) -> int:
    """Command line: print the analysis as JSON (without the per-plant list unless ``--per-plant``)."""
    p = argparse.ArgumentParser(prog="python -m auvdepth.scripts.studies.robustness.slow_shifter_plants", description=__doc__)
    p.add_argument("runs_csv", help="the *_runs.csv of an auvdepth montecarlo study")
    p.add_argument("--rms-max", type=float, default=0.15, help="requirement on the RMS error, m (default 0.15)")
    p.add_argument("--per-plant", action="store_true")
    args = p.parse_args(argv)
    res = analyse(args.runs_csv, args.rms_max)
    if not args.per_plant:
        res.pop("per_plant")
    print(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
