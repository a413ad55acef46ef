"""``auvdepth bound``: the optimal-control bound of a scenario at a shifter speed, verified by replay."""

from __future__ import annotations

import math
import pathlib
import sys

from ...control import reference
from ...control.optimal_bound import BoundGrid
from ...errors import InputError
from ...files import output_folder
from ...model import load_vehicle
from ..simulation.settings import initial_counterweight
from ..studies.optimal.bound import REPLAY_FLOOR_M, REPLAY_TOLERANCE, RHO_STEPS, solve_bound, write_bound_run
from ..studies.optimal.compare import decompose, law_rows
from ..studies.optimal.records import StaleRecord, load_records, merge_records, problem_fingerprint, record_entry
from .common import EXIT_CODES, add_json, add_vehicle, emit_json, stage

#: Most shooting intervals accepted (memory and solve time grow with them; 3000 is 300 s at 0.1 s).
MAX_INTERVALS = 3000


def add_parser(sub):
    """Register this subcommand on the argparse subparsers ``sub``."""
    g = BoundGrid(300.0)
    p = sub.add_parser("bound", help="the optimal-control bound: the least RMS error any controller can reach",
                       description="Solve the whole-horizon optimal-control problem of depth tracking on the 6-DOF "
                       "model (direct multiple shooting, RK4, ipopt), warm-started from the rate-aware law's run; "
                       "replay the optimum on the full model at the sim's dt with a time-varying LQR correction; "
                       "write the replay as a saved run (`auvdepth plot` overlays it). Takes one to several "
                       f"minutes per speed at the default grid. {EXIT_CODES} 1: ipopt did not converge or the "
                       f"replay's RMS differs from the optimum's by more than {100 * REPLAY_TOLERANCE:g} % "
                       f"(and {1e6 * REPLAY_FLOOR_M:g} um).")
    p.add_argument("scenario", metavar="SCENARIO", help="constant | composite | uncertain | FILE.toml")
    p.add_argument("--rate", required=True, metavar="R[,R...]", help="shifter speed limit(s), m/s (one bound each)")
    p.add_argument("--compare", action="store_true",
                   help="also run every law at each speed (default gains, nominal plant): RMS, ratio to the bound "
                   "and where the squared error lies (kinks and smooth parts)")
    p.add_argument("--interval", type=float, default=g.interval_s, metavar="DT",
                   help=f"shooting interval: the shifter speed is constant on each, s (default {g.interval_s:g}; "
                   "0.1 lowers the bound by 1-5 %% at several times the solve time)")
    p.add_argument("--rk4-step", type=float, default=g.rk4_step_s, metavar="H",
                   help=f"RK4 step inside an interval, s (default {g.rk4_step_s:g}; at most 0.1)")
    p.add_argument("--t-final", type=float, default=None, help="horizon, s (default per scenario)")
    p.add_argument("--out", default="out", metavar="DIR", help="output folder, default ./out")
    p.add_argument("--record", default=None, metavar="FILE",
                   help="also add each verified bound to this record file (JSON, entries of the same reference "
                   "and speed replaced, written after each speed); scripts/studies/optimal/bound_record.json is "
                   "the one the shifter-speed study and `figures` read")
    add_vehicle(p)
    add_json(p)
    p.set_defaults(run=run)


def _rates(text: str) -> list[float]:
    """The speeds of ``--rate`` (comma-separated, positive)."""
    try:
        rates = [float(r) for r in text.split(",") if r.strip()]
    except ValueError:
        raise InputError(f"--rate '{text}' must be speeds in m/s, e.g. 0.05 or 0.02,0.05") from None
    if not rates or not all(math.isfinite(r) and r > 0 for r in rates):
        raise InputError(f"--rate must be a positive number (or a list), got '{text}'")
    return rates


def _grid(args, t_final: float) -> BoundGrid:
    """The grid of the options, checked (one line on bad input)."""
    for name, v in (("--interval", args.interval), ("--rk4-step", args.rk4_step), ("--t-final", t_final)):
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"{name} must be a positive number, got {v:g}")
    if args.rk4_step > 0.1 + 1e-12:
        raise InputError(f"--rk4-step {args.rk4_step:g} s is too long: RK4 on this model is unstable at "
                         f"0.5-1 s and the roll mode is nearly undamped; use at most 0.1 s")
    grid = BoundGrid(t_final, args.interval, args.rk4_step)
    try:
        grid.check()
    except ValueError as err:
        raise InputError(f"--interval/--rk4-step/--t-final: {err}") from None
    if grid.n_intervals > MAX_INTERVALS:
        raise InputError(f"{grid.n_intervals} shooting intervals are more than {MAX_INTERVALS}; use a longer "
                         f"--interval or a shorter --t-final")
    if t_final <= grid.metrics_from_s:
        raise InputError(f"--t-final {t_final:g} s ends before the scored window starts ({grid.metrics_from_s:g} s)")
    return grid


def _check_record(path) -> None:
    """Refuse a --record file that could not be merged into, before any solve (one line)."""
    if not pathlib.Path(path).resolve().parent.is_dir():
        raise InputError(f"--record {path}: its folder does not exist; create it or name a file in an existing one")
    try:
        load_records(path)
    except (StaleRecord, ValueError, KeyError, TypeError, AttributeError) as err:
        raise InputError(f"--record {path}: not a bound record ({str(err).splitlines()[0][:200]}); name a new "
                         f"file or a record written by --record") from None


def run(args):
    """Run this subcommand with the parsed ``args``; return the exit code."""
    rates = _rates(args.rate)
    vehicle = load_vehicle(args.vehicle)
    ref, t_default = reference.resolve(args.scenario)
    grid = _grid(args, args.t_final if args.t_final is not None else t_default)
    reference.check_below_surface(ref, grid.t_final)
    out = output_folder(args.out)
    if args.record is not None:
        _check_record(args.record)
    entries, failed = [], []
    for rate in rates:
        stage("bound", f"solving {grid.n_intervals} intervals at {rate:g} m/s (rho = "
              f"{', then '.join(f'{r:g}' for r in RHO_STEPS)})")
        result = solve_bound(vehicle, ref, rate, grid)
        csv = write_bound_run(out / f"{ref.name}_bound_{rate:g}.csv", result, vehicle, ref, args.scenario)
        rp = result.replay.run
        entry = {**result.summary(), "parts": decompose(rp.t, rp.col("e"), ref.name), "timeseries_csv": str(csv)}
        if args.compare:
            stage("bound", f"running every law at {rate:g} m/s")
            entry["laws"] = law_rows(vehicle, ref, rate, grid.t_final, result.replay.rms_m, entry["parts"])
        entries.append(entry)
        if args.record is not None and result.verified:
            fingerprint = problem_fingerprint(vehicle, ref, rate, grid, initial_counterweight(vehicle, None))
            merge_records(args.record, [record_entry(result, entry["parts"], ref.name, fingerprint)])
        if not args.json:
            _print(ref.name, result, entry, csv)
        if not result.verified:
            failed.append((rate, result))
    if args.json:
        emit_json({"scenario": ref.name, "vehicle": vehicle.name, "bounds": entries})
    for rate, result in failed:
        why = ("ipopt: " + ", ".join(result.status)) if not result.converged else (
            f"the replay's RMS differs by {100 * result.replay_disagreement:.3g} % (> {100 * REPLAY_TOLERANCE:g} % "
            f"and > {1e6 * REPLAY_FLOOR_M:g} um)")
        print(f"auvdepth bound: the bound at {rate:g} m/s FAILED verification: {why}", file=sys.stderr)
    return 1 if failed else 0


def _print(name, result, summary, csv) -> None:
    g, rp = result.grid, result.replay
    print(f"optimal-control bound, {name} at {result.rate:g} m/s, horizon {g.t_final:g} s: shooting interval "
          f"{g.interval_s:g} s ({g.n_intervals} intervals), RK4 step {g.rk4_step_s:g} s")
    print(f"  ipopt                  {', '.join(result.status)} ({'+'.join(map(str, result.iterations))} iterations, "
          f"{result.solve_s:.1f} s)")
    # the bound is the verified replay's RMS at the sim's dt (as in the record, `figures` and the guide)
    print(f"  bound (replay, dt {rp.run.settings.dt:g} s)  RMS {1000 * rp.rms_m:.4g} mm, max |e| {1000 * rp.max_abs_m:.4g} mm "
          f"(t >= {g.metrics_from_s:g} s)")
    print(f"  optimum (RK4 points)   RMS {1000 * result.rms_m:.4g} mm, max |e| {1000 * result.max_abs_m:.4g} mm")
    print(f"  regularisation share   {summary['regularisation_share']:.2e} of the objective")
    ratio = summary["law_over_bound"]
    print(f"  rate-aware law         {1000 * result.law_rms_m:.4g} mm RMS "
          + (f"({ratio:.3g}x the bound)" if ratio is not None else "(the bound is ~0: no ratio)"))
    floor = " (within the 1 um floor)" if abs(rp.rms_on_grid_m - result.rms_m) <= REPLAY_FLOOR_M else ""
    print(f"  replay check           at the optimum's RK4 points RMS {1000 * rp.rms_on_grid_m:.5g} mm, differs by "
          f"{100 * result.replay_disagreement:.3g} %{floor}; correction at most {100 * rp.max_correction_frac:.3g} % "
          f"of the rate, x_m within {1e6 * rp.max_x_m_deviation_m:.3g} um of the optimum")
    print(f"  verdict                {'verified' if result.verified else 'FAILED'}")
    print("  int e^2 by part        " + ", ".join(f"{k} {100 * (v['share'] or 0):.3g} %" for k, v in summary["parts"].items()))
    for row in summary.get("laws", []):
        ratio = "n/a (bound ~ 0)" if row["ratio_to_bound"] is None else f"{row['ratio_to_bound']:.3g}x"
        shares = ", ".join(f"{k} {100 * (v['share'] or 0):.3g} %" for k, v in row["parts"].items())
        print(f"    {row['controller']:<22} " + ("stopped" if row["failure"] else
              f"RMS {1000 * row['rms_error_m']:.4g} mm, {ratio}; {shares}"))
    print(f"  time series: {csv}")
