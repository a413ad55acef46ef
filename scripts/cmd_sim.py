"""``auvdepth sim``: closed-loop (or open-loop demo) simulation from the command line."""

from __future__ import annotations

import math
import sys

import numpy as np

from ..errors import InputError
from ..files import output_folder
from ..model import STATE_NAMES, load_vehicle
from .common import add_json, add_vehicle, emit_json, parse_assignments


def add_parser(sub):
    """Register this subcommand on the argparse subparsers ``sub``."""
    from ..control.simulate import SimSettings
    d = SimSettings()
    p = sub.add_parser("sim", help="simulate a depth scenario in closed loop (the main job)",
                       description="Closed-loop 6-DOF simulation of a depth scenario. SCENARIO is a preset "
                       "(constant: 20 m; composite: Fig. 7; uncertain: Fig. 9) or a reference TOML file.")
    p.add_argument("scenario", nargs="?", default=None, metavar="SCENARIO",
                   help="constant | composite | uncertain | FILE.toml")
    p.add_argument("--controller", default=d.controller,
                   help="backstepping-ndo (default) | backstepping (no NDO) | los-smc (LOS + SMC, a "
                        "reconstruction of Tran et al. 2019) | los-pid | pid")
    p.add_argument("--gains", action="append", metavar="NAME=VALUE[,...]",
                   help="gain overrides, e.g. k1=3,k2=7.5,k3=0.15,L=5,U0=1.28")
    p.add_argument("--uncertainty", type=float, default=None, metavar="F",
                   help="model error: controller's f_q x (1+F), g_q x (1-F) (e.g. 0.35)")
    p.add_argument("--fq-scale", type=float, default=None, help="controller's f_q factor")
    p.add_argument("--gq-scale", type=float, default=None, help="controller's g_q factor")
    p.add_argument("--pitch-torque", type=float, default=0.0, metavar="NM",
                   help="constant unmodelled pitch moment on the plant, N m")
    p.add_argument("--buoyancy-offset", type=float, default=0.0, metavar="N", help="plant B - W, N")
    add_vehicle(p)
    p.add_argument("--t-final", type=float, default=None, help="final time, s (default per scenario)")
    p.add_argument("--dt", type=float, default=d.dt, help=f"control period and RK4 step, s (default {d.dt:g})")
    p.add_argument("--substeps", type=int, default=d.substeps, help="RK4 sub-steps per control period")
    p.add_argument("--decimate", type=int, default=d.decimate, metavar="K",
                   help="keep every K-th sample of the time series")
    p.add_argument("--x0", default=None, metavar="V1,...,V12",
                   help=f"initial state ({','.join(STATE_NAMES)}), default all zero")
    p.add_argument("--x-m0", type=float, default=d.x_m0,
                   help="initial counterweight position, m (default: centred, or the nearest travel end)")
    p.add_argument("--ideal-actuator", action="store_true", help="instantaneous counterweight (paper)")
    p.add_argument("--rate", type=float, default=None, help="counterweight speed limit, m/s (default: vehicle file)")
    p.add_argument("--depth-max", type=float, default=d.depth_max, help=f"stop if deeper than this, m ({d.depth_max:g})")
    p.add_argument("--pitch-limit", type=float, default=d.pitch_limit_deg,
                   help=f"stop if |pitch| exceeds this, deg ({d.pitch_limit_deg:g})")
    p.add_argument("--out", default="out", metavar="DIR", help="output folder (CSV and PNG), default ./out")
    p.add_argument("--no-plot", action="store_true", help="do not write the PNG figure")
    p.add_argument("--interpreted", action="store_true",
                   help="use the CasADi-interpreted step (reference path) instead of generated C")
    p.add_argument("--force", action="store_true", help="run even if the gains violate eq. 34")
    p.add_argument("--open-loop", action="store_true",
                   help="open-loop demo: propeller at n0, counterweight stepped to --step-x-m at t = 10 s, 60 s")
    p.add_argument("--step-x-m", type=float, default=0.1, help="open-loop counterweight step, m")
    add_json(p)
    p.set_defaults(run=run)


def _settings(args, t_final):
    from ..control.simulate import SimSettings, uncertainty_scales
    fq, gq = (1.0, 1.0) if args.uncertainty is None else uncertainty_scales(args.uncertainty)
    fq = args.fq_scale if args.fq_scale is not None else fq
    gq = args.gq_scale if args.gq_scale is not None else gq
    x0 = None
    if args.x0:
        try:
            x0 = tuple(float(v) for v in args.x0.split(","))
        except ValueError:
            raise InputError(f"--x0 '{args.x0}' must be 12 comma-separated numbers") from None
        if len(x0) != 12 or not all(math.isfinite(v) for v in x0):
            raise InputError(f"--x0 needs 12 finite numbers ({','.join(STATE_NAMES)}), got {len(x0)}")
    return SimSettings(controller=args.controller, dt=args.dt, t_final=t_final, substeps=args.substeps,
                       gains=parse_assignments(args.gains), fq_scale=fq, gq_scale=gq,
                       pitch_torque=args.pitch_torque, buoyancy_offset=args.buoyancy_offset,
                       ideal_actuator=args.ideal_actuator, x_m_rate_max=args.rate, x0=x0, x_m0=args.x_m0,
                       pitch_limit_deg=args.pitch_limit, depth_max=args.depth_max,
                       decimate=args.decimate)


def run(args):
    """Run this subcommand with the parsed ``args``; return the exit code."""
    vehicle = load_vehicle(args.vehicle)
    if args.open_loop:
        return _open_loop(args, vehicle)
    if args.scenario is None:
        raise InputError("give a SCENARIO (constant, composite, uncertain or FILE.toml), or --open-loop")
    from ..control import metrics, reference
    from ..control.simulate import simulate_interpreted, validate_settings
    ref, t_default = reference.resolve(args.scenario)
    s = _settings(args, args.t_final if args.t_final is not None else t_default)
    validate_settings(s)
    reference.check_below_surface(ref, s.t_final, depth_max=s.depth_max)
    _warn_gains(s, vehicle, args.force)
    out = output_folder(args.out)
    if args.interpreted:
        result = simulate_interpreted(vehicle, ref, s)
    else:
        from ..codegen.runner import simulate
        result = simulate(vehicle, ref, s)
    stem = f"{ref.name}_{s.controller}"
    csv = out / f"{stem}.csv"
    result.write_csv(csv)
    png = None
    if not args.no_plot:
        from ..control.plots import plot_depth_response, plot_state_response
        title = f"{ref.name}: {s.controller} ({vehicle.name})"
        png = plot_depth_response([result], [s.controller], out / f"{stem}.png", title=title)
        plot_state_response([result], [s.controller], out / f"{stem}_states.png", title=title,
                            travel=(vehicle["x_m_min"], vehicle["x_m_max"]))
    m = metrics.compute_metrics(result)
    msg = result.failure_message()
    if args.json:
        emit_json({"scenario": ref.name, "controller": s.controller, "vehicle": vehicle.name, "dt_s": s.dt,
                   "t_final_s": s.t_final,
                   "metrics": {k: m[k] for k in metrics.SIM_JSON_METRICS},
                   "extra_metrics": {k: v for k, v in m.items() if k not in metrics.SIM_JSON_METRICS},
                   "failure": msg, "timeseries_csv": str(csv), "figure_png": str(png) if png else None})
    else:
        print(f"{ref.name} with {s.controller} on {vehicle.name}: {s.t_final:g} s at dt = {s.dt:g} s")
        for k, v in m.items():
            print(f"  {k:22s} {'n/a' if v is None else f'{v:.4g}'}")
        print(f"  time series: {csv}" + (f"\n  figure:      {png}" if png else ""))
    if m["guard_time_s"]:
        print(f"auvdepth sim: warning: the |g_q| guard of eq. 26 acted for {m['guard_time_s']:.3g} s "
              f"(pitch near 90 deg); the command was kept finite", file=sys.stderr)
    if m["pitch_over_70deg_s"]:
        print(f"auvdepth sim: warning: |pitch| exceeded 70 deg (the paper's Assumption 3) for "
              f"{m['pitch_over_70deg_s']:.3g} s", file=sys.stderr)
    if msg:
        print(f"auvdepth sim: {msg}", file=sys.stderr)
        return 1
    return 0


def _warn_gains(s, vehicle, force):
    """Refuse (or, with --force, warn) when the gains violate eq. 34 under the default bounds."""
    from ..control.lyapunov import violated_conditions
    failed = violated_conditions(s.controller, s.gains, vehicle)
    if failed:
        names = "; ".join(f"{c['name']} (margin {c['margin']:.3g})" for c in failed)
        if not force:
            raise InputError(f"the gains violate eq. 34: {names}; change the gains or pass --force to run anyway")
        print(f"auvdepth sim: warning: the gains violate eq. 34: {names}", file=sys.stderr)


def _open_loop(args, vehicle):
    from ..control.plots import plot_open_loop
    from ..model.openloop import simulate_open_loop, write_open_loop_csv
    out = output_folder(args.out)
    t_final = args.t_final if args.t_final is not None else 60.0
    n0, step = vehicle["n0"], args.step_x_m
    if not (vehicle["x_m_min"] <= step <= vehicle["x_m_max"]):
        raise InputError(f"--step-x-m {step:g} m is outside the travel [{vehicle['x_m_min']:g}, "
                         f"{vehicle['x_m_max']:g}] m")
    if not (math.isfinite(t_final) and t_final > 0 and math.isfinite(args.dt) and args.dt > 0):
        raise InputError("--t-final and --dt must be positive numbers of seconds")
    t, X, U = simulate_open_loop(vehicle, lambda t: np.column_stack([np.where(t >= 10.0, step, 0.0),
                                                                     np.full_like(t, n0)]), t_final, args.dt)
    csv = out / "open_loop.csv"
    write_open_loop_csv(csv, t, X, U)
    png = None if args.no_plot else plot_open_loop(
        t, X, U, out / "open_loop.png",
        title=f"open loop: propeller at n0 = {n0:g} rev/s, counterweight stepped to {step:g} m at t = 10 s")
    final = {n: float(v) for n, v in zip(STATE_NAMES, X[-1])}
    if args.json:
        emit_json({"open_loop": True, "t_final_s": t_final, "final_state": final, "timeseries_csv": str(csv),
                   "figure_png": str(png) if png else None})
    else:
        print(f"open loop, {t_final:g} s: final depth {final['z']:.3g} m, pitch {math.degrees(final['theta']):.3g} deg, "
              f"roll {math.degrees(final['phi']):.3g} deg, u {final['u']:.3g} m/s")
        print(f"  time series: {csv}" + (f"\n  figure:      {png}" if png else ""))
    return 0
