"""Robustness of each controller on a vehicle as it is: the ``realistic`` environment, swept.

:func:`run_robustness` runs the composite scenario (Fig. 7) for every
controller in the generated environment batch (one library per controller,
everything else at run time) and reports the RMS depth error after 60 s:

- **factors**: the ``calm`` environment (the paper's world through the
  environment loop), each section of ``realistic`` alone on top of it, and
  all of ``realistic``;
- **depth-sensor noise**: ``realistic`` with the pressure sensor's sigma swept;
- **shifter speed** and **shifter acceleration**: ``realistic`` with the
  shifter's limits swept.

Every point is the mean over ``seeds`` runs (run indices 0..seeds-1 of seed
``seed``); a run that leaves the envelope is reported as failed, never
averaged in.  Every case but ``calm`` runs the default state estimator
(issue 20: :mod:`auvdepth.control.estimators`) between the sensors and the law.  ``auvdepth figures`` writes the result as ``robustness.json``,
``robustness.md`` and ``robustness.png``.
"""

from __future__ import annotations

import dataclasses
import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ....control.estimators import DEFAULT_ESTIMATOR
from ....control.gains import CONTROLLERS
from ....control.heading import STUDY_FLIGHT, STUDY_HEADING_DEG
from ....control.reference import PRESET_T_FINAL, composite
from ....control.registry import LAWS
from ....files import atomic_write_json, atomic_write_text
from ...simulation.batch import run_batch
from ...simulation.environment import SCHEMA, load_environment
from ...simulation.settings import SimSettings

#: Depth-sensor noise levels swept (1 sigma, m): from a perfect sensor to 0.3 % of 100 m full scale.
NOISE_LEVELS_M = (0.0, 0.01, 0.03, 0.1, 0.3)
#: Shifter speeds swept, m/s (the vehicle file's is 0.5).
SHIFTER_SPEEDS_M_S = (0.05, 0.1, 0.2, 0.5, 1.0)
#: Shifter accelerations swept, m/s^2 (inf: none).
SHIFTER_ACCELS_M_S2 = (0.5, 1.0, 2.0, 5.0, 10.0, math.inf)
#: RMS depth error after the transient below which a law is said to track, m.
TRACKS_M = 0.1


@dataclasses.dataclass(frozen=True)
class RobustnessSpec:
    """What the robustness study runs."""

    controllers: tuple = CONTROLLERS
    """Controllers studied."""
    seeds: int = 3
    """Runs per point (run indices 0..seeds-1)."""
    seed: int = 1
    """Seed of the environment's random streams."""
    t_final: float = PRESET_T_FINAL["composite"]
    """Final time of each composite run, s."""
    transient_s: float = 60.0
    """RMS error for t >= this, s."""


def _cases(real, calm) -> list:
    """(sweep, value, environment) of every point of the study."""
    cases = [("factors", "calm", calm)]
    cases += [("factors", sec, calm.replace(sec, **getattr(real, sec))) for sec in SCHEMA]
    cases.append(("factors", "realistic", real))
    cases += [("depth_noise_m", v, real.replace("depth_sensor", noise_m=v)) for v in NOISE_LEVELS_M]
    cases += [("shifter_speed_m_s", v, real.replace("shifter", rate_max_m_s=v)) for v in SHIFTER_SPEEDS_M_S]
    cases += [("shifter_accel_m_s2", v, real.replace("shifter", accel_max_m_s2=v)) for v in SHIFTER_ACCELS_M_S2]
    return cases


def _estimator(sweep, value) -> str:
    """The estimator of a case (issue 20): none in the paper's world (calm), the default everywhere else."""
    return "none" if (sweep, value) == ("factors", "calm") else DEFAULT_ESTIMATOR


def _grouped_batch(vehicle, ref, runs, stats_from):
    """RMS error and failure of each run, in run order, one batch per estimator (a library runs one)."""
    rms, failed = np.full(len(runs), np.nan), np.zeros(len(runs), dtype=bool)
    for est in dict.fromkeys(s.estimator_used for s in runs):
        idx = [i for i, s in enumerate(runs) if s.estimator_used == est]
        b = run_batch(vehicle, ref, [runs[i] for i in idx], series=False, stats_from=stats_from)
        rms[idx], failed[idx] = b.stat("e", "rms"), b.fail_code != 0
    return rms, failed


def run_robustness(vehicle, spec: RobustnessSpec = RobustnessSpec()) -> dict:
    """Run the study (see the module docstring); return a JSON-ready dict.

    Returns
    -------
    dict
        ``{"spec": ..., "controllers": {name: {sweep: [{"value", "rms_error_m", "failed"}]}}}``;
        ``rms_error_m`` is the mean over the completed runs (None if all failed).
    """
    ref = composite()
    cases = _cases(load_environment("realistic"), load_environment("calm"))
    out = {"spec": {**dataclasses.asdict(spec), "scenario": ref.name, "tracks_below_m": TRACKS_M,
                    "flight": STUDY_FLIGHT},
           "controllers": {}}
    for controller in spec.controllers:
        runs = [SimSettings(controller=controller, t_final=spec.t_final, environment=env, seed=spec.seed,
                            run_index=k, estimator=_estimator(sweep, value), heading_deg=STUDY_HEADING_DEG)
                for sweep, value, env in cases for k in range(spec.seeds)]
        rms, failed = _grouped_batch(vehicle, ref, runs, spec.transient_s)
        rms, failed = rms.reshape(len(cases), spec.seeds), failed.reshape(len(cases), spec.seeds)
        table = {}
        for (sweep, value, _), r, f in zip(cases, rms, failed, strict=True):
            ok = r[~f]
            value = "inf" if value == math.inf else value                    # JSON has no inf
            table.setdefault(sweep, []).append({"value": value, "failed": int(f.sum()),
                                                "rms_error_m": float(ok.mean()) if ok.size else None})
        out["controllers"][controller] = table
    return out


def _fmt(value) -> str:
    return value if isinstance(value, str) else ("inf" if math.isinf(value) else f"{value:g}")


def robustness_markdown(res: dict) -> str:
    """The study as Markdown tables (RMS depth error after the transient, m; F = runs that failed)."""
    ctl = list(res["controllers"])
    lines = ["# Robustness under the `realistic` environment", "",
             f"Composite scenario, RMS depth error for t >= {res['spec']['transient_s']:g} s, mean over "
             f"{res['spec']['seeds']} seeded runs (seed {res['spec']['seed']}); `nF` = n runs left the envelope. "
             f"Reproduce: `auvdepth figures --out DIR` (writes robustness.json).", ""]
    titles = {"factors": "One section of `realistic` at a time on `calm`",
              "depth_noise_m": "Depth-sensor noise sigma [m] (rest `realistic`)",
              "shifter_speed_m_s": "Shifter speed [m/s] (rest `realistic`)",
              "shifter_accel_m_s2": "Shifter acceleration limit [m/s^2] (rest `realistic`)"}
    for sweep, title in titles.items():
        lines += [f"## {title}", "", "| " + " | ".join(["value", *ctl]) + " |", "|" + "---|" * (len(ctl) + 1)]
        for i, row in enumerate(res["controllers"][ctl[0]][sweep]):
            cells = [_fmt(row["value"])]
            for c in ctl:
                p = res["controllers"][c][sweep][i]
                cell = "-" if p["rms_error_m"] is None else f"{p['rms_error_m']:.3f}"
                cells.append(cell + (f" ({p['failed']}F)" if p["failed"] else ""))
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def plot_robustness(res: dict, path) -> None:
    """RMS depth error against depth-sensor noise, shifter speed and acceleration, one line per controller."""
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    for ax, (sweep, label) in zip(axes, (("depth_noise_m", "depth-sensor noise σ [m]"),
                                         ("shifter_speed_m_s", "shifter speed [m/s]"),
                                         ("shifter_accel_m_s2", "shifter acceleration [m/s²] (inf at right)")), strict=True):
        for c, table in res["controllers"].items():
            pts = table[sweep]
            x = np.array([math.inf if p["value"] == "inf" else p["value"] for p in pts], dtype=float)
            x[np.isinf(x)] = 2 * np.max(x[np.isfinite(x)])
            y = np.array([np.nan if p["rms_error_m"] is None else p["rms_error_m"] for p in pts])
            style = LAWS.get(c).style              # the law's colour and line of every figure (issue 26)
            ax.plot(x, y, marker="o", ms=4, color=style.get("color"), ls=style.get("ls", "-"), lw=1.2, label=c)
        ax.set_xscale("symlog", linthresh=0.01) if sweep == "depth_noise_m" else ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(label)
        ax.set_ylabel("RMS depth error after 60 s [m]")
        ax.axhline(TRACKS_M, color="0.6", lw=0.8, ls=":")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("Composite scenario under the realistic environment (sensors, 20 Hz control, actuators, current)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def write_robustness(res: dict, out) -> list:
    """Write ``robustness.json``, ``robustness.md`` and ``robustness.png`` into ``out``; return the paths."""
    files = [out / "robustness.json", out / "robustness.md", out / "robustness.png"]
    atomic_write_json(files[0], res, default=float)
    atomic_write_text(files[1], robustness_markdown(res))
    tmp = out / ".robustness.tmp.png"
    plot_robustness(res, tmp)
    tmp.replace(files[2])
    return files
