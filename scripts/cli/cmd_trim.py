"""``auvdepth trim``: level-flight trim, the y_G of Remark 2, and the piston for B = W."""

import dataclasses
import math

from ...model import load_vehicle
from ...model.trim import level_trim
from .common import add_json, add_vehicle, emit_json


def add_parser(sub):
    """Register this subcommand on the argparse subparsers ``sub``."""
    p = sub.add_parser("trim", help="level-flight trim at a speed (propeller, counterweight, pitch, roll, y_G, piston)")
    add_vehicle(p)
    add_json(p)
    p.add_argument("--speed", type=float, default=None, metavar="U", help="surge speed in m/s (default U0)")
    p.set_defaults(run=run)


def run(args):
    """Run this subcommand with the parsed ``args``; return the exit code."""
    v = load_vehicle(args.vehicle)
    t = level_trim(v, args.speed)
    if args.json:
        emit_json(dataclasses.asdict(t))
        return 0
    print(f"level trim of {v.name} at u = {t.speed:g} m/s")
    print(f"  propeller speed n      {t.n:.6g} rev/s ({t.n * 60:.1f} rpm)")
    print(f"  counterweight x_m      {t.x_m * 1000:.4g} mm")
    print(f"  pitch theta            {math.degrees(t.theta):.4g} deg")
    print(f"  heave w                {t.w:.4g} m/s")
    print(f"  roll phi               {math.degrees(t.phi):.4g} deg (with the file's y_G)")
    print(f"  y_G cancelling K_prop  {t.y_G_cancel * 1000:.5g} mm (l_hy = {t.l_hy_cancel * 1000:.5g} mm, Remark 2)")
    print(f"  piston x_p for B = W   {t.x_p_neutral * 1000:.5g} mm")
    print(f"  residual               {t.residual:.3g}")
    return 0
