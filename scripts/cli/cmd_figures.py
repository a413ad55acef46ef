"""``auvdepth figures``: the paper's Fig. 5-10 and the results table from one command."""

from __future__ import annotations

from ...model import load_vehicle
from ..studies.figures import reproduce
from .common import add_json, add_vehicle, emit_json


def add_parser(sub):
    """Register this subcommand on the argparse subparsers ``sub``."""
    p = sub.add_parser("figures", help="reproduce the paper's Fig. 5-10 (PNG) and write the results table",
                       description="Run every scenario of the paper's Fig. 5-10 (constant depth 20 m and 5 m, "
                       "composite, uncertain with model error, uncertain with a pitch torque) with the proposed "
                       "law (with and without NDO) and the baselines; write one PNG per paper figure and "
                       "results.md / results.json with the metrics of every run and the paper's claims.")
    p.add_argument("--out", default="figures", metavar="DIR", help="output folder, default ./figures")
    add_vehicle(p)
    p.add_argument("--quick", action="store_true", help="shorter final times (for tests; numbers differ)")
    p.add_argument("--ideal-actuator", action="store_true",
                   help="instantaneous counterweight (the paper's) instead of the vehicle file's shifter speed")
    p.add_argument("--no-robustness", action="store_true",
                   help="skip the robustness study under the realistic environment (robustness.json/.md/.png; "
                        "--quick skips it too)")
    p.add_argument("--interpreted", action="store_true",
                   help="use the CasADi-interpreted step (reference path) instead of generated C")
    add_json(p)
    p.set_defaults(run=run)


def run(args):
    """Run this subcommand with the parsed ``args``; return the exit code."""
    vehicle = load_vehicle(args.vehicle)
    rep = reproduce(vehicle, args.out, quick=args.quick, ideal_actuator=args.ideal_actuator,
                    backend="interpreted" if args.interpreted else "generated",
                    robustness=not (args.quick or args.no_robustness))
    if args.json:
        emit_json({"files": [str(f) for f in rep.files], **rep.results})
        return 0
    print(f"auvdepth figures: {len(rep.outcomes)} runs on {vehicle.name}; wrote")
    for f in rep.files:
        print(f"  {f}")
    print()
    print(rep.markdown[rep.markdown.index("## Metrics"):])
    return 0
