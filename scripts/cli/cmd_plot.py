"""``auvdepth plot``: re-plot one saved run, or overlay several, labelled from their recorded settings."""

from __future__ import annotations

import pathlib

from ...errors import InputError, printable
from ...files import output_folder
from ..simulation.saved_run import label, read_run
from ..studies.paper.plots import plot_depth_response, plot_state_response
from .common import EXIT_CODES


def add_parser(sub):
    """Register this subcommand on the argparse subparsers ``sub``."""
    p = sub.add_parser("plot", help="re-plot saved runs (CSV from `auvdepth sim`), one or several overlaid",
                       description="Re-plot one run saved by `auvdepth sim`, or overlay several, with the depth "
                       "and state figures of `sim`. Each line is labelled from the settings recorded in its "
                       f"CSV: the controller and the settings in which the runs differ. {EXIT_CODES} 2 also "
                       "for a file that is not a saved run.")
    p.add_argument("runs", nargs="+", metavar="RUN.csv", help="CSV files written by `auvdepth sim`")
    p.add_argument("--out", default=None, metavar="F.png",
                   help="depth figure to write (the state figure goes beside it as F_states.png); default: "
                   "beside the first run, RUN.png for one run, RUN_overlay.png for several")
    p.add_argument("--no-states", action="store_true", help="write only the depth figure")
    p.set_defaults(run=run)


def run(args):
    """Run this subcommand with the parsed ``args``; return the exit code."""
    loaded = [read_run(path) for path in args.runs]
    results = [r for r, _ in loaded]
    records = [rec for _, rec in loaded]
    labels = [label(rec, [o for o in records if o is not rec]) for rec in records]
    if len(set(labels)) < len(labels):              # identical settings: tell the lines apart by file
        labels = [f"{lab} ({pathlib.Path(p).stem})" for lab, p in zip(labels, args.runs, strict=True)]
    first = pathlib.Path(args.runs[0])
    if args.out is None:
        out = first.with_name(first.stem + ("" if len(results) == 1 else "_overlay") + ".png")
    else:
        out = pathlib.Path(args.out)
        if out.suffix.lower() != ".png":
            raise InputError(f"--out {out}: give a .png file name")
        output_folder(out.parent)
    names = sorted({rec["reference"]["name"] for rec in records})
    title = printable(f"{', '.join(names)}: " + ("; ".join(labels) if len(results) == 1 else f"{len(results)} saved runs"),
                      300)                              # names from files: no control characters in a figure
    depth = plot_depth_response(results, labels, out, title=title)
    print(f"  figure:      {depth}")
    if not args.no_states:
        states = plot_state_response(results, labels, out.with_name(out.stem + "_states.png"), title=title,
                                     travel=_travel(records))
        print(f"  figure:      {states}")
    return 0


def _travel(records):
    """The counterweight travel (drawn in the state figure) if every run recorded the same one."""
    travels = {tuple(rec["resolved"].get("x_m_travel_m") or ()) for rec in records}
    return travels.pop() if len(travels) == 1 and () not in travels else None
