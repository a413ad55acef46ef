"""``auvdepth sweep SPEC.toml``: a grid of cells x Monte Carlo plants per cell, chunk by chunk, resumable."""

import pathlib
import sys

from ...model import load_vehicle
from ..studies.robustness.chunks import make_chunks
from ..studies.robustness.cluster import Progress, open_cluster
from ..studies.robustness.sweep import estimate_cost, run_sweep
from ..studies.robustness.sweep_spec import load_sweep
from .common import add_cluster, add_json, add_vehicle, emit_json


def add_parser(sub):
    """Register this subcommand on the argparse subparsers ``sub``."""
    p = sub.add_parser("sweep", help="grid and sampled axes x perturbed plants per cell, on this machine or on Dask")
    p.add_argument("spec", metavar="SPEC.toml", help="sweep file (see scripts/studies/robustness/sweeps/*.toml)")
    add_cluster(p)
    p.add_argument("--out", default=None, metavar="DIR", help="output folder (default out/sweep_<name>)")
    p.add_argument("--resume", action="store_true", help="continue the sweep in --out, skipping the chunks on disk")
    p.add_argument("--dry-run", action="store_true", help="print the number of runs and the estimated cost; run nothing")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    add_vehicle(p)
    add_json(p)
    p.set_defaults(run=run)


def run(args):
    """Run this subcommand with the parsed ``args``; return the exit code."""
    spec = load_sweep(args.spec)
    vehicle = load_vehicle(args.vehicle)
    out = pathlib.Path(args.out or f"out/sweep_{spec.name}")
    if args.dry_run:
        est = estimate_cost(vehicle, spec)
        if args.json:
            emit_json(est)
            return 0
        steps = ", ".join(f"{c} {us:.3f} us" for c, us in est["step_us"].items())
        print(f"{spec.name}: {est['cells']} cells x {est['plants_per_cell']} plants = {est['runs']} runs "
              f"in {est['chunks']} chunks, at most {est['steps']:.3g} steps")
        print(f"  measured whole-run step: {steps}")
        print(f"  cost: {est['cpu_s']:.0f} CPU-s, about {est['wall_s_here']:.0f} s here on {est['cores_here']} cores "
              f"({est['cpu_s'] / 3600:.2f} CPU-h; failing runs stop early, so less)")
        return 0
    show = not args.no_progress and not args.json
    chunks = make_chunks(spec.n_cells, spec.plants_per_cell, spec.chunk_runs)
    done = sum(c.size for c in chunks if (out / "chunks" / f"chunk-{c.index:06d}.csv").exists()) if args.resume else 0
    with open_cluster(args.cluster) as executor:
        bar = Progress(spec.n_runs, done) if show else None
        if show:
            print(f"{spec.name}: {spec.n_runs} runs ({spec.n_cells} cells x {spec.plants_per_cell} plants), "
                  f"{executor.describe()}", file=sys.stderr)
        try:
            s = run_sweep(vehicle, spec, out, executor, resume=args.resume, progress=bar.update if bar else None)
        except KeyboardInterrupt:
            on_disk = len(list((out / "chunks").glob("chunk-*.csv")))
            print(f"auvdepth sweep: interrupted; {on_disk} of {len(chunks)} chunks are in {out}; continue with "
                  f"auvdepth sweep {args.spec} --out {out} --resume", file=sys.stderr)
            return 130
        finally:
            if bar:
                bar.close()
    if args.json:
        emit_json({k: v for k, v in s.items() if k != "cell_summary"} | {"cell_summary": s["cell_summary"]})
        return 0
    rate = f", {s['steps_per_s'] / 1e6:.2f} M steps/s" if s["steps_per_s"] else ""
    print(f"{s['name']}: {s['runs']} runs in {s['cells']} cells, {s['failed']} failed; {s['chunks_run']} chunks run, "
          f"{s['chunks_skipped']} on disk already; {s['wall_s']:.1f} s{rate} ({s['cluster']})")
    print(f"  runs:    {s['runs_csv']}\n  cells:   {s['cells_csv']}")
    for f in s["figures"]:
        print(f"  figure:  {f}")
    print(f"  summary: {out / 'summary.json'}")
    return 0
