"""Gains of the rate law searched with the sensors and the estimator in the loop, for issue 20's chatter limits.

``python -m auvdepth.scripts.studies.robustness.estimator_gains --environment realistic --rate 0.05``
draws candidate gain sets of ``backstepping-ndo-rate`` (k1, k2, k3, the NDO gain L and theta_max)
log-uniformly around the defaults, runs each on the composite reference through the environment batch
on the same noise seeds 1..``--eval-seeds`` (estimator on), then draws a second, narrower round around
the best candidate that meets the chatter limits (shifter travel <= 0.4 m/min and at the speed limit
<= 5 % of the steps after 150 s, on every seed).  It prints the defaults, the best candidates within
the limits, and the lowest mean RMS found at any chatter: the sampled front between RMS and travel.

Unlike ``auvdepth design-gains`` (which keeps L at its default), it searches L: the NDO's
d_hat = F_hat + L q feeds the gyro's noise to the law through L, and lowering L is what brings the
travel under the limit.  The numbers of ``docs/guide/estimator.md`` ("Gains designed with the estimator
in the loop") come from it.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from ....control.gains import DEFAULT_GAINS, RATE_LAW
from ....model import load_vehicle
from ...simulation.environment import load_environment
from .estimator_study import seed_table

#: The searched gains; u_min stays at its default.
SEARCHED = ("k1", "k2", "k3", "L", "theta_max")
#: Upper limit of theta_max in the search, rad (the pitch limit of the law's command, 46 deg).
THETA_MAX_CAP = 0.8
#: The chatter limits of issue 20 at 0.05 m/s.
TRAVEL_MAX, AT_RATE_MAX = 0.4, 0.05
#: Half-width of the log-uniform draws of the two rounds.
WIDE, NARROW = 0.8, 0.4


def _evaluate(vehicle, environment, rate, gains: dict, seeds) -> dict:
    s = seed_table(vehicle, environment, rate, seeds, None, gains)["summary"]
    return {"gains": {k: round(v, 4) for k, v in gains.items()}, "failed": s["failed"],
            **{k: [s[k]["mean"], s[k]["worst"]] for k in s if k != "failed"}}


def within_limits(c: dict) -> bool:
    """No failure, and travel and at-rate within the chatter limits on every seed (their worst)."""
    return (c["failed"] == 0 and c["shifter_travel_m_per_min"][1] <= TRAVEL_MAX
            and c["at_rate_fraction_after_150s"][1] <= AT_RATE_MAX)


def _draw(rng, centre: dict, half_width: float) -> dict:
    g = {k: float(centre[k] * np.exp(rng.uniform(-half_width, half_width))) for k in SEARCHED}
    g["theta_max"] = min(g["theta_max"], THETA_MAX_CAP)
    return g


def search(vehicle, environment, rate: float, candidates: int, seed: int, eval_seeds: int) -> dict:
    """The two rounds of the search (see the module docstring); ``candidates`` per round."""
    rng, seeds = np.random.default_rng(seed), range(1, eval_seeds + 1)
    default = {k: DEFAULT_GAINS[RATE_LAW][k] for k in SEARCHED}
    evaluated = [_evaluate(vehicle, environment, rate, default, seeds)]
    evaluated += [_evaluate(vehicle, environment, rate, _draw(rng, default, WIDE), seeds) for _ in range(candidates)]
    feasible = [c for c in evaluated if within_limits(c)]
    centre = min(feasible, key=lambda c: c["rms_error_m"][0])["gains"] if feasible else default
    evaluated += [_evaluate(vehicle, environment, rate, _draw(rng, centre, NARROW), seeds) for _ in range(candidates)]
    ok = sorted((c for c in evaluated if within_limits(c)), key=lambda c: c["rms_error_m"][0])
    unfailed = [c for c in evaluated if c["failed"] == 0]
    return {"environment": environment.name, "rate_m_s": rate, "eval_seeds": eval_seeds, "seed": seed,
            "evaluated": len(evaluated), "default": evaluated[0], "within_limits": ok[:5],
            "n_within_limits": len(ok), "lowest_rms_any_chatter": min(unfailed, key=lambda c: c["rms_error_m"][0])}


def gains_argument(gains: dict) -> str:
    """``k1=..,k2=..`` for ``estimator_study --gains``."""
    return ",".join(f"{k}={v:g}" for k, v in gains.items())


def _row(label: str, c: dict) -> str:
    pair = lambda k, fmt, scale=1.0: f"{format(scale * c[k][0], fmt)} ({format(scale * c[k][1], fmt)})"
    return (f"| {label} | {gains_argument(c['gains'])} | {pair('rms_error_m', '.3f')} | "
            f"{pair('max_abs_error_m', '.2f')} | {pair('at_rate_fraction_after_150s', '.2g', 100.0)} % | "
            f"{pair('shifter_travel_m_per_min', '.2f')} |")


def markdown(res: dict) -> str:
    """The guide's table: the defaults, the best candidate within the limits, and the lowest RMS at any chatter."""
    rows = [_row("defaults", res["default"])]
    if res["within_limits"]:
        rows.append(_row("best within the chatter limits", res["within_limits"][0]))
    rows.append(_row("lowest RMS at any chatter", res["lowest_rms_any_chatter"]))
    return "\n".join(rows)


def main(argv=None) -> int:
    """Command line: the table (or ``--json``)."""
    p = argparse.ArgumentParser(prog="python -m auvdepth.scripts.studies.robustness.estimator_gains",
                                description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--environment", default="realistic")
    p.add_argument("--rate", type=float, default=0.05, help="shifter speed, m/s")
    p.add_argument("--candidates", type=int, default=150, help="candidates per round (default 150)")
    p.add_argument("--seed", type=int, default=1, help="seed of the draws")
    p.add_argument("--eval-seeds", type=int, default=5, help="noise seeds 1..N per candidate (default 5)")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    res = search(load_vehicle(), load_environment(args.environment), args.rate, args.candidates, args.seed,
                 args.eval_seeds)
    print(json.dumps(res, indent=1) if args.json else
          f"{res['evaluated']} candidates, {res['n_within_limits']} within the chatter limits "
          f"(travel <= {TRAVEL_MAX} m/min, at rate <= {AT_RATE_MAX:.0%}; worst of seeds 1-{args.eval_seeds})\n"
          + markdown(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
