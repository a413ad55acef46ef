"""``auvdepth design-gains``: gains of backstepping-ndo-rate for a vehicle and a shifter speed, by optimisation."""

import sys

from ...errors import InputError
from ...model import load_vehicle
from ..simulation.environment import load_environment
from ..studies.design.gain_design import DesignSettings, design_gains, gains_argument, slowest_rate, workload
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
    p.add_argument("--min-step", type=float, default=None, metavar="METRES",
                   help="require gains whose certified region of attraction (check-gains) holds a reference step "
                   "of at least METRES at every rate; the cheapest candidates are certified in cost order; exit 1 "
                   "when none of them does")
    p.add_argument("--seed", type=int, default=d.seed, help="seed of the search and of the Monte Carlo subset")
    p.add_argument("--environment", metavar="NAME|FILE", default=None,
                   help="design on the vehicle as it is: sensors, timing, actuators and the estimator in the loop "
                        "(a preset or TOML file); the composite runs on the seeds of --env-seeds for every candidate")
    p.add_argument("--env-seeds", default="1,2,3", metavar="S1,S2,..",
                   help="noise seeds of the composite runs with --environment (default %(default)s)")
    p.add_argument("--min-rate", action="store_true",
                   help="also report the slowest shifter speed at which the designed gains hold (every seed RMS "
                        "<= 0.10 m, max |e| <= 0.90 m, at the speed limit <= 30 %% of the time after 150 s)")
    add_vehicle(p)
    add_json(p)
    p.set_defaults(run=run)


def _line(name, m):
    keys = [k for k in ("rms_error_m", "max_abs_error_m", "settling_time_s", "overshoot_m", "max_abs_pitch_deg",
                        "rate_limited_fraction", "at_rate_fraction_after_150s", "shifter_travel_m_per_min",
                        "mean_rms_error_m", "max_rms_error_m", "failed") if k in m]
    return f"  {name:<11}" + ", ".join(f"{k} {_value(m[k])}" for k in keys)


def _value(v) -> str:
    """A metric for people: a number, or "n/a" where the run gives none (e.g. a settling time never reached)."""
    return "n/a" if v is None else f"{v:.4g}" if isinstance(v, float) else str(v)


def _seeds(text: str) -> tuple:
    try:
        seeds = tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise InputError(f"--env-seeds '{text}' must be comma-separated integers, e.g. 1,2,3") from None
    if not seeds or min(seeds) < 0:
        raise InputError(f"--env-seeds '{text}' must name at least one non-negative seed, e.g. 1,2,3")
    return seeds


def _rates(text: str) -> tuple:
    try:
        return tuple(float(r) for r in text.split(",") if r.strip())
    except ValueError:
        raise InputError(f"--rate '{text}' must be shifter speeds in m/s, e.g. 0.05 or 0.02,0.05") from None


def _duration(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 90 else f"{seconds / 60:.0f} min" if seconds < 5400 else f"{seconds / 3600:.1f} h"


def workload_line(ds: DesignSettings) -> str:
    """The one line printed on stderr before a design starts: how much it runs and about how long it takes."""
    w = workload(ds)
    certs = (f"; --min-step then certifies up to {w['certificates']} candidates, tens of seconds each"
             if w["certificates"] else "")
    return (f"design-gains: {w['candidates']} candidates x {len(ds.rates)} shifter speed(s) = {w['runs']} closed-loop "
            f"runs ({w['simulated_s']:.3g} simulated s), about {_duration(w['estimate_s'])} of CPU on an idle machine "
            f"(longer on a busy one; a first compile adds about a minute){certs}")


def run(args):
    """Run this subcommand with the parsed ``args``; return the exit code."""
    vehicle = load_vehicle(args.vehicle)
    env = load_environment(args.environment) if args.environment else None
    ds = DesignSettings(rates=_rates(args.rate), generations=args.generations, population=args.population,
                        n_montecarlo=args.montecarlo, seed=args.seed, environment=env, env_seeds=_seeds(args.env_seeds),
                        min_step=args.min_step)
    ds.validate()                                          # a bad setting is one line, before the notice below
    print(workload_line(ds), file=sys.stderr)
    show = None if args.json else (lambda g, c: print(f"generation {g}: best cost {c:.5g}", file=sys.stderr))
    res = design_gains(vehicle, ds, progress=show)
    if args.min_rate:
        res["min_rate"] = slowest_rate(vehicle, res["best"]["gains"], ds)
    code = 0 if res.get("min_step_met", True) else 1
    if args.json:
        res["gains_argument"] = gains_argument(res["best"]["gains"])
        emit_json(res)
        return code
    best, proto = res["best"], res["prototype"]
    if "min_step_met" in res:
        steps = ", ".join(f"{v:.3g} m at {k} m/s" for k, v in res["certified_step_m"].items())
        print(("certified step " if code == 0 else f"NO candidate of the {len(res['verified'])} cheapest certifies "
               f"{args.min_step:g} m; the best certified ") + steps, file=sys.stderr)
    print(f"--gains {gains_argument(best['gains'])}")
    print(f"cost {best['cost']:.5g} (prototype {proto['cost']:.5g}), shifter {', '.join(map(str, res['rates']))} m/s, "
          f"{res['evaluated']} candidates, vehicle {vehicle.name}")
    if not res["searched"]:
        print("no search (--generations 0): the prototype's gains, evaluated; give --generations 1 or more to design")
    for label, r in (("designed", best), ("prototype", proto)) if res["searched"] else (("prototype", proto),):
        print(f"{label}: {gains_argument(r['gains'])}")
        for rate, m in r["by_rate"].items():
            print(f" at {rate} m/s: cost {m['cost']:.5g}")
            for scen in ("composite", "dive", "montecarlo"):
                print(_line(scen, m[scen]))
    if args.min_rate:
        mr = res["min_rate"]
        steps = ", ".join(f"{r['rate_m_s']:g} {'holds' if r['holds'] else 'fails'}" for r in mr["ladder"])
        slowest = f"{mr['min_rate_m_s']:g} m/s" if mr["min_rate_m_s"] is not None else "none of the speeds tried"
        print(f"slowest shifter speed that holds: {slowest} ({steps})")
    return code
