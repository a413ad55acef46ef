"""``auvdepth regen``: build the generated closed-loop libraries and say what was built and why."""

from ...codegen.regen import regen
from ...model import load_vehicle
from .common import add_json, add_vehicle, controller_choices, emit_json


def add_parser(sub):
    """Register this subcommand on the argparse subparsers ``sub``."""
    p = sub.add_parser("regen", help="generate and compile the closed-loop C libraries (only what changed)")
    add_vehicle(p)
    add_json(p)
    p.add_argument("--controller", nargs="+", choices=controller_choices(), default=None, metavar="C",
                   help=f"controllers to build (default all: {', '.join(controller_choices())})")
    p.add_argument("--substeps", type=int, default=1, metavar="N", help="RK4 sub-steps per control period (default 1)")
    p.add_argument("--force", action="store_true", help="recompile even if the cached library is valid")
    p.set_defaults(run=run)


def run(args):
    """Run this subcommand with the parsed ``args``; return the exit code."""
    v = load_vehicle(args.vehicle)
    entries = regen(v, args.controller, substeps=args.substeps, force=args.force)
    if args.json:
        emit_json({"vehicle": v.name, "file": str(v.source), "substeps": args.substeps,
                   "libraries": [{"controller": e.controller, "function": e.function,
                                  "rebuilt": e.result.rebuilt, "reason": e.why,
                                  "folder": str(e.result.folder), "library": str(e.result.path),
                                  "key": e.result.key, "seconds": round(e.seconds, 3)} for e in entries]})
        return 0
    print(f"closed-loop libraries for {v.name} ({v.source}), substeps {args.substeps}")
    width = max(len(e.controller) for e in entries)
    for e in entries:
        what = "built " if e.result.rebuilt else "cached"
        print(f"  {e.controller:{width}s}  {what}  {e.function}: {e.why} ({e.seconds:.2f} s)")
        print(f"  {'':{width}s}  -> {e.result.folder}")
    return 0
