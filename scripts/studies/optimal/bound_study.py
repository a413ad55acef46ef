"""The optimal-control bound in the shifter-speed study (issue 23): every law's RMS as a ratio to it.

The bounds are not solved here (ten solves take one to two hours): they are read from the committed record
(:mod:`.records`, written by ``auvdepth bound ... --record``), each checked against today's model, vehicle,
reference and grid by its fingerprint. A record that is missing or stale is reported as such in the study,
and its ratios are left out (None), never computed against a wrong bound.

The laws run on the bound's own problem: the raw reference (not the shaper's), the nominal plant from rest,
rudder at zero (no heading loop), default gains; one generated batch per law and scenario. Each law's
``int e^2`` is split as in :mod:`.compare` (kinks and smooth parts of the composite).
"""

from __future__ import annotations

import dataclasses
import pathlib

from ....control.reference import CONSTANT_DEPTH_M, composite, constant
from ....control.registry import LAWS
from ...simulation.batch import run_batch
from ...simulation.metrics import compute_metrics
from ...simulation.settings import SimSettings, initial_counterweight
from ..paper.plots import controller_style, plt, save_figure
from .bound import ratio_to_bound
from .compare import decompose
from .records import RECORD_COMMANDS, RECORD_PATH, StaleRecord, check_fresh, find_record, load_records

#: Shifter speeds of the comparison, m/s (the issue's).
BOUND_SPEEDS = (0.01, 0.02, 0.05, 0.1, 0.5)
#: Speeds of ``figures --quick``.
BOUND_SPEEDS_QUICK = (0.05,)
#: Scenarios: study key -> (reference factory, final time s).
BOUND_SCENARIOS = {"composite": (composite, 300.0), "dive20": (lambda: constant(CONSTANT_DEPTH_M), 100.0)}
#: File name of the study's figure.
BOUND_PNG = "bound_study.png"


@dataclasses.dataclass
class BoundStudy:
    """Outcome of the comparison.

    Attributes
    ----------
    speeds : tuple
    bounds : list of dict
        One per (scenario, speed): the record's RMS, max |e|, parts, verdict, or ``missing`` (why not).
    rows : list of dict
        One per (scenario, law, speed): RMS, max |e|, ratio to the bound (None where the bound is ~0 or
        missing), the parts of int e^2 and their excess over the bound's.
    record : str
        Where the bounds came from.
    """

    speeds: tuple
    bounds: list
    rows: list
    record: str


def _bound_entry(records, vehicle, ref, key: str, rate: float, t_final: float) -> dict:
    """The study's view of one record: its numbers, or why there are none."""
    entry = find_record(records, ref.name, rate, t_final)
    base = {"scenario": key, "reference": ref.name, "rate_m_s": rate}
    if entry is None:
        return {**base, "missing": f"no record of {ref.name} at {rate:g} m/s ({RECORD_COMMANDS[0]})"}
    try:
        check_fresh(entry, vehicle, ref, initial_counterweight(vehicle, None))
    except StaleRecord as err:
        return {**base, "missing": str(err)}
    return {**base, "bound_rms_m": entry["bound_rms_m"], "bound_max_abs_m": entry["bound_max_abs_m"],
            "parts": entry["parts"], "verdict": entry["verdict"], "ipopt_status": entry["ipopt_status"],
            "replay_disagreement": entry["replay_disagreement"], "grid": entry["grid"]}


def _law_row(key, controller, rate, run, bound) -> dict:
    """One law's run against its bound."""
    m = compute_metrics(run)
    parts = decompose(run.t, run.col("e"), bound["reference"])
    rms = m["rms_error_m"]
    return {"scenario": key, "controller": controller, "rate_m_s": rate, "failure": run.failure_message(),
            "rms_error_m": rms, "max_abs_error_m": m["max_abs_error_m"],
            "ratio_to_bound": ratio_to_bound(rms, bound["bound_rms_m"]) if "bound_rms_m" in bound and not run.fail_code
            else None,
            "parts": parts,
            "excess_over_bound_m2s": ({k: parts[k]["integral_m2s"] - bound["parts"][k]["integral_m2s"] for k in parts}
                                      if "parts" in bound else None)}


def run_bound_study(vehicle, quick: bool = False, record_path=RECORD_PATH, controllers=None) -> BoundStudy:
    """Every registered law (default: :data:`LAWS` at call time) against the recorded bound, both scenarios."""
    speeds = BOUND_SPEEDS_QUICK if quick else BOUND_SPEEDS
    try:
        records = load_records(record_path)
    except StaleRecord:
        records = []
    bounds, rows = [], []
    for key, (make_ref, t_final) in BOUND_SCENARIOS.items():
        ref = make_ref()
        here = [_bound_entry(records, vehicle, ref, key, r, t_final) for r in speeds]
        bounds += here
        for c in controllers or LAWS.names():
            batch = run_batch(vehicle, ref, [SimSettings(controller=c, t_final=t_final, x_m_rate_max=r) for r in speeds])
            rows += [_law_row(key, c, r, batch.result(i), b) for i, (r, b) in enumerate(zip(speeds, here, strict=True))]
    return BoundStudy(speeds, bounds, rows, pathlib.Path(record_path).name)


def ratios(study: BoundStudy, controller: str, scenario: str = "composite") -> dict:
    """``{speed: ratio to the bound}`` of one law (None where there is no ratio)."""
    return {r["rate_m_s"]: r["ratio_to_bound"] for r in study.rows
            if r["scenario"] == scenario and r["controller"] == controller}


def bound_study_dict(study: BoundStudy) -> dict:
    """The ``bound_study`` entry of ``results.json``."""
    return {"speeds_m_s": list(study.speeds), "record": study.record, "record_commands": list(RECORD_COMMANDS),
            "bounds": study.bounds, "rows": study.rows, "figures": [BOUND_PNG]}


def plot_bound_study(study: BoundStudy, path) -> pathlib.Path:
    """Composite: RMS of the bound and of every law, and each law's ratio; the dive: RMS (its bound is ~0)."""
    fig, axes = plt.subplots(1, 3, figsize=(15, 5))
    for ax, key, metric in ((axes[0], "composite", "rms_error_m"), (axes[1], "composite", "ratio_to_bound"),
                            (axes[2], "dive20", "rms_error_m")):
        for c in dict.fromkeys(r["controller"] for r in study.rows):
            pts = [(r["rate_m_s"], r[metric]) for r in study.rows if r["scenario"] == key and r["controller"] == c
                   and r[metric] is not None and not r["failure"]]
            if pts:
                ax.plot(*zip(*pts, strict=True), label=c, **dict(controller_style(c), marker="o", ms=4))
        if metric == "rms_error_m":
            pts = [(b["rate_m_s"], max(b["bound_rms_m"], 1e-7)) for b in study.bounds
                   if b["scenario"] == key and "bound_rms_m" in b]
            if pts:
                ax.plot(*zip(*pts, strict=True), color="k", lw=2.0, marker="s", ms=5, label="optimal-control bound")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("shifter speed [m/s]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("RMS e, t ≥ 60 s [m]")
    axes[0].set_title("composite: RMS")
    axes[1].set_ylabel("law RMS / bound RMS")
    axes[1].set_title("composite: ratio to the bound")
    axes[2].set_title("20 m dive: RMS (the bound is ~0.2 µm: no ratio)")
    axes[0].legend(fontsize=7)
    return save_figure(fig, path, "Every law against the optimal-control bound (raw reference, nominal plant, "
                 "default gains; the bounds from the committed record)")


def _length(metres: float) -> str:
    """A length for the tables: in m from 1 m up, in mm below, in µm below 0.01 mm."""
    if metres >= 1.0:
        return f"{metres:.3g} m"
    return f"{1000 * metres:.3g} mm" if metres >= 1e-5 else f"{1e6 * metres:.2g} µm"


def _cell(row) -> str:
    if row["failure"]:
        return "stopped"
    ratio = "" if row["ratio_to_bound"] is None else f" ({row['ratio_to_bound']:.3g}×)"
    return f"{_length(row['rms_error_m'])}{ratio}"


def bound_study_markdown(study: BoundStudy) -> list[str]:
    """The study's section of ``results.md`` (lines)."""
    L = ["## Against the optimal-control bound (issue 23)", "",
         "The least RMS depth error (t ≥ 60 s) any controller can reach with a shifter of each speed, from the "
         f"committed record `{study.record}` (written by `{RECORD_COMMANDS[0]}` and the same for `constant`; "
         "docs/guide/optimal-bound.md), and every registered law on the same problem: raw reference, nominal "
         f"plant from rest, no heading loop, default gains ({BOUND_PNG}).", "",
         "| scenario | | " + " | ".join(f"{r:g} m/s" for r in study.speeds) + " |",
         "|---|---|" + "---|" * len(study.speeds)]
    for key in BOUND_SCENARIOS:
        cells = []
        for b in (b for b in study.bounds if b["scenario"] == key):
            cells.append(f"missing: {b['missing'][:60]}" if "missing" in b else
                         f"{_length(b['bound_rms_m'])} ({b['verdict']})")
        L.append(f"| {key} | **bound** | " + " | ".join(cells) + " |")
        for c in dict.fromkeys(r["controller"] for r in study.rows):
            row = [r for r in study.rows if r["scenario"] == key and r["controller"] == c]
            L.append(f"| {key} | {c} | " + " | ".join(_cell(r) for r in row) + " |")
    L += ["", "Cells: RMS e (ratio to the bound; none where the bound is below 1 µm, as on the dive, whose "
          "optimum arrives in the unscored 60 s and holds).", "",
          "Where each law's ∫e² lies on the composite (shares; kink at 50 s = 60–70 s, ramp 70–95 s, "
          "kink at 100 s = 95–110 s, cosine 110–300 s):", "",
          "| law | speed | RMS | ratio | kink 50 | ramp | kink 100 | cosine |", "|---|---|---|---|---|---|---|---|"]
    for r in (r for r in study.rows if r["scenario"] == "composite" and not r["failure"]):
        shares = " | ".join(f"{100 * (p['share'] or 0):.2g} %" for p in r["parts"].values())
        ratio = "—" if r["ratio_to_bound"] is None else f"{r['ratio_to_bound']:.3g}"
        L.append(f"| {r['controller']} | {r['rate_m_s']:g} | {_length(r['rms_error_m'])} | {ratio} | {shares} |")
    return [*L, ""]
