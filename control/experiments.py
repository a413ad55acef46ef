"""The paper's experiments (Fig. 5-10) as one list of runs, their metrics and the claims table.

``auvdepth figures`` (:func:`reproduce`) runs every case of :func:`run_list`
through the generated C (:func:`auvdepth.codegen.runner.simulate`), computes
the metrics of :mod:`auvdepth.control.metrics`, draws one PNG per paper figure
(depth response: Fig. 5, 7, 9; state response: Fig. 6, 8, 10) and writes
``results.md`` and ``results.json`` with one row per run and, next to them,
the paper's claims with a verdict computed from the numbers
(:func:`evaluate_claims`).  Nothing here is tuned per row: the controllers run
with the paper's gains (Section 4) and the recorded baseline tuning of
:data:`auvdepth.control.laws.DEFAULT_GAINS`, and every verdict is a fixed
comparison against the tolerances below.

Scenarios (seed-notes.md, "Specified" and "Left open"):

- Fig. 5-6: constant depth.  The paper gives no value; 20 m is used (the first
  level of its Fig. 9 reference, the ``constant`` preset).  A 5 m case
  (``fig05b``/``fig06b``) is added because the convergence time depends on
  the depth: the surge speed builds up from rest.
- Fig. 7-8: the composite reference (ramps and cosine).
- Fig. 9-10: the ``uncertain`` reference with the controller's f_q and g_q off
  by 35 % in opposite directions (f_q x 1.35, g_q x 0.65, the ``--uncertainty
  0.35`` shorthand of ``auvdepth sim``): at an equilibrium f_q + g_q x_G = 0,
  so scaling both by the same factor leaves x_G, and the steady state,
  unchanged (a supplementary run without a figure checks this).
- ``fig09b``/``fig10b``: the same reference with the nominal model and a
  constant unmodelled pitch torque on the plant, the disturbance the NDO
  (eq. 14) is built for.
"""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib

import numpy as np

from ..files import output_folder
from . import laws, tuning
from . import reference as reference_mod
from .metrics import METRIC_NAMES, compute_metrics
from .simulate import SimSettings, uncertainty_scales

#: Controllers of every figure: the proposed law with and without the NDO, then the baselines.
FIGURE_CONTROLLERS = tuple(c for c in laws.CONTROLLERS if c != laws.RATE_LAW)   # the paper reproduction
BASELINES = ("los-pid", "pid")
PROPOSED = ("backstepping-ndo", "backstepping")
CONTROLLER_LABELS = {"backstepping-ndo": "backstepping + NDO (proposed)",
                     "backstepping": "backstepping without NDO",
                     "los-pid": "LOS + PID (baseline, Tran et al. 2019 style)",
                     "pid": "cascaded PID (baseline)"}

#: Model error of Fig. 9-10: the controller's f_q x (1 + F), g_q x (1 - F).
MODEL_ERROR = 0.35
#: Constant unmodelled pitch moment of the disturbance case, N m.
PITCH_TORQUE_NM = 1.0
#: Second constant depth (the seed notes' 17-20 s settling case), m.
SHALLOW_DEPTH_M = 5.0

# Tolerances of the claim verdicts (fixed in advance; see results.md).
#: "No overshoot": overshoot below this, m.
OVERSHOOT_TOL_M = 0.01
#: "Convergence in about 20 s": settling time within this of 20 s.
CONVERGENCE_PAPER_S = 20.0
CONVERGENCE_TOL_S = 5.0
#: Assumption 3: |theta| < 70 deg.
PITCH_LIMIT_DEG = 70.0
#: "Roll bounded near zero": max |phi| below this, deg.
ROLL_BOUND_DEG = 10.0
#: "Ramps and cosine tracked": RMS error after the transient below this (the settling band), m,
#: and below every baseline's on the same scenario.
TRACK_RMS_M = 0.1
#: "The NDO removes the steady-state error": at least this factor smaller with the NDO than without.
NDO_FACTOR = 10.0


@dataclasses.dataclass(frozen=True)
class Scenario:
    """One paper figure pair (or a supplementary case).

    Attributes
    ----------
    key : str
        Identifier, used in run ids and file names.
    title : str
        Human-readable scenario.
    figs : tuple of int or None
        The paper's (depth, state) figure numbers it reproduces, e.g. ``(5, 6)``;
        None for a supplementary run.
    variant : str
        What distinguishes it from the paper's case (e.g. ``"5 m"``), or empty.
    reference : Reference
    t_final, t_final_quick : float
        Final time of the full and of the ``--quick`` run, s.
    fq_scale, gq_scale : float
        Controller model error (factors on f_q, g_q).
    pitch_torque : float
        Unmodelled pitch moment on the plant, N m.
    controllers : tuple of str
    depth_png, states_png : str or None
        File names of the depth and state figures (None: no figure).
    kind : str
        ``constant`` (a constant depth) or ``tracking``.
    """

    key: str
    title: str
    figs: tuple | None
    variant: str
    reference: reference_mod.Reference
    t_final: float
    t_final_quick: float
    fq_scale: float = 1.0
    gq_scale: float = 1.0
    pitch_torque: float = 0.0
    controllers: tuple = FIGURE_CONTROLLERS
    depth_png: str | None = None
    states_png: str | None = None
    kind: str = "tracking"

    @property
    def paper(self) -> str:
        """The paper's figures, e.g. ``Fig. 5-6`` or ``Fig. 9-10 (pitch torque)``; ``-`` if none."""
        if self.figs is None:
            return "-"
        return f"Fig. {self.figs[0]}-{self.figs[1]}" + (f" ({self.variant})" if self.variant else "")

    @property
    def disturbed(self) -> bool:
        """True with a model error or an unmodelled torque."""
        return (self.fq_scale, self.gq_scale) != (1.0, 1.0) or self.pitch_torque != 0.0

    def condition(self, controller: str | None = None) -> str:
        """Model error / disturbance, as text.

        Parameters
        ----------
        controller : str, optional
            With a baseline, the model error is marked as unused (the baselines
            do not use f_q, g_q).

        Returns
        -------
        str
        """
        parts = []
        if (self.fq_scale, self.gq_scale) != (1.0, 1.0):
            unused = controller is not None and laws.family(controller) != "backstepping"
            parts.append(f"controller's f_q x {self.fq_scale:g}, g_q x {self.gq_scale:g}"
                         + (" (not used by this law)" if unused else ""))
        if self.pitch_torque:
            parts.append(f"unmodelled pitch torque {self.pitch_torque:g} N m")
        return "; ".join(parts) or "none (nominal model)"


@dataclasses.dataclass(frozen=True)
class Run:
    """One simulation of the experiment list.

    Attributes
    ----------
    id : str
        ``<scenario key>/<controller>``.
    scenario : Scenario
    controller : str
    settings : SimSettings
    """

    id: str
    scenario: Scenario
    controller: str
    settings: SimSettings


@dataclasses.dataclass
class Outcome:
    """A run, its result and its metrics.

    Attributes
    ----------
    run : Run
    result : SimResult
    metrics : dict
        :data:`auvdepth.control.metrics.METRIC_NAMES` plus ``surge_90_s`` (time u
        first reaches 90 % of its final value, s) and ``failure`` (text or None).
    """

    run: Run
    result: object
    metrics: dict


def scenarios() -> list[Scenario]:
    """The scenarios of the paper's Fig. 5-10 and the supplementary cases.

    Returns
    -------
    list of Scenario
        In figure order; see the module docstring for the choices.
    """
    f = MODEL_ERROR
    fq, gq = uncertainty_scales(f)
    return [
        Scenario("constant_20m", "constant depth 20 m", (5, 6), "", reference_mod.PRESETS["constant"](),
                 reference_mod.PRESET_T_FINAL["constant"], 70.0, depth_png="fig05_depth_constant_20m.png",
                 states_png="fig06_states_constant_20m.png", kind="constant"),
        Scenario("constant_5m", f"constant depth {SHALLOW_DEPTH_M:g} m", (5, 6), f"{SHALLOW_DEPTH_M:g} m",
                 reference_mod.constant(SHALLOW_DEPTH_M, f"constant {SHALLOW_DEPTH_M:g} m"),
                 reference_mod.PRESET_T_FINAL["constant"], 70.0, depth_png="fig05b_depth_constant_5m.png",
                 states_png="fig06b_states_constant_5m.png", kind="constant"),
        Scenario("composite", "composite reference (ramps, cosine)", (7, 8), "", reference_mod.composite(),
                 reference_mod.PRESET_T_FINAL["composite"], 150.0, depth_png="fig07_depth_composite.png",
                 states_png="fig08_states_composite.png"),
        Scenario("uncertain_model_error", f"uncertain reference, model error ±{100 * f:g} %", (9, 10), "",
                 reference_mod.uncertain(), reference_mod.PRESET_T_FINAL["uncertain"], 150.0,
                 fq_scale=fq, gq_scale=gq, depth_png="fig09_depth_uncertain_model_error.png",
                 states_png="fig10_states_uncertain_model_error.png"),
        Scenario("uncertain_pitch_torque", "uncertain reference, disturbance",
                 (9, 10), "pitch torque", reference_mod.uncertain(), reference_mod.PRESET_T_FINAL["uncertain"],
                 150.0, pitch_torque=PITCH_TORQUE_NM, depth_png="fig09b_depth_uncertain_pitch_torque.png",
                 states_png="fig10b_states_uncertain_pitch_torque.png"),
        Scenario("uncertain_same_direction", f"uncertain reference, f_q and g_q both x {fq:g}",
                 None, "", reference_mod.uncertain(),
                 reference_mod.PRESET_T_FINAL["uncertain"], 150.0, fq_scale=fq, gq_scale=fq,
                 controllers=("backstepping",)),
    ]


def run_list(quick: bool = False, ideal_actuator: bool = False, dt: float = 0.01) -> list[Run]:
    """Every run of the experiments.

    Parameters
    ----------
    quick : bool
        Use the shorter final times (for tests).
    ideal_actuator : bool
        Instantaneous counterweight (the paper's) instead of the vehicle file's shifter speed.
    dt : float
        Control period and RK4 step, s.

    Returns
    -------
    list of Run
    """
    runs = []
    for sc in scenarios():
        for c in sc.controllers:
            s = SimSettings(controller=c, dt=dt, t_final=sc.t_final_quick if quick else sc.t_final,
                            fq_scale=sc.fq_scale, gq_scale=sc.gq_scale, pitch_torque=sc.pitch_torque,
                            ideal_actuator=ideal_actuator)
            runs.append(Run(f"{sc.key}/{c}", sc, c, s))
    return runs


def run_metrics(result) -> dict:
    """Metrics of one run: :func:`compute_metrics` plus ``surge_90_s`` and ``failure``.

    Parameters
    ----------
    result : SimResult

    Returns
    -------
    dict
    """
    m = compute_metrics(result)
    u = result.col("u")
    reached = np.nonzero(u >= 0.9 * u[-1])[0] if len(u) and u[-1] > 0 else []
    m["surge_90_s"] = float(result.t[reached[0]]) if len(reached) else None
    m["failure"] = result.failure_message()
    return m


def run_all(vehicle, runs, simulate=None) -> list[Outcome]:
    """Simulate every run and compute its metrics.

    Parameters
    ----------
    vehicle : Vehicle
    runs : list of Run
    simulate : callable, optional
        ``simulate(vehicle, ref, settings) -> SimResult``; default the generated C
        (:func:`auvdepth.codegen.runner.simulate`).

    Returns
    -------
    list of Outcome
    """
    if simulate is None:
        from ..codegen.runner import simulate
    out = []
    for r in runs:
        res = simulate(vehicle, r.scenario.reference, r.settings)
        out.append(Outcome(r, res, run_metrics(res)))
    return out


# --------------------------------------------------------------------------- claims


def _fmt(v, unit="", digits=3):
    if v is None:
        return "n/a"
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return f"{v:.{digits}g}{(' ' + unit) if unit else ''}"


def _verdict(claim, statement, run_id, measured, holds, why=""):
    return {"claim": claim, "statement": statement, "run": run_id, "measured": measured,
            "holds": bool(holds), "verdict": "holds" if holds else f"differs: {why}"}


def _failed(claim, statement, run_id, m):
    return _verdict(claim, statement, run_id, "run stopped", False, m["failure"])


def claim_no_overshoot(run_id, m, baselines=None):
    """Verdict on "no overshoot for a constant depth" (Fig. 5).

    Parameters
    ----------
    run_id : str
    m : dict
        Metrics of the run (keys of :func:`run_metrics`).
    baselines : dict, optional
        Metrics of the baselines on the same scenario, by controller (shown for comparison).

    Returns
    -------
    dict
        ``claim, statement, run, measured, holds, verdict``; holds when
        ``overshoot_m`` < :data:`OVERSHOOT_TOL_M`.
    """
    st = "no overshoot at a constant depth (Fig. 5)"
    if m.get("failure"):
        return _failed("no_overshoot", st, run_id, m)
    ov = m["overshoot_m"]
    meas = f"overshoot {_fmt(ov, 'm')}"
    if baselines:
        meas += " (" + ", ".join(f"{c}: {_fmt(b['overshoot_m'], 'm')}" for c, b in baselines.items()) + ")"
    return _verdict("no_overshoot", st, run_id, meas, ov < OVERSHOOT_TOL_M,
                    f"overshoot {_fmt(ov, 'm')} >= {OVERSHOOT_TOL_M:g} m")


def claim_convergence(run_id, m):
    """Verdict on "convergence in about 20 s" for a constant depth (Fig. 5).

    Parameters
    ----------
    run_id : str
    m : dict
        Metrics of the run.

    Returns
    -------
    dict
        Holds when the settling time (0.1 m band) is within
        :data:`CONVERGENCE_TOL_S` of :data:`CONVERGENCE_PAPER_S`.
    """
    st = f"converges in about {CONVERGENCE_PAPER_S:g} s (Fig. 5)"
    if m.get("failure"):
        return _failed("convergence", st, run_id, m)
    ts = m["settling_time_s"]
    surge = m.get("surge_90_s")
    note = f"; u reaches 90 % of its final value at t = {_fmt(surge, 's')}" if surge is not None else ""
    meas = f"settling time {_fmt(ts, 's')}{note}"
    if ts is None:
        return _verdict("convergence", st, run_id, meas, False, "does not settle in the 0.1 m band by the end")
    holds = abs(ts - CONVERGENCE_PAPER_S) <= CONVERGENCE_TOL_S
    why = (f"settles in {_fmt(ts, 's')}, {'slower' if ts > CONVERGENCE_PAPER_S else 'faster'} than "
           f"{CONVERGENCE_PAPER_S:g} ± {CONVERGENCE_TOL_S:g} s")
    return _verdict("convergence", st, run_id, meas, holds, why)


def claim_faster_than_baselines(run_id, m, baselines):
    """Verdict on "faster convergence than the comparison controller" at a constant depth (Section 4.1.1).

    Parameters
    ----------
    run_id : str
    m : dict
        Metrics of the proposed law's run.
    baselines : dict
        Metrics of the baselines on the same scenario, by controller.

    Returns
    -------
    dict
        Holds when the settling time is below every baseline's.
    """
    st = "converges faster than the comparison controller (Section 4.1.1, Fig. 5)"
    if m.get("failure"):
        return _failed("faster", st, run_id, m)
    ts = m["settling_time_s"]
    others = {c: b["settling_time_s"] for c, b in baselines.items()}
    meas = f"settling time {_fmt(ts, 's')}; " + "; ".join(f"{c}: {_fmt(v, 's')}" for c, v in others.items())
    if ts is None:
        return _verdict("faster", st, run_id, meas, False, "does not settle")
    slower = [c for c, v in others.items() if v is not None and v <= ts]
    return _verdict("faster", st, run_id, meas, not slower,
                    f"{', '.join(slower)} settle{'s' if len(slower) == 1 else ''} as fast or faster")


def _claim_max_below(claim, statement, run_id, m, key, label, bound):
    """Verdict that the run's metric ``key`` (a maximum, in degrees) stays below ``bound``."""
    if m.get("failure"):
        return _failed(claim, statement, run_id, m)
    v = m[key]
    text = f"max {label} {_fmt(v, 'deg')}"
    return _verdict(claim, statement, run_id, text, v < bound, text)


def claim_pitch(run_id, m):
    """Verdict on "|theta| stays below 70 deg" (Fig. 6, Assumption 3).

    Parameters
    ----------
    run_id : str
    m : dict

    Returns
    -------
    dict
        Holds when ``max_abs_pitch_deg`` < :data:`PITCH_LIMIT_DEG`.
    """
    return _claim_max_below("pitch", f"|θ| < {PITCH_LIMIT_DEG:g}° (Fig. 6, Assumption 3)", run_id, m,
                            "max_abs_pitch_deg", "|θ|", PITCH_LIMIT_DEG)


def claim_roll(run_id, m):
    """Verdict on "roll bounded near zero despite the propeller torque" (Fig. 6, 8).

    Parameters
    ----------
    run_id : str
    m : dict

    Returns
    -------
    dict
        Holds when ``max_abs_roll_deg`` < :data:`ROLL_BOUND_DEG`.
    """
    return _claim_max_below("roll", f"roll bounded near zero (|φ| < {ROLL_BOUND_DEG:g}°) despite the propeller "
                            f"torque (Fig. 6, 8)", run_id, m, "max_abs_roll_deg", "|φ|", ROLL_BOUND_DEG)


def claim_tracking(run_id, m, baselines):
    """Verdict on "the backstepping law tracks ramps and the cosine where classical designs lag" (Fig. 7).

    Parameters
    ----------
    run_id : str
    m : dict
        Metrics of the backstepping run.
    baselines : dict
        Metrics of the baselines on the same scenario, by controller.

    Returns
    -------
    dict
        Holds when the RMS error after the transient is below :data:`TRACK_RMS_M`
        and below every baseline's.
    """
    st = "tracks ramps and cosine where the classical pitch-loop designs lag (Fig. 7)"
    if m.get("failure"):
        return _failed("tracking", st, run_id, m)
    rms = m["rms_error_m"]
    others = {c: b["rms_error_m"] for c, b in baselines.items()}
    meas = f"RMS e after 60 s {_fmt(rms, 'm')}" + ("".join(f"; {c}: {_fmt(v, 'm')}" for c, v in others.items()))
    if rms is None:
        return _verdict("tracking", st, run_id, meas, False, "the run is shorter than the transient window")
    worse = [c for c, v in others.items() if v is not None and v <= rms]
    why = []
    if rms >= TRACK_RMS_M:
        why.append(f"RMS {_fmt(rms, 'm')} >= {TRACK_RMS_M:g} m")
    if worse:
        why.append(f"not better than {', '.join(worse)}")
    return _verdict("tracking", st, run_id, meas, not why, "; ".join(why))


def claim_ndo(run_id, m_ndo, m_no):
    """Verdict on "without the NDO a small steady-state error remains; with it, it goes away" (Fig. 9).

    Parameters
    ----------
    run_id : str
        Id of the run with the NDO.
    m_ndo, m_no : dict
        Metrics with and without the NDO on the same scenario.

    Returns
    -------
    dict
        Holds when |steady-state error| with the NDO is at least
        :data:`NDO_FACTOR` times smaller than without.
    """
    st = "without the NDO a small steady-state error remains; the NDO removes it (Fig. 9)"
    for m in (m_ndo, m_no):
        if m.get("failure"):
            return _failed("ndo", st, run_id, m)
    a, b = abs(m_ndo["steady_state_error_m"]), abs(m_no["steady_state_error_m"])
    meas = (f"steady-state e with NDO {_fmt(m_ndo['steady_state_error_m'], 'm')}, "
            f"without {_fmt(m_no['steady_state_error_m'], 'm')}")
    ratio = b / a if a > 0 else math.inf
    if ratio >= NDO_FACTOR:
        return _verdict("ndo", st, run_id, meas + f" ({_fmt(ratio)}x smaller)", True)
    if ratio > 1:
        why = f"the NDO reduces it only {_fmt(ratio)}-fold (criterion: {NDO_FACTOR:g}-fold)"
    else:
        why = "the NDO does not reduce it"
    return _verdict("ndo", st, run_id, meas, False, why)


def evaluate_claims(outcomes) -> list[dict]:
    """Every claim verdict that the runs allow.

    Parameters
    ----------
    outcomes : list of Outcome

    Returns
    -------
    list of dict
        See the ``claim_*`` functions: constant-depth claims (overshoot,
        convergence) on the constant scenarios, pitch and roll on every run of
        the proposed law, tracking on the tracking scenarios (against the
        baselines of the same scenario), NDO on the scenarios with a model error
        or disturbance that have both backstepping runs.
    """
    by_sc: dict[str, dict[str, Outcome]] = {}
    for o in outcomes:
        by_sc.setdefault(o.run.scenario.key, {})[o.run.controller] = o
    claims = []
    for key, runs in by_sc.items():
        sc = next(iter(runs.values())).run.scenario
        base = {c: runs[c].metrics for c in BASELINES if c in runs}
        for c in PROPOSED:
            if c not in runs:
                continue
            o = runs[c]
            if sc.kind == "constant":
                claims.append(claim_no_overshoot(o.run.id, o.metrics, base))
                claims.append(claim_convergence(o.run.id, o.metrics))
                if base:
                    claims.append(claim_faster_than_baselines(o.run.id, o.metrics, base))
            elif base:
                claims.append(claim_tracking(o.run.id, o.metrics, base))
            claims.append(claim_pitch(o.run.id, o.metrics))
            claims.append(claim_roll(o.run.id, o.metrics))
        if sc.disturbed and all(c in runs for c in PROPOSED):
            claims.append(claim_ndo(runs["backstepping-ndo"].run.id, runs["backstepping-ndo"].metrics,
                                    runs["backstepping"].metrics))
    order = list(CLAIM_TITLES)
    return sorted(claims, key=lambda c: order.index(c["claim"]))            # stable: runs stay in order


# --------------------------------------------------------------------------- report

#: Metric columns of the results table: (key, header).
TABLE_COLUMNS = (("settling_time_s", "settling [s]"), ("overshoot_m", "overshoot [m]"),
                 ("rms_error_m", "RMS e, t≥60 s [m]"), ("max_abs_error_m", "max abs e, t≥60 s [m]"),
                 ("steady_state_error_m", "steady-state e [m]"), ("max_abs_pitch_deg", "max abs θ [deg]"),
                 ("max_abs_roll_deg", "max abs φ [deg]"), ("saturation_time_s", "saturated [s]"))
CLAIM_TITLES = {"no_overshoot": "No overshoot (constant depth)", "convergence": "≈20 s convergence (constant depth)",
                "faster": "Faster than the comparison controller (constant depth)",
                 "pitch": "|θ| < 70°", "roll": "Roll bounded", "tracking": "Ramps and cosine tracked",
                 "ndo": "NDO removes the steady-state error"}


def _vehicle_rows(vehicle):
    p, d = vehicle.params, vehicle.derived()
    return [("mass m (eq. 8)", f"{d['m']:.4g} kg (counterweight m_m {p['m_m']:g} kg)"),
            ("counterweight travel", f"[{p['x_m_min']:g}, {p['x_m_max']:g}] m"),
            ("counterweight speed (vehicle file)", f"{p['x_m_rate_max']:g} m/s"),
            ("U0, n0", f"{p['U0']:g} m/s, {p['n0']:g} rev/s"),
            ("propeller torque at n0", f"{d['K_prop_n0']:.4g} N m"),
            ("y_G, z_G (eq. 7)", f"{1000 * d['y_G']:.4g} mm, {1000 * d['z_G']:.4g} mm"),
            ("I_yy, M_qdot", f"{p['I_yy']:g} kg m², {p['M_qdot']:g} kg m²"),
            ("Z_uwl, Z_uwf, M_uwl, M_uwf", f"{p['Z_uwl']:g}, {p['Z_uwf']:g} kg/m; {p['M_uwl']:g}, {p['M_uwf']:g} kg"),
            ("B - W", f"{d['B'] - d['W']:.3g} N")]


def _source_name(vehicle):
    """The vehicle file as a user would name it: the packaged default by its package path."""
    from ..model.parameters import default_vehicle_path
    if vehicle.source.resolve() == default_vehicle_path().resolve():
        return "model/vehicles/" + vehicle.source.name + " (packaged default)"
    return str(vehicle.source)


def _gains_text():
    return "; ".join(f"{fam}: " + ", ".join(f"{k} = {v:g}" for k, v in laws.DEFAULT_GAINS[fam].items())
                     for fam in laws.GAIN_NAMES)


def results_dict(vehicle, outcomes, claims, quick=False) -> dict:
    """Everything ``results.json`` holds.

    Parameters
    ----------
    vehicle : Vehicle
    outcomes : list of Outcome
    claims : list of dict
    quick : bool

    Returns
    -------
    dict
        ``vehicle``, ``choices``, ``runs`` (id, scenario, controller, condition,
        settings, metrics, figure files) and ``claims``.
    """
    runs = []
    for o in outcomes:
        s = o.run.settings
        runs.append({"id": o.run.id, "scenario": o.run.scenario.key, "paper": o.run.scenario.paper,
                     "controller": o.run.controller, "condition": o.run.scenario.condition(o.run.controller),
                     "settings": {k: getattr(s, k) for k in ("controller", "dt", "t_final", "substeps",
                                                              "fq_scale", "gq_scale", "pitch_torque",
                                                              "ideal_actuator", "x_m_rate_max")},
                     "reference_rows": [list(r) for r in o.run.scenario.reference.rows],
                     "metrics": {k: o.metrics[k] for k in METRIC_NAMES + ("surge_90_s", "failure")},
                     "figures": [f for f in (o.run.scenario.depth_png, o.run.scenario.states_png) if f]})
    s0 = outcomes[0].run.settings if outcomes else SimSettings()
    return {"vehicle": {"name": vehicle.name, "source": _source_name(vehicle), **_vehicle_dict(vehicle)},
            "choices": {"quick": quick, "dt_s": s0.dt, "substeps": s0.substeps,
                        "ideal_actuator": s0.ideal_actuator, "model_error": MODEL_ERROR,
                        "pitch_torque_nm": PITCH_TORQUE_NM, "constant_depths_m": [reference_mod.CONSTANT_DEPTH_M, SHALLOW_DEPTH_M],
                        "gains": laws.DEFAULT_GAINS,
                        "tolerances": {"overshoot_m": OVERSHOOT_TOL_M, "convergence_s": CONVERGENCE_PAPER_S,
                                       "convergence_tol_s": CONVERGENCE_TOL_S, "pitch_deg": PITCH_LIMIT_DEG,
                                       "roll_deg": ROLL_BOUND_DEG, "track_rms_m": TRACK_RMS_M,
                                       "ndo_factor": NDO_FACTOR}},
            "runs": runs, "claims": claims}


def _vehicle_dict(vehicle):
    p, d = vehicle.params, vehicle.derived()
    keys = ("m_m", "x_m_min", "x_m_max", "x_m_rate_max", "U0", "n0", "I_yy", "M_qdot", "Z_uwl")
    return {**{k: p[k] for k in keys}, "m": d["m"], "y_G": d["y_G"], "z_G": d["z_G"], "K_prop_n0": d["K_prop_n0"]}


def _row(cells) -> str:
    """One Markdown table row; a ``|`` inside a cell is escaped."""
    return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"


def results_markdown(vehicle, outcomes, claims, quick=False) -> str:
    """The text of ``results.md``: choices, the metrics of every run, the claims.

    Parameters
    ----------
    vehicle : Vehicle
    outcomes : list of Outcome
    claims : list of dict
    quick : bool

    Returns
    -------
    str
    """
    s0 = outcomes[0].run.settings if outcomes else SimSettings()
    scs = list(dict.fromkeys(o.run.scenario for o in outcomes))
    first = {}
    for o in outcomes:
        first.setdefault(o.run.scenario.key, o.run.settings.t_final)
    t_finals = ", ".join(f"{k} {v:g} s" for k, v in first.items())
    actuator = ("ideal (instantaneous, the paper's assumption)" if s0.ideal_actuator else
                f"the vehicle file's shifter speed {vehicle['x_m_rate_max']:g} m/s and travel "
                f"[{vehicle['x_m_min']:g}, {vehicle['x_m_max']:g}] m (the paper assumes an ideal actuator)")
    f = MODEL_ERROR
    fq, gq = uncertainty_scales(f)
    L = ["# Reproduction of the paper's Fig. 5-10 (`auvdepth figures`)", ""]
    if quick:
        L += ["**Quick mode (`--quick`): shortened final times; numbers are not those of the full runs.**", ""]
    L += ["## Vehicle and choices", "",
          f"Vehicle: {vehicle.name} (`{_source_name(vehicle)}`).", "",
          "| parameter | value |", "|---|---|"]
    L += [_row(kv) for kv in _vehicle_rows(vehicle)]
    L += ["",
          f"- Constant depth of Fig. 5-6: the paper gives no value; **{reference_mod.CONSTANT_DEPTH_M:g} m** is used (the first level of its "
          f"Fig. 9 reference). A {SHALLOW_DEPTH_M:g} m case is added (fig05b/fig06b): the convergence time "
          f"depends on the depth, since the vehicle starts at rest (initial state all zero, paper Section 4) "
          f"and the pitch, hence the descent rate, is bounded by the counterweight travel.",
          f"- Final times: {t_finals}.",
          f"- dt = {s0.dt:g} s (control period and RK4 step, {s0.substeps} sub-step(s)); runs in generated C "
          f"(`auvdepth.codegen.runner.simulate`).",
          f"- Counterweight actuator: {actuator}.",
          f"- Gains (none tuned for these figures): {_gains_text()}. Backstepping: the paper's Section 4. "
          f"The baselines are this project's reconstructions (the paper's comparison controller, Tran et al. "
          f"2019, is not given in closed form), tuned once by `auvdepth tune` on the constant-depth case "
          f"({tuning.TUNING_DEPTH_M:g} m, cost: integral |e| dt + {tuning.OVERSHOOT_WEIGHT_S:g} s x overshoot) "
          f"and then used unchanged everywhere.",
          f"- Model error (Fig. 9-10): the controller's f_q x {fq:g} and g_q x {gq:g} (the `--uncertainty "
          f"{f:g}` shorthand of `auvdepth sim`); the plant is nominal. Opposite directions because at an "
          f"equilibrium f_q + g_q x_G = 0, so scaling both by the same factor gives the same x_G and no "
          f"steady-state error; the supplementary run `uncertain_same_direction/backstepping` (both x {fq:g}, "
          f"no NDO, no figure) checks this. The baselines do not use f_q, g_q, so the model error does not "
          f"affect them.",
          f"- Disturbance case (fig09b/fig10b): the nominal controller model and a constant unmodelled pitch "
          f"torque of {PITCH_TORQUE_NM:g} N m on the plant (the lumped disturbance d of eq. 13 that the NDO, "
          f"eq. 14, estimates). It is run alone, not on top of the model error, so that the two effects are "
          f"not mixed.",
          "- Metrics (`auvdepth.control.metrics`): settling time = last exit from the 0.1 m band; overshoot = "
          "passing the target in the first reference segment; RMS and max |e| for t >= 60 s; steady-state e = "
          "mean of e over the last 10 % of the run; saturated = time the counterweight command was clipped by "
          "the travel or speed limit.",
          f"- Claim tolerances (fixed in advance): overshoot < {OVERSHOOT_TOL_M:g} m; convergence within "
          f"{CONVERGENCE_TOL_S:g} s of {CONVERGENCE_PAPER_S:g} s; |θ| < {PITCH_LIMIT_DEG:g}°; |φ| < "
          f"{ROLL_BOUND_DEG:g}°; tracking: RMS e after 60 s < {TRACK_RMS_M:g} m and below every baseline's; "
          f"NDO: |steady-state e| at least {NDO_FACTOR:g}x smaller with the NDO than without.", ""]
    L += ["## Figures", "", "| file | paper | scenario | shows |", "|---|---|---|---|"]
    for sc in scs:
        if sc.figs is None:
            continue
        extra = f" ({sc.variant})" if sc.variant else ""
        if sc.depth_png:
            L.append(f"| {sc.depth_png} | Fig. {sc.figs[0]} depth response{extra} | {sc.title} | "
                     f"depth vs desired, depth error, zooms of the error (t ≥ 60 s; second half of the run "
                     f"with the steady-state window) |")
        if sc.states_png:
            L.append(f"| {sc.states_png} | Fig. {sc.figs[1]} state response{extra} | {sc.title} | "
                     f"φ, θ, ψ, u, v, w, p, q, r; counterweight command and position; d vs d̂ (NDO runs) |")
    L += ["", "## Metrics of every run", ""]
    L.append(_row(["run", "paper", "controller", "model error / disturbance"]
                  + [h for _, h in TABLE_COLUMNS] + ["failure"]))
    L.append("|---" * (5 + len(TABLE_COLUMNS)) + "|")
    for o in outcomes:
        m = o.metrics
        L.append(_row([o.run.id, o.run.scenario.paper, o.run.controller, o.run.scenario.condition(o.run.controller)]
                      + [_fmt(m[k], digits=4) for k, _ in TABLE_COLUMNS] + [m["failure"] or "-"]))
    L += ["", "## Paper's claims vs this project", "",
          "Verdicts are computed from the numbers above by `auvdepth.control.experiments.evaluate_claims` "
          "with the tolerances listed under the choices; the claims about a constant depth are checked on the "
          "constant-depth runs, tracking on the tracking scenarios against the baselines of the same scenario, "
          "the NDO claim on each scenario with a model error or disturbance (with vs without the NDO).", "",
          _row(["claim", "paper says", "holds in", "differs in"]), "|---|---|---|---|"]
    for key, title in CLAIM_TITLES.items():
        group = [c for c in claims if c["claim"] == key]
        if not group:
            continue
        held = [c["run"] for c in group if c["holds"]]
        diff = [c["run"] for c in group if not c["holds"]]
        L.append(_row([title, group[0]["statement"], f"{len(held)} of {len(group)} runs",
                       ", ".join(diff) or "-"]))
    L += ["", _row(["claim", "run", "this project", "verdict"]), "|---|---|---|---|"]
    for c in claims:
        L.append(_row([CLAIM_TITLES.get(c["claim"], c["claim"]), c["run"], c["measured"],
                       "**holds**" if c["holds"] else c["verdict"]]))
    n_hold = sum(c["holds"] for c in claims)
    L += ["", f"{n_hold} of {len(claims)} verdicts hold, {len(claims) - n_hold} differ.", ""]
    return "\n".join(L)


# --------------------------------------------------------------------------- figures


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
    from .plots import plot_depth_response, plot_state_response
    files = []
    for sc in dict.fromkeys(o.run.scenario for o in outcomes):
        group = [o for o in outcomes if o.run.scenario is sc]
        results = [o.result for o in group]
        labels = [CONTROLLER_LABELS.get(o.run.controller, o.run.controller) for o in group]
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


def reproduce(vehicle, out, quick: bool = False, ideal_actuator: bool = False, simulate=None) -> Report:
    """Run every experiment, draw the figures, write ``results.md`` and ``results.json``.

    Parameters
    ----------
    vehicle : Vehicle
    out : str or pathlib.Path
        Output folder (created).
    quick : bool
        Shorter final times (tests).
    ideal_actuator : bool
        Paper's instantaneous counterweight.
    simulate : callable, optional
        Backend (default: generated C).

    Returns
    -------
    Report

    Raises
    ------
    InputError
        If ``out`` exists and is not a folder, or cannot be created.
    """
    out = output_folder(out)
    outcomes = run_all(vehicle, run_list(quick=quick, ideal_actuator=ideal_actuator), simulate)
    claims = evaluate_claims(outcomes)
    files = make_figures(out, outcomes, vehicle)
    md = results_markdown(vehicle, outcomes, claims, quick)
    res = results_dict(vehicle, outcomes, claims, quick)
    (out / "results.md").write_text(md)
    (out / "results.json").write_text(json.dumps(res, indent=2, default=float) + "\n")
    files += [out / "results.md", out / "results.json"]
    return Report(files, md, res, outcomes)
