"""``auvdepth figures``: run every experiment, draw the paper's figures, write the report."""

from __future__ import annotations

import dataclasses
import pathlib

import numpy as np

from ....control.registry import LAWS
from ....files import atomic_write_json, atomic_write_text, publish_folder
from ...simulation.metrics import compute_metrics, shifter_rate
from ...simulation.provenance import run_record
from ...simulation.simulate import simulate
from ..optimal.bound_study import BOUND_PNG, bound_study_dict, bound_study_markdown, plot_bound_study, run_bound_study
from ..robustness.robustness import run_robustness, write_robustness
from . import claims_extra
from .claims import evaluate_claims
from .plots import plot_depth_response, plot_state_response
from .region_sweep import region_sweep_markdown, run_region_sweep
from .report import results_dict, results_markdown, source_name
from .scenarios import Outcome, run_list, scenarios
from .shifter_study import SERIES_PNG, SPEED_PNG, plot_series, plot_speed_study, run_study, study_dict, study_markdown


def run_metrics(result, rate: float | None = None) -> dict:
    """Metrics of one run: :func:`compute_metrics` plus ``surge_90_s`` and ``failure``.

    Parameters
    ----------
    result : SimResult
    rate : float, optional
        The shifter's speed limit, m/s (for the at-rate fraction; default the run's own, if it names one).

    Returns
    -------
    dict
    """
    m = compute_metrics(result, rate=rate)
    u = result.col("u")
    reached = np.nonzero(u >= 0.9 * u[-1])[0] if len(u) and u[-1] > 0 else []
    m["surge_90_s"] = float(result.t[reached[0]]) if len(reached) else None
    m["failure"] = result.failure_message()
    return m


def run_all(vehicle, runs, backend: str = "generated", progress=None) -> list[Outcome]:
    """Simulate every run and compute its metrics.

    Parameters
    ----------
    vehicle : Vehicle
    runs : list of Run
    backend : {"generated", "interpreted"}
        As :func:`auvdepth.scripts.simulation.simulate.simulate`.
    progress : callable, optional
        ``progress(message)`` before each run.

    Returns
    -------
    list of Outcome
    """
    out = []
    for i, r in enumerate(runs):
        if progress:
            progress(f"run {i + 1} of {len(runs)}: {r.id}")
        res = simulate(vehicle, r.scenario.reference, r.settings, backend=backend)
        rate = None if res.settings.ideal_actuator else (shifter_rate(res.settings) or vehicle["x_m_rate_max"])
        out.append(Outcome(r, res, run_metrics(res, rate)))
    return out




def run_studies(vehicle, outcomes, quick=False, backend: str = "generated") -> dict:
    """The studies behind the claims that need runs of their own (issue 12).

    Parameters
    ----------
    vehicle : Vehicle
    outcomes : list of Outcome
        The figure runs (the composite backstepping-ndo run gives the roll study).
    quick : bool
        Shorter final times.
    backend : {"generated", "interpreted"}

    Returns
    -------
    dict
        ``u_vs_U0`` (composite), ``counterweight_mass`` (constant 20 m, a sweep of m_m at the same total
        mass) and ``remark3`` (composite), each with the run id it belongs to.
    """
    def sim(v, ref, s):
        return simulate(v, ref, s, backend=backend)
    by_id = {o.run.id: o for o in outcomes}
    sc = {s.key: s for s in scenarios()}
    comp, const = sc["composite"], sc["constant_20m"]
    t_comp = comp.t_final_quick if quick else comp.t_final
    t_const = const.t_final_quick if quick else const.t_final
    out = {"u_vs_U0": {"run": "composite/backstepping-ndo",
                       **claims_extra.study_u_vs_U0(vehicle, comp.reference, sim, t_comp)},
           "counterweight_mass": {"run": "constant_20m/backstepping-ndo", "m_m_file_kg": vehicle["m_m"],
                                  "rows": claims_extra.study_counterweight_mass(vehicle, const.reference, sim, t_const)}}
    o = by_id.get("composite/backstepping-ndo")
    if o is not None and not o.metrics.get("failure"):
        out["remark3"] = {"run": o.run.id, **claims_extra.roll_effect(vehicle, o.result)}
    return out


def make_figures(out, outcomes, vehicle) -> list[pathlib.Path]:
    """One depth and one state PNG per scenario that has figure names.

    Parameters
    ----------
    out : pathlib.Path
        Folder.
    outcomes : list of Outcome
    vehicle : Vehicle
        For the counterweight travel drawn in the state figures.

    Returns
    -------
    list of pathlib.Path
    """
    files = []
    for sc in dict.fromkeys(o.run.scenario for o in outcomes):
        group = [o for o in outcomes if o.run.scenario is sc]
        results = [o.result for o in group]
        labels = [LAWS.get(o.run.controller).label for o in group]
        if sc.figs is None:
            continue
        cond = sc.condition()
        what = sc.title + (f"\n{cond}" if sc.disturbed else "")
        if sc.depth_png:
            files.append(plot_depth_response(results, labels, out / sc.depth_png,
                                             title=f"Fig. {sc.figs[0]} equivalent, depth response: {what}"))
        if sc.states_png:
            files.append(plot_state_response(results, labels, out / sc.states_png,
                                             title=f"Fig. {sc.figs[1]} equivalent, state response: {what}",
                                             travel=(vehicle["x_m_min"], vehicle["x_m_max"])))
    return files


@dataclasses.dataclass
class Report:
    """What :func:`reproduce` wrote.

    Attributes
    ----------
    files : list of pathlib.Path
        PNGs, ``results.md`` and ``results.json``.
    markdown : str
        The text of ``results.md``.
    results : dict
        The content of ``results.json``.
    outcomes : list of Outcome
    """

    files: list
    markdown: str
    results: dict
    outcomes: list


def owned(name: str) -> bool:
    """True for the names a figures set holds (see :func:`auvdepth.files.publish_folder`)."""
    return pathlib.PurePath(name).suffix in SET_SUFFIXES


#: File types of a figures set: a folder holding only these may be replaced by a new set.
SET_SUFFIXES = (".png", ".md", ".json", ".csv")


def reproduce(vehicle, out, *, quick: bool = False, ideal_actuator: bool = False, backend: str = "generated",
              draw: bool = True, progress=None, robustness: bool = False) -> Report:
    """Run every experiment, draw the figures, write ``results.md`` and ``results.json``, as one set.

    Parameters
    ----------
    vehicle : Vehicle
    out : str or pathlib.Path
        Output folder.  The set is written beside it and then replaces it
        whole (:func:`auvdepth.files.publish_folder`): a previous set there
        is never mixed with the new one.
    quick, ideal_actuator : bool
        Shorter final times (tests); the paper's instantaneous counterweight.
    backend : {"generated", "interpreted"}
    draw : bool
        Draw the PNGs (most of the time: ``figures --quick`` skips it).
    progress : callable, optional
        ``progress(message)`` before each stage and each run.
    robustness : bool
        Also run the robustness study under the ``realistic`` environment
        (:mod:`.robustness`; generated batch) and write ``robustness.json``,
        ``.md`` and ``.png``.  ``results.json`` does not depend on it.

    Returns
    -------
    Report

    Raises
    ------
    InputError
        If ``out`` is a file or holds files that are not a figures set.
    """
    out = pathlib.Path(out)
    say = progress or (lambda msg: None)
    with publish_folder(out, owned) as tmp:
        outcomes = run_all(vehicle, run_list(quick=quick, ideal_actuator=ideal_actuator), backend, progress)
        say("running the studies")
        studies = run_studies(vehicle, outcomes, quick, backend)
        claims = evaluate_claims(outcomes, vehicle, studies)
        say("drawing the figures" if draw else "skipping the figures")
        names = [f.name for f in make_figures(tmp, outcomes, vehicle)] if draw else []
        md = results_markdown(vehicle, outcomes, claims, quick, studies)
        res = results_dict(vehicle, outcomes, claims, quick)
        res["studies"] = studies
        # The shifter speeds (issue 10), the optimal-control bounds (23), the region check (22): after, apart.
        for key, what, study in (("shifter_study", "the shifter-speed study", _shifter_study),
                                 ("bound_study", "every law against the recorded bounds", _bound_study),
                                 ("region_sweep", "the certified region's check on 10^7 points per speed", _region_sweep)):
            say(f"running {what}")
            study_names, study_md, res[key] = study(vehicle, tmp, quick, draw)
            names, md = names + study_names, md + "\n" + study_md
        res["provenance"] = provenance(vehicle, outcomes, backend)
        atomic_write_text(tmp / "results.md", md)
        atomic_write_json(tmp / "results.json", res, default=float)
        names += ["results.md", "results.json"]
        if robustness:
            say("running the robustness study under the realistic environment")
            names += [f.name for f in write_robustness(run_robustness(vehicle), tmp)]
    files = [out / n for n in names]
    return Report(files, md, res, outcomes)


def _shifter_study(vehicle, tmp, quick: bool, draw: bool) -> tuple[list, str, dict]:
    """The shifter-speed study: its figures' names (drawn into ``tmp`` when ``draw``), markdown and JSON entry."""
    study = run_study(vehicle, quick=quick)
    names = []
    if draw:
        names = [plot_speed_study(study, tmp / SPEED_PNG).name, plot_series(study, vehicle, tmp / SERIES_PNG).name]
    return names, "\n".join(study_markdown(study)), study_dict(study)


def _bound_study(vehicle, tmp, quick: bool, draw: bool) -> tuple[list, str, dict]:
    """Every law against the recorded bounds: the figure's name (drawn when ``draw``), markdown and JSON entry."""
    study = run_bound_study(vehicle, quick=quick)
    names = [plot_bound_study(study, tmp / BOUND_PNG).name] if draw else []
    return names, "\n".join(bound_study_markdown(study)), bound_study_dict(study)


def _region_sweep(vehicle, tmp, quick: bool, draw: bool) -> tuple[list, str, dict]:
    """The certified region's independent check (issue 22): no figure, its markdown and JSON entry."""
    sweep = run_region_sweep(vehicle, quick)
    return [], "\n".join(region_sweep_markdown(sweep)), sweep


def provenance(vehicle, outcomes, backend: str) -> dict:
    """The ``provenance`` block of ``results.json``: version, vehicle file hash, every run's full settings.

    The vehicle is named as in the report (the packaged default by its package
    path), so the block does not depend on where the package is installed.
    """
    first = run_record(vehicle, outcomes[0].run.scenario.reference, outcomes[0].run.settings, backend)
    veh = dict(first["vehicle"], path=source_name(vehicle))
    return {"auvdepth_version": first["auvdepth_version"], "vehicle": veh, "backend": backend,
            "runs": {o.run.id: {k: v for k, v in run_record(vehicle, o.run.scenario.reference, o.run.settings,
                                                             backend).items()
                                if k in ("settings", "non_default", "resolved")} for o in outcomes}}
