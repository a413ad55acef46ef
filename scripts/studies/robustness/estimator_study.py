"""The seed table of issue 20: one environment, one shifter speed, seeds 1-N, with and without the estimator.

``python -m auvdepth.scripts.studies.robustness.estimator_study --environment realistic --rate 0.05 --seeds 20``
runs the composite reference (the rate law with its defaults, nominal plant) once per noise seed through
the environment batch and prints, per estimator, the mean and worst RMS and max |e| (t >= 60 s), the
at-rate fraction after 150 s, the shifter travel and reversals, and the seeds over the requirements of
issue 20.  The numbers of ``docs/guide/estimator.md`` come from it.
"""

from __future__ import annotations

import argparse
import dataclasses
import json

import numpy as np

from ....control import reference
from ....control.estimators import ESTIMATORS
from ....control.gains import RATE_LAW
from ....model import load_vehicle
from ...simulation.batch import run_batch
from ...simulation.environment import load_environment
from ...simulation.metrics import CHATTER_NAMES, chatter_from_stats
from ...simulation.settings import SimSettings

#: Start of the RMS / max |e| window, s (as every metrics block).
TRANSIENT_S = 60.0


def seed_table(vehicle, environment, rate: float, seeds, estimator: str | None = None, gains=None) -> dict:
    """Per-seed metrics of the composite runs and their summary.

    Returns
    -------
    dict
        ``estimator``, ``per_seed`` (lists per metric) and ``summary`` (mean / worst of each).
    """
    ref, t_final = reference.resolve("composite")
    base = SimSettings(controller=RATE_LAW, t_final=t_final, environment=environment, x_m_rate_max=rate,
                       estimator=estimator, gains=dict(gains or {}))
    runs = [dataclasses.replace(base, seed=int(s)) for s in seeds]
    b = run_batch(vehicle, ref, runs, series=False, stats_from=TRANSIENT_S)
    ok = b.fail_code == 0
    per = {"seed": [int(s) for s in seeds], "failed": (~ok).astype(int).tolist(),
           "rms_error_m": b.stat("e", "rms").tolist(), "max_abs_error_m": b.stat("e", "absmax").tolist(),
           **{k: v.tolist() for k, v in chatter_from_stats(b, base.dt, TRANSIENT_S).items()}}
    summary = {"failed": int((~ok).sum())}
    for k in ("rms_error_m", "max_abs_error_m", *CHATTER_NAMES):
        a = np.array(per[k], dtype=float)
        summary[k] = {"mean": float(np.mean(a)), "worst": float(np.max(a))}
    return {"estimator": base.estimator_used, "environment": environment.name, "rate_m_s": rate,
            "per_seed": per, "summary": summary}


#: Edited copies of the environment that show what limits the estimator (``--variant``).
VARIANTS = ("as-is", "noise-off", "no-depth-bias")


def environment_variant(environment, variant: str):
    """``environment`` as it is, with every noise level 0 (biases kept), or without the depth sensor's bias."""
    if variant == "noise-off":
        return (environment.replace("depth_sensor", noise_m=0.0)
                .replace("imu", attitude_noise_deg=0.0, rate_noise_deg_s=0.0).replace("dvl", noise_m_s=0.0))
    if variant == "no-depth-bias":
        return environment.replace("depth_sensor", bias_m=0.0)
    return environment


def _line(t: dict) -> str:
    s = t["summary"]
    f = lambda k, d=3: f"{s[k]['mean']:.{d}f} ({s[k]['worst']:.{d}f})"       # noqa: E731
    return (f"{t['environment']} {t['rate_m_s']:g} m/s, estimator {t['estimator']}: RMS {f('rms_error_m')} m, "
            f"max|e| {f('max_abs_error_m', 2)} m, at-rate {f('at_rate_fraction_after_150s')}, "
            f"travel {f('shifter_travel_m_per_min', 2)} m/min, reversals {f('shifter_reversals_per_min', 0)}/min, "
            f"failed {s['failed']}  [mean (worst seed)]")


def markdown_row(t: dict) -> str:
    """The row of ``docs/guide/estimator.md``'s table for one seed table (the test compares them)."""
    s = t["summary"]
    pair = lambda k, fmt, scale=1.0: f"{format(scale * s[k]['mean'], fmt)} ({format(scale * s[k]['worst'], fmt)})"  # noqa: E731
    return (f"| {t['environment']}, {t['rate_m_s']:g} m/s, {t['estimator']} | {pair('rms_error_m', '.3f')} | "
            f"{pair('max_abs_error_m', '.2f')} | {pair('at_rate_fraction_after_150s', '.2g', 100.0)} % | "
            f"{pair('shifter_travel_m_per_min', '.2f')} | {pair('shifter_reversals_per_min', '.0f')} |")


def main(argv=None) -> int:
    """Command line: print one line per estimator (or ``--json``)."""
    p = argparse.ArgumentParser(prog="python -m auvdepth.scripts.studies.robustness.estimator_study", description=__doc__)
    p.add_argument("--environment", default="realistic")
    p.add_argument("--rate", type=float, default=0.05, help="shifter speed, m/s")
    p.add_argument("--seeds", type=int, default=20, help="seeds 1..N")
    p.add_argument("--estimator", action="append", choices=ESTIMATORS.names(),
                   help="estimator(s) to compare (repeat; default: the environment's default and none)")
    p.add_argument("--gains", default="", help="gain overrides k1=..,k2=..")
    p.add_argument("--variant", choices=VARIANTS, default="as-is",
                   help="the environment as it is, with all noise off (biases kept), or without the depth bias")
    p.add_argument("--json", action="store_true")
    p.add_argument("--markdown", action="store_true", help="the rows of the guide's table")
    args = p.parse_args(argv)
    vehicle, env = load_vehicle(), environment_variant(load_environment(args.environment), args.variant)
    gains = {k: float(v) for k, v in (kv.split("=") for kv in args.gains.split(",") if kv)}
    tables = [seed_table(vehicle, env, args.rate, range(1, args.seeds + 1), e, gains)
              for e in (args.estimator or [None, "none"])]
    fmt = markdown_row if args.markdown else _line
    print(json.dumps(tables) if args.json else "\n".join(fmt(t) for t in tables))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
