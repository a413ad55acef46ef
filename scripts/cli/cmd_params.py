"""``auvdepth params``: print the resolved vehicle parameters, derived ones included."""

from ...model import PARAM_NAMES, load_vehicle
from ...model.schema import TABLE_OF
from ...model.trim import pitch_range
from .common import add_json, add_vehicle, emit_json


def add_parser(sub):
    """Register this subcommand on the argparse subparsers ``sub``."""
    p = sub.add_parser("params", help="print the vehicle's resolved parameters (flat canonical names, SI)")
    add_vehicle(p)
    add_json(p)
    p.add_argument("--path", action="store_true", help="print the vehicle file's path only")
    p.set_defaults(run=run)


def run(args):
    """Run this subcommand with the parsed ``args``; return the exit code."""
    v = load_vehicle(args.vehicle)
    if args.path:
        print(v.source)
        return 0
    derived = v.derived(0.0)
    authority = pitch_range(v)
    if args.json:
        emit_json({"vehicle": v.name, "file": str(v.source), "params": v.params,
                   "derived_at_x_m_0": derived, "steady_pitch_range_at_U0_deg": authority})
        return 0
    print(f"# {v.name}\n# file: {v.source}")
    for n in PARAM_NAMES:
        print(f"{TABLE_OF[n] + '.' + n:28s} {v[n]: .6g}" + ("   (solved for B = W)" if n == "x_p" and v.x_p_neutral
                                                          else ""))
    print("# derived (counterweight at x_m = 0)")
    for k, val in derived.items():
        print(f"{k:28s} {val: .6g}")
    print(f"# steady pitch at U0 = {v['U0']:g} m/s: {authority['theta_at_x_m_max_deg']:.1f} deg at x_m_max, "
          f"{authority['theta_at_x_m_min_deg']:.1f} deg at x_m_min")
    return 0
