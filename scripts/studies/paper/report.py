"""``results.md`` and ``results.json`` of ``auvdepth figures``: the metrics table, the claims, every choice made."""

from __future__ import annotations

from ....control import los_smc
from ....control import reference as reference_mod
from ....control.gains import DEFAULT_GAINS, RATE_LAW, uncertainty_scales
from ....control.registry import LAWS
from ....model.parameters import default_vehicle_path
from ...simulation.metrics import METRIC_NAMES
from ...simulation.settings import SimSettings
from ..design import tuning
from . import claims_extra
from .claims import (
    CLAIM_TITLES,
    CONVERGENCE_PAPER_S,
    CONVERGENCE_TOL_S,
    NDO_FACTOR,
    OVERSHOOT_TOL_M,
    PITCH_LIMIT_DEG,
    ROLL_BOUND_DEG,
    TRACK_RMS_M,
    format_measured,
)
from .scenarios import COMPARISON, MODEL_ERROR, PITCH_TORQUE_NM, SHALLOW_DEPTH_M

#: Metric columns of the results table: (key, header).
TABLE_COLUMNS = (("settling_time_s", "settling [s]"), ("overshoot_m", "overshoot [m]"),
                 ("rms_error_m", "RMS e, t≥60 s [m]"), ("max_abs_error_m", "max abs e, t≥60 s [m]"),
                 ("steady_state_error_m", "steady-state e [m]"), ("max_abs_pitch_deg", "max abs θ [deg]"),
                 ("max_abs_roll_deg", "max abs φ [deg]"), ("saturation_time_s", "saturated [s]"))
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


def source_name(vehicle):
    """The vehicle file as a user would name it: the packaged default by its package path."""
    if vehicle.source.resolve() == default_vehicle_path().resolve():
        return "model/vehicles/" + vehicle.source.name + " (packaged default)"
    return str(vehicle.source)


#: Gain families of the paper reproduction (the rate-aware law belongs to the shifter-speed study).
PAPER_GAINS = {fam: g for fam, g in DEFAULT_GAINS.items() if fam != RATE_LAW}


def _gains_text():
    return "; ".join(f"{fam}: " + ", ".join(f"{k} = {v:g}" for k, v in PAPER_GAINS[fam].items())
                     for fam in PAPER_GAINS)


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
                     "controller": o.run.controller, "condition": o.run.scenario.condition(o.run.controller, vehicle),
                     "settings": {k: getattr(s, k) for k in ("controller", "dt", "t_final", "substeps",
                                                              "fq_scale", "gq_scale", "pitch_torque",
                                                              "ideal_actuator", "x_m_rate_max")},
                     "reference_rows": [list(r) for r in o.run.scenario.reference.rows],
                     "metrics": {k: o.metrics[k] for k in (*METRIC_NAMES, "surge_90_s", "failure")},
                     "figures": [f for f in (o.run.scenario.depth_png, o.run.scenario.states_png) if f]})
    s0 = outcomes[0].run.settings if outcomes else SimSettings()
    return {"vehicle": {"name": vehicle.name, "source": source_name(vehicle), **_vehicle_dict(vehicle)},
            "choices": {"quick": quick, "dt_s": s0.dt, "substeps": s0.substeps,
                        "ideal_actuator": s0.ideal_actuator, "model_error": MODEL_ERROR,
                        "pitch_torque_nm": PITCH_TORQUE_NM, "constant_depths_m": [reference_mod.CONSTANT_DEPTH_M, SHALLOW_DEPTH_M],
                        "gains": PAPER_GAINS,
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


def results_markdown(vehicle, outcomes, claims, quick=False, studies=None) -> str:
    """The text of ``results.md``: choices, the metrics of every run, the claims, the extra studies.

    Parameters
    ----------
    vehicle : Vehicle
    outcomes : list of Outcome
    claims : list of dict
    quick : bool
    studies : dict, optional
        From :func:`auvdepth.scripts.studies.paper.figures.run_studies`.

    Returns
    -------
    str
    """
    sections = (_choices_section(vehicle, outcomes, quick), _extra_tolerances_section(), _figures_section(outcomes),
                _metrics_section(vehicle, outcomes), _claims_section(claims), _studies_section(studies or {}))
    return "\n".join(line for section in sections for line in section)


def _choices_section(vehicle, outcomes, quick) -> list:
    """Title, the vehicle table and every choice made (lines of Markdown)."""
    s0 = outcomes[0].run.settings if outcomes else SimSettings()
    first = {}
    for o in outcomes:
        first.setdefault(o.run.scenario.key, o.run.settings.t_final)
    t_finals = ", ".join(f"{k} {v:g} s" for k, v in first.items())
    actuator = ("ideal (instantaneous, the paper's assumption)" if s0.ideal_actuator else
                f"the vehicle file's shifter speed {vehicle['x_m_rate_max']:g} m/s and travel "
                f"[{vehicle['x_m_min']:g}, {vehicle['x_m_max']:g}] m (the paper assumes an ideal actuator)")
    f = MODEL_ERROR
    fq, gq = uncertainty_scales(f)
    lines = ["# Reproduction of the paper's Fig. 5-10 (`auvdepth figures`)", ""]
    if quick:
        lines += ["**Quick mode (`--quick`): shortened final times; numbers are not those of the full runs.**", ""]
    lines += ["## Vehicle and choices", "",
          f"Vehicle: {vehicle.name} (`{source_name(vehicle)}`).", "",
          "| parameter | value |", "|---|---|"]
    lines += [_row(kv) for kv in _vehicle_rows(vehicle)]
    lines += ["",
          f"- Constant depth of Fig. 5-6: the paper gives no value; **{reference_mod.CONSTANT_DEPTH_M:g} m** is used (the first level of its "
          f"Fig. 9 reference). A {SHALLOW_DEPTH_M:g} m case is added (fig05b/fig06b): the convergence time "
          f"depends on the depth, since the vehicle starts at rest (initial state all zero, paper Section 4) "
          f"and the pitch, hence the descent rate, is bounded by the counterweight travel.",
          f"- Final times: {t_finals}.",
          f"- dt = {s0.dt:g} s (control period and RK4 step, {s0.substeps} sub-step(s)); runs in generated C "
          f"(`auvdepth.scripts.simulation.simulate.simulate`).",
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
          "- Metrics (`auvdepth.scripts.simulation.metrics`): settling time = last exit from the 0.1 m band; overshoot = "
          "passing the target in the first reference segment; RMS and max |e| for t >= 60 s; steady-state e = "
          "mean of e over the last 10 % of the run; saturated = time the counterweight command was clipped by "
          "the travel or speed limit.",
          f"- Claim tolerances (fixed in advance): overshoot < {OVERSHOOT_TOL_M:g} m; convergence within "
          f"{CONVERGENCE_TOL_S:g} s of {CONVERGENCE_PAPER_S:g} s; |θ| < {PITCH_LIMIT_DEG:g}°; |φ| < "
          f"{ROLL_BOUND_DEG:g}°; tracking: RMS e after 60 s < {TRACK_RMS_M:g} m and below every baseline's; "
          f"NDO: |steady-state e| at least {NDO_FACTOR:g}x smaller with the NDO than without.", ""]
    return lines


def _figures_section(outcomes) -> list:
    """The table of figure files."""
    scs = list(dict.fromkeys(o.run.scenario for o in outcomes))
    lines = []
    lines += ["## Figures", "", "| file | paper | scenario | shows |", "|---|---|---|---|"]
    for sc in scs:
        if sc.figs is None:
            continue
        extra = f" ({sc.variant})" if sc.variant else ""
        if sc.depth_png:
            lines.append(f"| {sc.depth_png} | Fig. {sc.figs[0]} depth response{extra} | {sc.title} | "
                     f"depth vs desired, depth error, zooms of the error (t ≥ 60 s; second half of the run "
                     f"with the steady-state window) |")
        if sc.states_png:
            lines.append(f"| {sc.states_png} | Fig. {sc.figs[1]} state response{extra} | {sc.title} | "
                     f"φ, θ, ψ, u, v, w, p, q, r; counterweight command and position; d vs d̂ (NDO runs) |")
    return lines


def _metrics_section(vehicle, outcomes) -> list:
    """The metrics table of every run."""
    lines = []
    lines += ["", "## Metrics of every run", ""]
    lines.append(_row(["run", "paper", "controller", "model error / disturbance"]
                  + [h for _, h in TABLE_COLUMNS] + ["failure"]))
    lines.append("|---" * (5 + len(TABLE_COLUMNS)) + "|")
    for o in outcomes:
        m = o.metrics
        lines.append(_row([o.run.id, o.run.scenario.paper, o.run.controller, o.run.scenario.condition(o.run.controller, vehicle)]
                      + [format_measured(m[k], digits=4) for k, _ in TABLE_COLUMNS] + [m["failure"] or "-"]))
    return lines


def _claims_section(claims) -> list:
    """The claims summary, one row per verdict, and the count."""
    lines = []
    lines += ["", "## Paper's claims vs this project", "",
          "Verdicts are computed from the numbers above by `auvdepth.scripts.studies.paper.claims.evaluate_claims` "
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
        lines.append(_row([title, group[0]["statement"], f"{len(held)} of {len(group)} runs",
                       ", ".join(diff) or "-"]))
    lines += ["", _row(["claim", "run", "this project", "verdict"]), "|---|---|---|---|"]
    for c in claims:
        lines.append(_row([CLAIM_TITLES.get(c["claim"], c["claim"]), c["run"], c["measured"],
                       "**holds**" if c["holds"] else c["verdict"]]))
    n_hold = sum(c["holds"] for c in claims)
    lines += ["", f"{n_hold} of {len(claims)} verdicts hold, {len(claims) - n_hold} differ.", ""]
    return lines


def _extra_tolerances_section() -> list:
    """The comparison controller and the tolerances of issue 12's claims (lines of Markdown)."""
    ce = claims_extra
    return [f"- The comparison controller of the \"faster\" claim is {COMPARISON} ({LAWS.get(COMPARISON).label}); "
            f"the other baselines are extra rows.",
            "- Caveat on every verdict that uses los-smc: with K = Φ = 1 it stays inside its boundary layer, where it "
            "is a feedback-linearised PD pitch loop, not a sliding mode (steady offset s = +Φd/K); its LOS guidance "
            "has no path-angle feed-forward, so it lags a 0.3 m/s ramp by Δ tan(asin(ż_d/u)) = "
            f"{los_smc.ramp_lag(0.3, 1.28, 2.0):.2f} m by construction (u = 1.28 m/s, Δ = 2 m; "
            "`auvdepth.control.los_smc.ramp_lag`). The verdicts compare with this reconstruction, not with Tran et "
            "al. 2019 itself.",
            "- Further tolerances (`auvdepth.scripts.studies.paper.claims_extra`, fixed in advance): tracking runs converge "
            f"within {ce.CONVERGENCE_MAX_S:g} s at the start and after each reference kink; |steady-state e| < "
            f"{1000 * ce.OFFSET_TOL_M:g} mm with the offset predicted by the steady state of eqs. 17, 18b, 22b within "
            f"{100 * ce.OFFSET_EXPLAINED_REL:g} % (or {1000 * ce.OFFSET_EXPLAINED_ABS_M:g} mm); Fig. 10: max |Δ| of "
            f"{', '.join(ce.FIG10_STATES)} < {100 * ce.FIG10_FRACTION:g} % of the state's peak; U0 vs u in eq. 18b: "
            f"lower total variation of θ_d and of the shifter command (t ≥ {ce.SMOOTH_FROM_S:g} s) with U0, every "
            f"eq. 34 margin > 0 (Δ bounds measured on the run, t ≥ 30 s) and RMS e within "
            f"{100 * ce.U_TRACKING_REL:g} % of the u variant's; Remark 3: φ = 0 in the law's input changes x_G by < "
            f"{100 * ce.ROLL_EFFECT_FRACTION:g} % of its peak; |θ| < {ce.PITCH_LIMIT_DEG:g}° for every counterweight "
            f"mass of the sweep ({', '.join(f'{m:g}' for m in ce.COUNTERWEIGHT_MASSES_KG)} kg, same total mass).", ""]


def _studies_section(studies: dict) -> list:
    """The tables of the extra studies (U0 vs u in eq. 18b, the counterweight sweep)."""
    lines = []
    if "u_vs_U0" in studies:
        st = studies["u_vs_U0"]
        lines += ["## Eq. 18b with U0 (the paper's) or with the measured u (composite)", "",
                  _row(["eq. 18b", "TV θ_d, t ≥ 60 s [rad]", "TV x_m command, t ≥ 60 s [m]", "RMS e [m]",
                        "eq. 34 margins", "ρ", "μ"]), "|---|---|---|---|---|---|---|"]
        for key in ("U0", "u"):
            r = st[key]
            lines.append(_row([key, format_measured(r["tv_theta_d_rad"], digits=4), format_measured(r["tv_x_m_cmd_m"], digits=4),
                               format_measured(r["rms_error_m"], digits=4), ", ".join(format_measured(m) for m in r["margins"]),
                               format_measured(r["rho"]), format_measured(r["mu"])]))
        lines += ["", "With u, the e² coefficient of V̇1 is k1 instead of (u/U0) k1: condition 1 is checked with "
                  "U0 = u_min. u is floored at 0.25 U0 so that θ_d is finite from rest.", ""]
    if "counterweight_mass" in studies:
        cw = studies["counterweight_mass"]
        lines += ["## Peak pitch vs counterweight mass (constant 20 m, same total mass, y_G and z_G kept)", "",
                  _row(["m_m [kg]", "max |θ| [deg]", "settling [s]"]), "|---|---|---|"]
        lines += [_row([f"{r['m_m_kg']:g}", format_measured(r["max_abs_pitch_deg"], digits=4),
                        format_measured(r["settling_time_s"], digits=4)]) for r in cw["rows"]]
        lines.append("")
    return lines
