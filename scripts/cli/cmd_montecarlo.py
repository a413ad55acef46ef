"""``auvdepth montecarlo``: robustness of a controller to plant perturbations (generated batch)."""

import json
import sys

from ...control import reference
from ...control.gains import uncertainty_scales
from ...files import atomic_write_text, output_folder, staged_outputs
from ...model import load_vehicle
from ..simulation.environment import load_environment
from ..simulation.settings import SimSettings
from ..studies.chunks import format_rows
from ..studies.cluster import Progress, open_cluster
from ..studies.montecarlo import MonteCarloSpec, run_montecarlo
from ..studies.plots import plot_montecarlo
from .common import add_cluster, add_json, add_vehicle, emit_json, parse_assignments


def add_parser(sub):
    """Register this subcommand on the argparse subparsers ``sub``."""
    d = MonteCarloSpec()
    p = sub.add_parser("montecarlo", help="Monte Carlo robustness study over perturbed plants")
    p.add_argument("-n", type=int, default=d.n, help=f"number of runs (default {d.n})")
    p.add_argument("--seed", type=int, default=d.seed, help="random seed (same seed, same runs)")
    p.add_argument("--scenario", default="composite", help="constant | composite | uncertain | FILE.toml")
    p.add_argument("--controller", default="backstepping-ndo")
    p.add_argument("--gains", action="append", metavar="NAME=VALUE[,...]")
    p.add_argument("--t-final", type=float, default=None, help="final time, s (default per scenario)")
    p.add_argument("--rate", type=float, default=None, metavar="R",
                   help="counterweight shifter speed, m/s (default the vehicle file's x_m_rate_max)")
    p.add_argument("--uncertainty", type=float, default=0.0, metavar="F",
                   help="controller's model error on top: f_q x (1+F), g_q x (1-F)")
    p.add_argument("--distribution", default=d.distribution, choices=("uniform", "normal"))
    for name, help_ in (("hydro_spread", "relative spread of drag, added-mass and lift coefficients"),
                        ("inertia_spread", "relative spread of the inertias"),
                        ("mass_spread", "relative spread of the masses (piston re-trimmed for B = W)"),
                        ("cg_spread_m", "spread of the hull CG position, m"),
                        ("buoyancy_spread_n", "residual buoyancy error, N"),
                        ("x0_depth_max_m", "initial depth drawn in [0, this], m"),
                        ("x0_pitch_deg", "initial pitch drawn in +-this, deg"),
                        ("x0_speed_max_ms", "initial surge speed drawn in [0, this], m/s"),
                        ("bias_scale", "with --environment: sensor biases drawn in +-this x the file's"),
                        ("noise_spread", "with --environment: relative spread of the sensor noise levels"),
                        ("current_spread_m_s", "with --environment: spread of each mean current component, m/s")):
        p.add_argument("--" + name.replace("_", "-"), type=float, default=getattr(d, name),
                       help=f"{help_} (default {getattr(d, name):g})")
    add_vehicle(p)
    p.add_argument("--environment", metavar="NAME|FILE", default=None,
                   help="sensors, control period, actuators and current (preset realistic or calm, or a TOML file)")
    p.add_argument("--out", default="out", metavar="DIR", help="output folder (JSON summary and PNG)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--no-simd", action="store_true",
                   help="scalar batch (default: runs in SIMD lanes when the CPU has AVX2)")
    add_cluster(p)
    add_json(p)
    p.set_defaults(run=run)


def run(args):
    """Run this subcommand with the parsed ``args``; return the exit code."""
    vehicle = load_vehicle(args.vehicle)
    ref, t_default = reference.resolve(args.scenario)
    fq, gq = uncertainty_scales(args.uncertainty)
    settings = SimSettings(controller=args.controller,
                           t_final=args.t_final if args.t_final is not None else t_default,
                           gains=parse_assignments(args.gains), fq_scale=fq, gq_scale=gq, x_m_rate_max=args.rate,
                           environment=load_environment(args.environment) if args.environment else None)
    spec = MonteCarloSpec(n=args.n, seed=args.seed, distribution=args.distribution,
                          **{k: getattr(args, k) for k in ("hydro_spread", "inertia_spread", "mass_spread",
                                                           "cg_spread_m", "buoyancy_spread_n", "x0_depth_max_m",
                                                           "x0_pitch_deg", "x0_speed_max_ms", "bias_scale",
                                                           "noise_spread", "current_spread_m_s")})
    spec.validate()
    out = output_folder(args.out)
    show = not args.no_progress and not args.json
    with open_cluster(args.cluster) as executor:
        bar = Progress(spec.n) if show else None
        try:
            res = run_montecarlo(vehicle, ref, settings, spec, progress=bar.update if bar else None,
                                 simd=False if args.no_simd else None, executor=executor)
        finally:
            if bar:
                bar.close()
    s = res["summary"]
    env_tag = f"_{settings.environment.name}" if settings.environment else ""
    stem = f"montecarlo_{ref.name}_{settings.controller}{env_tag}_seed{spec.seed}"
    with staged_outputs(out) as stage:          # the summary, the runs and the plot together, or none
        atomic_write_text(stage / f"{stem}.json", json.dumps(s, indent=2))
        atomic_write_text(stage / f"{stem}_runs.csv", format_rows(res["columns"], res["rows"]))
        plot_montecarlo(res, stage / f"{stem}.png")
    s["summary_json"], s["figure_png"] = str(out / f"{stem}.json"), str(out / f"{stem}.png")
    s["runs_csv"] = str(out / f"{stem}_runs.csv")
    if args.json:
        emit_json(s)
        return 0
    print(f"{s['runs']} runs of {s['scenario']} with {s['controller']} (seed {spec.seed}): "
          f"{s['completed']} completed, {s['failed']} failed {s['failures_by_reason'] or ''}")
    for key, label in (("rms_error_m", "RMS depth error after transient [m]"),
                       ("max_abs_error_m", "max |depth error| after transient [m]"),
                       ("max_abs_pitch_deg", "max |pitch| [deg]"), ("max_abs_roll_deg", "max |roll| [deg]")):
        q = s[key]
        if q:
            print(f"  {label:40s} p5 {q['p5']:.4g}  p50 {q['p50']:.4g}  p95 {q['p95']:.4g}  max {q['max']:.4g}")
    for f in s["failures"][:5]:
        print(f"  run {f['run']} failed at t = {f['time_s']:.2f} s: {f['reason']}", file=sys.stderr)
    print(f"  summary: {s['summary_json']}\n  runs:    {s['runs_csv']}\n  figure:  {s['figure_png']}")
    return 0
