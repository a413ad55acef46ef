"""Issue 21's requirements, measured: straight flight, shaped-reference overshoots, no broach, the tables of
:mod:`.safe_flight`, the waves.

Run ``python -m auvdepth.scripts.studies.robustness.straight_safe [--seeds N] [--dives N] [--json]``; the numbers of
docs/guide/straight-and-safe.md come from it, those of docs/guide/waves.md from ``--only waves`` (:mod:`.waves_hold`).
Every run is a generated batch (the C paths).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys

import numpy as np

from ....control.gains import RATE_LAW
from ....control.reference import composite
from ....control.shaper import shape_reference, shaper_limits
from ....model import load_vehicle
from ....model.dynamics import IX
from ...readme_numbers import turns_blocks, waves_blocks, write_blocks
from ...simulation.batch import run_batch
from ...simulation.environment import load_environment
from ...simulation.settings import SimSettings
from . import turns, waves_hold
from .safe_flight import dive_studies, segment_rows, shifter_table

#: Straight flight: |r| and |psi - psi_d| bounds from this time on (s).
STRAIGHT_FROM_S = 30.0
def straight_flight(vehicle, seeds: int, rate: float = 0.05) -> dict:
    """Composite under ``realistic`` at ``rate``, seeds 1..N, autopilot on and off: worst |r|, |psi - psi_d|."""
    env = load_environment("realistic")
    out = {}
    for label, heading in (("autopilot", 0.0), ("rudder at zero", None)):
        runs = [SimSettings(controller=RATE_LAW, t_final=300.0, x_m_rate_max=rate, environment=env, seed=k,
                            heading_deg=heading) for k in range(1, seeds + 1)]
        b = run_batch(vehicle, composite(), runs)
        worst_r = worst_psi = 0.0
        for i in range(len(runs)):
            res = b.result(i)
            k = res.t >= STRAIGHT_FROM_S
            worst_r = max(worst_r, float(np.abs(res.x[k, IX["r"]]).max()))
            err = np.angle(np.exp(1j * res.x[k, IX["psi"]]))
            worst_psi = max(worst_psi, float(np.degrees(np.abs(err)).max()))
        out[label] = {"max_abs_r_rad_s": worst_r, "max_abs_psi_err_deg": worst_psi if heading is not None else None,
                      "failed": int((b.fail_code != 0).sum())}
    return out


def _overshoot(b, final: float, window: tuple, direction: float) -> np.ndarray:
    """Per run: how far z went past ``final`` (in ``direction``) in the time window, m (0 if never)."""
    z = b.col("z")
    k = (b.t >= window[0]) & (b.t < window[1])
    return np.nanmax(np.maximum(direction * (z[:, k] - final), 0), axis=1)


def overshoots(vehicle, seeds: int, rate: float = 0.02) -> dict:
    """Raw against shaped reference: the composite's 0.3 m/s ramp, a 0.5 m/s ramp, a 2 m step (realistic)."""
    lim = shaper_limits(vehicle, rate)
    env = load_environment("realistic")
    # name: (reference, environment, final depth, window of the overshoot, direction, t_final); from rest at 0 m
    cases = {"composite 0.3 m/s ramp (peak 20 m at t = 50 s)": (composite(), None, 20.0, (50, 100), 1.0, 300.0),
             "0.5 m/s ramp 0 -> 20 m": (segment_rows((0, 0, 0.5), (40, 20, 0)), None, 20.0, (40, 200), 1.0, 200.0),
             "2 m step 0 -> 2 m, realistic": (segment_rows((0, 2, 0),), env, 2.0, (0, 200), 1.0, 200.0)}
    out = {"limits": dataclasses.asdict(lim), "shifter_m_s": rate}
    for name, (ref, e, final, window, direction, t_final) in cases.items():
        row = {}
        for label, r in (("raw", ref), ("shaped", shape_reference(ref, lim, 0.0))):
            n = seeds if e is not None else 1
            runs = [SimSettings(controller=RATE_LAW, t_final=t_final, x_m_rate_max=rate, environment=e, seed=k,
                                heading_deg=0.0) for k in range(1, n + 1)]
            b = run_batch(vehicle, r, runs, series=True)
            o = _overshoot(b, final, window, direction)
            k = (b.t >= window[0]) & (b.t < window[1])
            own = np.nanmax(b.col("e")[:, k] * direction, axis=1)        # past the flown reference itself
            peak = float(np.nanmax(direction * b.col("z_d")[0, k]) - direction * final)
            row[label] = {"mean_m": float(o.mean()), "max_m": float(o.max()), "runs": n,
                          "past_own_reference_max_m": float(own.max()), "reference_peak_minus_final_m": peak,
                          "failed": int((b.fail_code != 0).sum())}
        out[name] = row
    return out


def waves(vehicle, seeds: int, write: bool, components: bool) -> dict:
    """Holding 5 m and 2 m in waves (:mod:`.waves_hold`); ``write``: into docs/data/waves.json and the
    tables of docs/guide/waves.md; ``components``: also the study of the number of wave components."""
    res = waves_hold.measure(vehicle, seeds)
    if components:
        res["components_study"] = waves_hold.components_study(vehicle, min(seeds, waves_hold.COMPONENT_SEEDS))
    if write:
        waves_hold.write_json(res)
        write_blocks(waves_blocks())                   # docs/guide/waves.md's tables, from the file just written
    return res


def turn_study(vehicle, seeds: int, write: bool) -> dict:
    """The heading command between segments (:mod:`.turns`); ``write``: into docs/data/turns.json and the
    guide's table."""
    res = turns.measure(vehicle, seeds)
    if write:
        turns.write_json(res)
        write_blocks(turns_blocks())                   # the guide's table, from the file just written
    return res


def main(argv=None) -> int:
    """Print the measurements (``--json``: one JSON object)."""
    p = argparse.ArgumentParser(prog="python -m auvdepth.scripts.studies.robustness.straight_safe")
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--dives", type=int, default=100)
    p.add_argument("--json", action="store_true")
    p.add_argument("--only", choices=("straight", "overshoot", "dive", "table", "waves", "turns"), default=None)
    p.add_argument("--write", action="store_true", help="with --only waves (turns): write docs/data/waves.json (turns.json) and the "
                   "guide's tables")
    p.add_argument("--wave-components", action="store_true", help="with --only waves: also vary the components")
    args = p.parse_args(argv)
    v = load_vehicle()
    res = {}
    if args.only in (None, "straight"):
        res["straight_flight"] = straight_flight(v, args.seeds)
    if args.only in (None, "overshoot"):
        res["overshoots"] = overshoots(v, args.seeds)
    if args.only in (None, "table"):
        res["shifter_table"] = shifter_table(v)
    if args.only in (None, "dive"):
        res["dive_and_return"] = dive_studies(v, args.dives)
    if args.only in (None, "turns"):
        res["turns"] = turn_study(v, min(args.seeds, turns.SEEDS), args.write)
    if args.only in (None, "waves"):
        res["waves"] = waves(v, args.seeds, args.write, args.wave_components)
    json.dump(res, sys.stdout, indent=1)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
