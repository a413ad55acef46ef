"""``auvdepth bench``: speed of the interpreted, generated-step, whole-run and batch paths, side by side."""

from ...control.gains import CONTROLLERS
from ...model import load_vehicle
from ..studies.bench import run_bench, targets_met
from .common import EXIT_CODES, add_json, add_vehicle, emit_json, stage

#: Keys of the JSON output every consumer may rely on.
KEYS = ("interpreted_step_us", "generated_step_us", "whole_run_step_us", "whole_run_speedup",
        "batch_runs", "batch_steps_per_s", "cpu")


def add_parser(sub):
    """Register this subcommand on the argparse subparsers ``sub``."""
    p = sub.add_parser("bench", help="time the interpreted and generated closed loop (steps, whole run, batch)",
                       description="Time the interpreted CasADi step, the generated C step, the whole run in C "
                       "and the batch, side by side in one process, and say for each target whether it is met "
                       f"(times are of this machine, now: compare the ratios). {EXIT_CODES} a target not met "
                       "is reported, not an error (exit 0).")
    add_vehicle(p)
    add_json(p)
    p.add_argument("--batch-runs", type=int, default=None, metavar="N",
                   help="runs of 300 s in the batch (default 1000, fewer if that would take over ~20 s)")
    p.add_argument("--threads", type=int, default=None, metavar="N", help="batch threads (default: all cores)")
    p.add_argument("--controller", choices=CONTROLLERS, default="backstepping-ndo",
                   help="controller to time (default backstepping-ndo)")
    p.set_defaults(run=run)


def run(args):
    """Run this subcommand with the parsed ``args``; return the exit code."""
    v = load_vehicle(args.vehicle)
    r = run_bench(v, controller=args.controller, batch_runs=args.batch_runs, n_threads=args.threads,
                  progress=lambda msg: stage("bench", msg))
    met = targets_met(r)
    verdict = "all targets met" if all(m["met"] for m in met.values()) else "not met: " + ", ".join(
        k for k, m in met.items() if not m["met"])
    if args.json:
        emit_json({**{k: r[k] for k in KEYS}, "scenario_ms": r["scenario_ms"], "batch_wall_s": r["batch_wall_s"],
                   "batch_threads": r["batch_threads"], "instructions": r["instructions"], "targets": met,
                   "verdict": verdict})
        return 0
    print(f"closed-loop speed: {r['controller']} on {v.name}, composite scenario (Fig. 7), dt 0.01 s")
    print(f"cpu: {r['cpu']}")
    print(f"{'path':44s} {'per step':>12s} {'speedup':>9s}   target")
    rows = [("interpreted CasADi step, Python loop", r["interpreted_step_us"], ""),
            ("generated C step, Python loop", r["generated_step_us"], ""),
            (f"whole run in C ({r['scenario_steps']} steps)", r["whole_run_step_us"],
             f"{_met(met, 'whole_run_speedup')}, {_met(met, 'whole_run_step_us')}")]
    for name, us, target in rows:
        print(f"{name:44s} {us:9.3f} us {r['interpreted_step_us'] / us:8.1f}x   {target}")
    print(f"{'300 s scenario compute time':44s} {r['scenario_ms']:9.2f} ms {'':9s}   {_met(met, 'scenario_ms')}")
    batch = f"batch: {r['batch_runs']} runs x 300 s, {r['batch_threads']} threads"
    b = met["batch_1000_runs_s_on_2_cores"]
    print(f"{batch:44s} {r['batch_wall_s']:9.2f} s  {r['batch_steps_per_s'] / 1e6:6.2f} M steps/s   "
          f"1000 runs on 2 cores {b['target']}: {b['measured']:.3g} s (scaled), {'met' if b['met'] else 'NOT MET'}")
    n = r["instructions"]
    print(f"step size: {n['step_runtime_plant']} instructions as built (plant parameters at run time), "
          f"{n['step_baked_plant']} with the plant's parameters baked in; controller alone {n['controller_only']}")
    if r["batch_failed"]:
        print(f"  ({r['batch_failed']} of the batch's runs stopped at a failure)")
    print(f"verdict: {verdict}")
    return 0


def _met(met, key):
    m = met[key]
    return f"{m['target']} {'met' if m['met'] else 'NOT MET'}"
