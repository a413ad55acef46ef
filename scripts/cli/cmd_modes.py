"""``auvdepth modes``: eigenvalues and eigenvectors of the 6-DOF model linearised at level trim."""

from ...model import load_vehicle
from ...model.modes import linearise
from .common import add_json, add_vehicle, emit_json


def add_parser(sub):
    """Register this subcommand on the argparse subparsers ``sub``."""
    p = sub.add_parser("modes", help="modes of the 6-DOF model linearised by AD at level trim (counterweight held)")
    add_vehicle(p)
    add_json(p)
    p.add_argument("--speed", type=float, default=None, metavar="U", help="surge speed in m/s (default U0)")
    p.set_defaults(run=run)


def _describe(mode) -> str:
    return ", ".join(f"{n} {a:.3g}" + (f"∠{ph:.0f}°" if abs(ph) > 0.5 else "") for n, (a, ph) in mode.components.items())


def run(args):
    """Run this subcommand with the parsed ``args``; return the exit code."""
    v = load_vehicle(args.vehicle)
    lin = linearise(v, args.speed)
    if args.json:
        emit_json(lin.as_dict())
        return 0
    print(f"modes of {v.name} at level trim, u = {lin.speed:g} m/s (counterweight held at "
          f"{lin.x_m_trim * 1000:.4g} mm, n = {lin.n_trim:.4g} rev/s); A = df/dx by AD")
    print("x, y, z, psi do not feed back at trim: their four zero eigenvalues are not listed")
    print(f"{'mode':<10} {'eigenvalue [1/s]':<22} {'period [s]':>10}  stability  eigenvector (magnitude∠phase)")
    for m in lin.modes:
        lam = m.eigenvalue
        ev = f"{lam.real:+.4g}" + (f" ± {abs(lam.imag):.4g}j" if abs(lam.imag) > 1e-9 else "")
        period = f"{m.period_s:.3g}" if m.period_s else "-"
        print(f"{m.name:<10} {ev:<22} {period:>10}  {'UNSTABLE' if m.unstable else 'stable':<9}  {_describe(m)}")
    n_unstable = sum(2 if abs(m.eigenvalue.imag) > 1e-9 else 1 for m in lin.modes if m.unstable)
    print(f"{n_unstable} unstable eigenvalue(s) with the counterweight held: only the shifter stabilises them")
    return 0
