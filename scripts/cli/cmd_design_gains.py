"""``auvdepth design-gains``: gains of backstepping-ndo-rate for a vehicle and a shifter speed, by optimisation."""

import sys

from ...errors import InputError
from ...model import load_vehicle
from ..studies.design.gain_design import DesignSettings, design_gains, gains_argument
from .common import add_json, add_vehicle, emit_json


def add_parser(sub):
    """Register this subcommand on the argparse subparsers ``sub``."""
    d = DesignSettings()
    p = sub.add_parser("design-gains", help="choose the gains of backstepping-ndo-rate for a shifter speed "
                       "(optimisation over composite, 20 m dive and a Monte Carlo subset, in generated C)")
    p.add_argument("--rate", required=True, metavar="R[,R2,...]",
                   help="shifter speed, m/s; several (comma-separated): one gain set for all, mean cost")
    p.add_argument("--generations", type=int, default=d.generations, help=f"search generations (default {d.generations})")
    p.add_argument("--population", type=int, default=d.population, help=f"candidates per generation (default {d.population})")
    p.add_argument("--montecarlo", type=int, default=d.n_montecarlo, metavar="N",
                   help=f"perturbed plants in the Monte Carlo subset (default {d.n_montecarlo})")
    p.add_argument("--seed", type=int, default=d.seed, help="seed of the search and of the Monte Carlo subset")
    add_vehicle(p)
    add_json(p)
    p.set_defaults(run=run)


def _line(name, m):
    keys = [k for k in ("rms_error_m", "max_abs_error_m", "settling_time_s", "overshoot_m", "max_abs_pitch_deg",
                        "rate_limited_fraction", "mean_rms_error_m", "max_rms_error_m", "failed") if k in m]
    return f"  {name:<11}" + ", ".join(f"{k} {m[k]:.4g}" if isinstance(m[k], float) else f"{k} {m[k]}" for k in keys)


def _rates(text: str) -> tuple:
    try:
        return tuple(float(r) for r in text.split(",") if r.strip())
    except ValueError:
        raise InputError(f"--rate '{text}' must be shifter speeds in m/s, e.g. 0.05 or 0.02,0.05") from None


def run(args):
    """Run this subcommand with the parsed ``args``; return the exit code."""
    vehicle = load_vehicle(args.vehicle)
    ds = DesignSettings(rates=_rates(args.rate), generations=args.generations, population=args.population,
                        n_montecarlo=args.montecarlo, seed=args.seed)
    show = None if args.json else (lambda g, c: print(f"generation {g}: best cost {c:.5g}", file=sys.stderr))
    res = design_gains(vehicle, ds, progress=show)
    if args.json:
        res["gains_argument"] = gains_argument(res["best"]["gains"])
        emit_json(res)
        return 0
    best, proto = res["best"], res["prototype"]
    print(f"--gains {gains_argument(best['gains'])}")
    print(f"cost {best['cost']:.5g} (prototype {proto['cost']:.5g}), shifter {', '.join(map(str, res['rates']))} m/s, "
          f"{res['evaluated']} candidates, vehicle {vehicle.name}")
    for label, r in (("designed", best), ("prototype", proto)):
        print(f"{label}: {gains_argument(r['gains'])}")
        for rate, m in r["by_rate"].items():
            print(f" at {rate} m/s: cost {m['cost']:.5g}")
            for scen in ("composite", "dive", "montecarlo"):
                print(_line(scen, m[scen]))
    return 0
