"""The seed table of issue 20: one environment, one shifter speed, seeds 1-N, with and without the estimator.

``python -m auvdepth.scripts.studies.robustness.estimator_study --environment realistic --rate 0.05 --seeds 20``
runs the composite reference (the rate law, nominal plant) once per noise seed through the environment
batch and prints the mean and worst RMS and max |e| (t >= 60 s), the at-rate fraction after 150 s, the
shifter travel and reversals: for the raw readings (``none``, the paper's gains), the estimator with the
paper's gains, and the estimator with its designed gains (the defaults of a run with an estimator,
``laws.RATE_ESTIMATED_GAINS``).  The numbers of ``docs/guide/estimator.md`` come from it.
"""

from __future__ import annotations

import argparse
import dataclasses
import json

import numpy as np

from ....control import reference
from ....control.estimators import ESTIMATORS
from ....control.gains import RATE_LAW
from ....control.registry import LAWS
from ....errors import one_line_errors, parse_assignments
from ....model import load_vehicle
from ...simulation.batch import run_batch
from ...simulation.environment import load_environment
from ...simulation.metrics import CHATTER_NAMES, chatter_from_stats
from ...simulation.settings import SimSettings

#: Start of the RMS / max |e| window, s (as every metrics block).
TRANSIENT_S = 60.0


def seed_table(vehicle, environment, rate: float, seeds, estimator: str | None = None, gains=None) -> dict:
    """Per-seed metrics of the composite runs and their summary.

    Returns
    -------
    dict
        ``estimator``, ``per_seed`` (lists per metric) and ``summary`` (mean / worst of each).
    """
    ref, t_final = reference.resolve("composite")
    base = SimSettings(controller=RATE_LAW, t_final=t_final, environment=environment, x_m_rate_max=rate,
                       estimator=estimator, gains=dict(gains or {}))
    runs = [dataclasses.replace(base, seed=int(s)) for s in seeds]
    # the lanes: the scalar driver's per-seed digits, which the guide commits (codegen/auv_math.h)
    b = run_batch(vehicle, ref, runs, series=False, stats_from=TRANSIENT_S)
    ok = b.fail_code == 0
    per = {"seed": [int(s) for s in seeds], "failed": (~ok).astype(int).tolist(),
           "rms_error_m": b.stat("e", "rms").tolist(), "max_abs_error_m": b.stat("e", "absmax").tolist(),
           **{k: v.tolist() for k, v in chatter_from_stats(b, base.dt, TRANSIENT_S).items()}}
    summary = {"failed": int((~ok).sum())}
    for k in ("rms_error_m", "max_abs_error_m", *CHATTER_NAMES):
        a = np.array(per[k], dtype=float)
        summary[k] = {"mean": float(np.mean(a)), "worst": float(np.max(a))}
    return {"estimator": base.estimator_used, "environment": environment.name, "rate_m_s": rate,
            "gains": gains_label(base, vehicle), "per_seed": per, "summary": summary}


def gains_label(s: SimSettings, vehicle) -> str:
    """``paper gains``, ``designed gains`` (the law's estimated defaults), ``slow-shifter gains`` (its estimated
    defaults for a slow shifter, ``Law.slow_shifter_defaults``) or ``other gains``: the set ``s`` flies on
    ``vehicle``, its speed resolved as every run resolves it (:meth:`SimSettings.shifter_speed`)."""
    law = LAWS.get(s.controller)
    flown = {**law.defaults_for(s.estimator_used, s.shifter_speed(vehicle)), **s.gains}
    if flown == law.defaults:
        return "paper gains"
    if flown == law.defaults_for("complementary"):
        return "designed gains"
    slow = law.defaults_for("complementary", law.slow_shifter_max_m_s)
    return "slow-shifter gains" if law.slow_shifter_defaults and flown == slow else "other gains"


#: The default comparison of the command line: (estimator, paper gains given): raw readings, the estimator with
#: the paper's gains, the estimator with its designed ones.
COMPARISON = (("none", False), (None, True), (None, False))


#: Edited copies of the environment that show what limits the estimator (``--variant``): each removes one
#: cause, so a row against ``as-is`` is what that cause costs.  They are analyses, never presets.
VARIANTS = ("as-is", "noise-off", "no-depth-bias", "no-gyro-bias", "no-biases", "no-turbulence",
            "no-compute-delay", "perfect-sensors")


def _noise_off(env):
    return (env.replace("depth_sensor", noise_m=0.0)
            .replace("imu", attitude_noise_deg=0.0, rate_noise_deg_s=0.0).replace("dvl", noise_m_s=0.0))


def _biases_off(env):
    return (env.replace("depth_sensor", bias_m=0.0)
            .replace("imu", attitude_bias_deg=0.0, rate_bias_deg_s=0.0).replace("dvl", bias_m_s=0.0))


def _perfect_sensors(env):
    """No noise, bias, quantisation, delay or lost ping (the current, actuators and control period kept)."""
    return (_biases_off(_noise_off(env)).replace("depth_sensor", resolution_m=0.0, delay_s=0.0)
            .replace("imu", attitude_resolution_deg=0.0, rate_resolution_deg_s=0.0, delay_s=0.0)
            .replace("dvl", resolution_m_s=0.0, delay_s=0.0, dropout=0.0 if env.dvl["dropout"] < 1.0 else 1.0))


_EDITS = {"as-is": lambda e: e, "noise-off": _noise_off,
          "no-depth-bias": lambda e: e.replace("depth_sensor", bias_m=0.0),
          "no-gyro-bias": lambda e: e.replace("imu", rate_bias_deg_s=0.0),
          "no-biases": _biases_off,
          "no-turbulence": lambda e: e.replace("current", gauss_markov_sigma_m_s=[0.0, 0.0, 0.0]),
          "no-compute-delay": lambda e: e.replace("control", compute_delay=False),
          "perfect-sensors": _perfect_sensors}


def environment_variant(environment, variant: str):
    """``environment`` with one cause removed (:data:`VARIANTS`): every noise level 0 (biases kept), the depth
    sensor's bias 0, the gyro's bias 0, every bias 0, the current's turbulence 0, the command applied at once
    instead of one period later, or perfect sensors."""
    if variant not in _EDITS:
        raise ValueError(f"unknown variant {variant!r}; use one of {', '.join(VARIANTS)}")
    return _EDITS[variant](environment)


def _line(t: dict) -> str:
    s = t["summary"]
    f = lambda k, d=3: f"{s[k]['mean']:.{d}f} ({s[k]['worst']:.{d}f})"
    return (f"{t['environment']} {t['rate_m_s']:g} m/s, estimator {t['estimator']}, {t['gains']}: RMS {f('rms_error_m')} m, "
            f"max|e| {f('max_abs_error_m', 2)} m, at-rate {f('at_rate_fraction_after_150s')}, "
            f"travel {f('shifter_travel_m_per_min', 2)} m/min, reversals {f('shifter_reversals_per_min', 0)}/min, "
            f"failed {s['failed']}  [mean (worst seed)]")


def _mean_worst(s: dict, key: str, fmt: str, scale: float = 1.0) -> str:
    """One metric of a seed table's summary as the guide's tables show it: "mean (worst seed)"."""
    return f"{format(scale * s[key]['mean'], fmt)} ({format(scale * s[key]['worst'], fmt)})"


def _summary_cells(s: dict) -> str:
    """The cells both guide tables show: RMS, max |e|, the share at the speed limit, the shifter's travel."""
    return (f"{_mean_worst(s, 'rms_error_m', '.3f')} | {_mean_worst(s, 'max_abs_error_m', '.2f')} | "
            f"{_mean_worst(s, 'at_rate_fraction_after_150s', '.2g', 100.0)} % | "
            f"{_mean_worst(s, 'shifter_travel_m_per_min', '.2f')}")


def markdown_row(t: dict) -> str:
    """The row of ``docs/guide/estimator.md``'s table for one seed table (the test compares them), labelled
    with the environment, the shifter speed, the estimator and the gains flown."""
    s = t["summary"]
    return (f"| {t['environment']}, {t['rate_m_s']:g} m/s, {t['estimator']}, {t['gains']} | {_summary_cells(s)} | "
            f"{_mean_worst(s, 'shifter_reversals_per_min', '.0f')} |")


def _mean(t: dict, key: str, scale: float = 1.0, fmt: str = ".3f") -> str:
    return format(scale * t["summary"][key]["mean"], fmt)


def _at_rate_percent(t: dict) -> str:
    return _mean(t, "at_rate_fraction_after_150s", 100.0, ".2g")


def _travel_m_per_min(t: dict) -> str:
    return _mean(t, "shifter_travel_m_per_min", fmt=".2f")


def comparison_sentences(tables: list[dict]) -> list[str]:
    """What the estimator changed, in words: one sentence per (environment, speed) of ``tables`` that holds the
    three rows of :data:`COMPARISON` (raw readings, the estimator with the paper's gains, with its designed
    ones), from their means over the seeds (the guide's words; the test compares them)."""
    groups: dict = {}
    for t in tables:
        groups.setdefault((t["environment"], t["rate_m_s"]), {})[(t["estimator"] == "none", t["gains"])] = t
    out = []
    for (env, rate), g in groups.items():
        des = g.get((False, "designed gains"), g.get((False, "slow-shifter gains")))   # the defaults at this speed
        rows = [g.get((True, "paper gains")), g.get((False, "paper gains")), des]
        if None in rows:
            continue
        raw, est, des = rows
        out.append(f"On `{env}` at {rate:g} m/s (means of {len(raw['per_seed']['seed'])} seeds), the estimator with the "
                   f"paper's gains takes the RMS from {_mean(raw, 'rms_error_m')} to {_mean(est, 'rms_error_m')} m, the "
                   f"shifter's time at its speed limit from {_at_rate_percent(raw)} to {_at_rate_percent(est)} % and its "
                   f"travel from {_travel_m_per_min(raw)} to {_travel_m_per_min(est)} m/min; with the {des['gains']} they "
                   f"are {_mean(des, 'rms_error_m')} m, {_at_rate_percent(des)} % and {_travel_m_per_min(des)} m/min.")
    return out


def variant_row(t: dict, variant: str) -> str:
    """The row of the guide's "what limits it" table: one variant of the environment, mean (worst seed)."""
    return f"| {variant} | {_summary_cells(t['summary'])} |"


def variant_table(vehicle, environment, rate: float, seeds, estimator: str | None = None, gains=None) -> list[str]:
    """:func:`variant_row` of every :data:`VARIANTS` entry (the estimator of ``estimator``, default for the environment)."""
    return [variant_row(seed_table(vehicle, environment_variant(environment, v), rate, seeds, estimator, gains), v)
            for v in VARIANTS]


def main(argv=None) -> int:
    """Command line: print one line per estimator (or ``--json``)."""
    p = argparse.ArgumentParser(prog="python -m auvdepth.scripts.studies.robustness.estimator_study", description=__doc__)
    p.add_argument("--environment", default="realistic")
    p.add_argument("--rate", type=float, default=0.05, help="shifter speed, m/s")
    p.add_argument("--seeds", type=int, default=20, help="seeds 1..N")
    p.add_argument("--estimator", action="append", choices=ESTIMATORS.names(),
                   help="estimator(s) to compare (repeat; default: none, the environment's default with the paper's "
                        "gains, and with its designed gains)")
    p.add_argument("--gains", default="", help="gain overrides k1=..,k2=..")
    p.add_argument("--variant", choices=(*VARIANTS, "all"), default="as-is",
                   help="the environment as it is or with one cause removed (see environment_variant); all: the "
                        "guide's table of every variant with the first estimator")
    p.add_argument("--json", action="store_true")
    p.add_argument("--markdown", action="store_true", help="the rows of the guide's table, and its sentences")
    args = p.parse_args(argv)
    # bad --gains, an unknown environment or gain name: one line, exit 2
    return one_line_errors(p.prog, lambda: _run(args, parse_assignments([args.gains])))


def _run(args, gains: dict) -> int:
    """The body of :func:`main` once its arguments are parsed: the tables, printed."""
    vehicle, env = load_vehicle(), load_environment(args.environment)
    if args.variant == "all":
        print("\n".join(variant_table(vehicle, env, args.rate, range(1, args.seeds + 1),
                                      (args.estimator or [None])[0], gains)))
        return 0
    env = environment_variant(env, args.variant)
    paper = LAWS.get(RATE_LAW).defaults
    runs = [(e, False) for e in args.estimator] if args.estimator else COMPARISON
    tables = [seed_table(vehicle, env, args.rate, range(1, args.seeds + 1), e, {**(paper if p else {}), **gains})
              for e, p in runs]
    fmt = markdown_row if args.markdown else _line
    print(json.dumps(tables) if args.json else "\n".join([fmt(t) for t in tables]
                                                         + (comparison_sentences(tables) if args.markdown else [])))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
