"""Issue 21's safe-flight measurements as tables: the dive-and-return (no broach) and the shifter requirement
table in straight flight beside the circle.

Separate from :mod:`.straight_safe` (its command line), which imports the README generator: this module is what
the generator renders (``scripts/readme_numbers.py``, blocks ``straight-dive`` and ``straight-shifter`` of
docs/guide/straight-and-safe.md), so the two do not import each other.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ....control.gains import RATE_LAW
from ....control.reference import Reference, composite
from ....control.shaper import ROA_FRACTION, shape_reference, shaper_limits
from ....model.dynamics import IX
from ...simulation.batch import run_batch
from ...simulation.environment import load_environment
from ...simulation.settings import SimSettings
from .plants import MonteCarloSpec, draw_samples, draw_sensor_samples

#: The dive-and-return: 1 m start, 50 m target, back to the shallowest allowed depth z_min.
DIVE_DEPTH_M, DIVE_START_M, DIVE_RETURN_S, DIVE_T_FINAL_S, Z_MIN_M = 50.0, 1.0, 200.0, 450.0, 0.5
#: The dive-and-return's rate law and shaper (measured choices, docs/guide/straight-and-safe.md): with the
#: registered NDO gain L = 5 and the shaper's default acceleration share 0.1, a big dive drives some perturbed
#: plants under realistic sensors into a +-30 deg pitch limit cycle at 0.02 m/s (the last row of the guide's
#: table); L = 1 (a slower disturbance estimate) and half the acceleration keep them out of it.
DIVE_GAINS, DIVE_ROA_FRACTION = {"L": 1.0}, 0.05


def segment_rows(*segments) -> Reference:
    """A reference of (t_start, depth at t_start, rate) segments."""
    return Reference("custom", tuple((float(t), float(z - v * t), float(v), 0.0, 0.0, 0.0) for t, z, v in segments))


#: The shifter requirement table in straight flight: the shifter speeds and the seeds of the realistic rows.
TABLE_RATES, TABLE_SEEDS = (0.05, 0.02), 10
#: The error statistics start after the initial dive, as `sim`'s metrics do (metrics.compute_metrics), s.
TRANSIENT_S = 60.0


def shifter_table(vehicle, seeds: int = TABLE_SEEDS) -> list:
    """The composite at 0.05 and 0.02 m/s, perfect and realistic sensors, in the circle and straight.

    Each row: ``rate``, ``sensors``, then per flight (``circle``: rudder at zero, the paper's;
    ``straight``: heading 0 held) the RMS and max |e| (mean and worst over seeds 1..N under
    ``realistic``; the one run with perfect sensors), from t = 60 s as `sim` reports them, and the runs that
    failed.
    """
    rows = []
    for rate in TABLE_RATES:
        for sensors, env, n in (("perfect", None, 1), (f"realistic, seeds 1-{seeds}", load_environment("realistic"),
                                                      seeds)):
            row = {"rate_m_s": rate, "sensors": sensors}
            for flight, heading in (("circle", None), ("straight", 0.0)):
                runs = [SimSettings(controller=RATE_LAW, t_final=300.0, x_m_rate_max=rate, environment=env, seed=k,
                                    heading_deg=heading) for k in range(1, n + 1)]
                b = run_batch(vehicle, composite(), runs, series=False, stats_from=TRANSIENT_S)
                rms, peak = b.stat("e", "rms"), b.stat("e", "absmax")
                row[flight] = {"rms_mean_m": float(rms.mean()), "rms_worst_m": float(rms.max()),
                               "max_abs_mean_m": float(peak.mean()), "max_abs_worst_m": float(peak.max()),
                               "failed": int((b.fail_code != 0).sum())}
            rows.append(row)
    return rows


def shifter_table_markdown(rows: list) -> str:
    """The generated table of docs/guide/straight-and-safe.md (block ``straight-shifter``)."""
    def cell(c, n):
        text = (f"{c['rms_mean_m']:.4f} m, {c['max_abs_mean_m']:.3f} m" if n == 1 else
                f"{c['rms_mean_m']:.4f} ({c['rms_worst_m']:.4f}) m, {c['max_abs_mean_m']:.3f} ({c['max_abs_worst_m']:.3f}) m")
        return text + (f", {c['failed']} failed" if c["failed"] else "")
    lines = ["| shifter | sensors | circle (rudder at zero) | straight (heading 0) |", "|---|---|---|---|"]
    for r in rows:
        n = 1 if r["sensors"] == "perfect" else 2
        lines.append(f"| {r['rate_m_s']:g} m/s | {r['sensors']} | {cell(r['circle'], n)} | {cell(r['straight'], n)} |")
    return "\n".join(lines)


def dive_and_return(vehicle, n: int, rate: float = 0.02, shaped: bool = True, supervised: bool = True,
                    gains: dict | None = None, roa_fraction: float = DIVE_ROA_FRACTION) -> dict:
    """n runs under ``realistic`` with plant spreads, 1 m -> 50 m -> z_min, supervisor on: broaches, its actions.

    ``gains`` (default :data:`DIVE_GAINS`) override the rate law's; ``roa_fraction`` is the shaper's.
    """
    env = load_environment("realistic")
    ref = segment_rows((0, DIVE_DEPTH_M, 0), (DIVE_RETURN_S, Z_MIN_M, 0))
    lim = shaper_limits(vehicle, rate, roa_fraction=roa_fraction)
    if shaped:
        ref = shape_reference(ref, lim, DIVE_START_M)
    spec = MonteCarloSpec(n=n, seed=1)
    P, dist, X0 = draw_samples(vehicle, spec, runs=np.arange(n))
    X0[:, IX["z"]] = DIVE_START_M
    base = SimSettings(controller=RATE_LAW, t_final=DIVE_T_FINAL_S, x_m_rate_max=rate, environment=env, seed=1,
                       heading_deg=0.0, envelope=(Z_MIN_M, 100.0) if supervised else None,
                       gains=dict(DIVE_GAINS if gains is None else gains))
    runs = [dataclasses.replace(base, run_index=i) for i in range(n)]
    d = np.column_stack([np.zeros(n), dist[:, 1]])
    b = run_batch(vehicle, ref, runs, x0=X0, p=P, dist=d, series=False,
                  sensors=draw_sensor_samples(env, spec, np.arange(n)))
    acted = b.stat("supervisor", "absmax") > 0
    share = b.stat("supervisor", "rms") ** 2                    # the flag is 0 or +-1: rms^2 = time share
    return {"runs": n, "shaped": shaped, "supervised": supervised, "broached": int((b.fail_code == 4).sum()),
            "other_failures": int(((b.fail_code != 0) & (b.fail_code != 4)).sum()),
            "runs_where_supervisor_acted": int(acted.sum()),
            "supervisor_time_s_mean": float(share.mean() * DIVE_T_FINAL_S),
            "z_min_m": Z_MIN_M, "limits": dataclasses.asdict(lim), "gains": base.gains}


def dive_studies(vehicle, n: int) -> dict:
    """The dive-and-return of n runs: shaped or raw, with and without the supervisor, with the study's gains and
    shaper; then with the registered gains and the shaper's default share (the state before issue 21's fix)."""
    out = {f"{'shaped' if sh else 'raw'}, {'supervised' if sup else 'no supervisor'}":
           dive_and_return(vehicle, n, shaped=sh, supervised=sup) for sh in (True, False) for sup in (True, False)}
    out["registered gains, shaper share 0.1, supervised"] = dive_and_return(vehicle, n, gains={},
                                                                             roa_fraction=ROA_FRACTION)
    return out


def dive_table_markdown(studies: dict) -> str:
    """The generated table of docs/guide/straight-and-safe.md (block ``straight-dive``)."""
    lines = ["| reference | supervisor | rate law gains | shaper share | broached | other failures | runs where it "
             "acted | mean time acting |", "|---|---|---|---|---|---|---|---|"]
    for r in studies.values():
        gains = ", ".join(f"{k} = {v:g}" for k, v in r["gains"].items()) or "registered"
        acted = (f"{r['runs_where_supervisor_acted']} | {r['supervisor_time_s_mean']:.1f} s" if r["supervised"]
                 else "– | –")
        lines.append(f"| {'shaped' if r['shaped'] else 'raw'} | {'on' if r['supervised'] else 'off'} | {gains} | "
                     f"{r['limits']['roa_fraction'] if r['shaped'] else '–'} | **{r['broached']}** of {r['runs']} | {r['other_failures']} | "
                     f"{acted} |")
    return "\n".join(lines)
