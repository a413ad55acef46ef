"""``auvdepth tune``: grid-search the baseline controllers' gains on the constant-depth case."""

from ...model import load_vehicle
from ..studies.design.tuning import GRIDS, tune_baseline
from .common import add_json, add_vehicle, emit_json, stage


def add_parser(sub):
    """Register this subcommand on the argparse subparsers ``sub``."""
    p = sub.add_parser("tune", help=f"tune the baseline controllers ({', '.join(GRIDS)}) on the constant-depth case")
    p.add_argument("--controller", action="append", choices=tuple(GRIDS),
                   help="baseline to tune (default all)")
    add_vehicle(p)
    add_json(p)
    p.set_defaults(run=run)


def run(args):
    """Run this subcommand with the parsed ``args``; return the exit code."""
    vehicle = load_vehicle(args.vehicle)
    out = []
    for c in args.controller or list(GRIDS):
        if not args.json:
            stage("tune", f"grid search of {c} on the constant-depth case (a batch of runs)")
        out.append(tune_baseline(vehicle, c))
    if args.json:
        emit_json(out)
        return 0
    for res in out:
        print(f"{res['controller']}: {res['n_candidates']} candidates ({res['n_failed']} failed); cost = {res['cost']}")
        for i, row in enumerate(res["ranking"]):
            g = ", ".join(f"{k}={v:g}" for k, v in row["gains"].items())
            st = row["settling_time_s"]
            print(f"  {i + 1}. cost {row['cost']:.4g}  (IAE {row['iae']:.4g} m s, overshoot {row['overshoot_m']:.3g} m, "
                  f"settling {'n/a' if st is None else f'{st:.1f} s'})  {g}")
        print(f"  best: {res['best']}")
    return 0
