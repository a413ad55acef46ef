"""``auvdepth modes``: eigenvalues and eigenvectors of the 6-DOF model linearised at level trim."""

from ...control.heading import closed_loop_modes
from ...model import load_vehicle
from ...model.modes import linearise
from .common import add_json, add_vehicle, emit_json


def add_parser(sub):
    """Register this subcommand on the argparse subparsers ``sub``."""
    p = sub.add_parser("modes", help="modes of the 6-DOF model linearised by AD at level trim (counterweight held)")
    add_vehicle(p)
    add_json(p)
    p.add_argument("--speed", type=float, default=None, metavar="U", help="surge speed in m/s (default U0)")
    p.add_argument("--closed-loop", action="store_true",
                   help="with the heading autopilot on the rudder closed (its default gains; counterweight held)")
    p.set_defaults(run=run)


def _describe(mode) -> str:
    return ", ".join(f"{n} {a:.3g}" + (f"∠{ph:.0f}°" if abs(ph) > 0.5 else "") for n, (a, ph) in mode.components.items())


def _print_modes(modes) -> None:
    print(f"{'mode':<16} {'eigenvalue [1/s]':<22} {'period [s]':>10}  stability  eigenvector (magnitude∠phase)")
    for m in modes:
        lam = m.eigenvalue
        ev = f"{lam.real:+.4g}" + (f" ± {abs(lam.imag):.4g}j" if abs(lam.imag) > 1e-9 else "")
        period = f"{m.period_s:.3g}" if m.period_s else "-"
        print(f"{m.name:<16} {ev:<22} {period:>10}  {'UNSTABLE' if m.unstable else 'stable':<9}  {_describe(m)}")


def _closed_loop(v, args) -> int:
    lin, modes = closed_loop_modes(v, speed=args.speed)
    lateral = [m for m in modes if set(m.name.split("/")) & {"v", "r", "psi", "psi_int"}]
    if args.json:
        emit_json({"speed": lin.speed, "modes": [{"name": m.name, "re": m.eigenvalue.real, "im": m.eigenvalue.imag,
                                                  "unstable": m.unstable} for m in modes],
                   "sway_yaw_stable": not any(m.unstable for m in lateral)})
        return 0
    print(f"modes of {v.name} at level trim, u = {lin.speed:g} m/s, with the heading autopilot closed on the rudder "
          f"(counterweight held at {lin.x_m_trim * 1000:.4g} mm); A = df/dx + b k' by AD")
    _print_modes(modes)
    verdict = "stable" if not any(m.unstable for m in lateral) else "UNSTABLE"
    print(f"sway/yaw (v, r, psi, psi_int) with the autopilot: {verdict}; the pitch/heave mode is stabilised by the "
          f"depth law's shifter, not shown here (counterweight held)")
    return 0


def run(args):
    """Run this subcommand with the parsed ``args``; return the exit code."""
    v = load_vehicle(args.vehicle)
    if args.closed_loop:
        return _closed_loop(v, args)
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
