"""The Lyapunov analysis along a 6-DOF closed-loop run: measured bounds, eq. 37 along the run.

What ``auvdepth check-gains --from-run`` reports: the bounds of Assumptions
1-5 measured on a run (:func:`measure_bounds`), the conditions of eq. 34
evaluated with them, and the bound of eq. 37 checked sample by sample, also
restarted on each interval where every assumption holds (:func:`check_run`).

What to expect (composite scenario, paper's gains): the conditions hold,
but after each ż_d kink θ_d jumps by Δż_d/U0, the law asks for far more
than the counterweight's travel, and ‖Ω‖ grows to several times its
value at t_from while saturated, so eq. 37 from t_from fails there; the
restarted form holds.  The ultimate bound itself (a fraction of a metre
to metres on ‖Ω‖) is orders of magnitude above the centimetre-level
tracking error: it is a valid but loose bound.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ....control.bounds import BOUND_NAMES
from ....control.gain_conditions import GAIN_NAMES, GainCheck, analyse, checked_gains, finite_or_none, violated_conditions
from ....control.gains import run_gains, uncertainty_scales
from ....control.reference import resolve
from ....errors import InputError, SimulationError
from ....model import load_vehicle
from ...simulation.settings import SimSettings
from ...simulation.simulate import simulate

#: Default start of the measuring window of :func:`from_run`, s (u starts at 0; see docs/lyapunov.md).
DEFAULT_T_FROM = 30.0


#: Per-sample terms whose sup gives each measured bound (name -> description).
MEASURED = {
    "Delta_v": "sup |v cos(theta) sin(phi)|", "Delta_w": "sup |w cos(theta) cos(phi)|",
    "Delta_r": "sup |r sin(phi)|", "Delta_phi": "sup |cos(phi) - 1|", "Delta_zd": "sup |z_d_dot|",
    "Delta_theta_d_dot": "sup |theta_d_dot| (the law's, by AD)",
    "Delta_d": "sup |d_dot| (finite differences of the recorded d)", "u_max": "sup u", "u_min": "inf u",
    "theta_max_deg": "sup |theta| (deg)",
}


def _sample_terms(result):
    """Per-sample values of each bounded term (arrays), keyed as :data:`BOUND_NAMES`."""
    c = result.col
    th, phi = c("theta"), c("phi")
    t = result.t
    d = c("d")
    d_dot = np.full_like(d, np.nan)
    if len(t) > 1:
        d_dot[:-1] = np.diff(d) / np.diff(t)            # forward difference: d_dot[k] on [t_k, t_k+1]
    return {
        "Delta_v": np.abs(c("v") * np.cos(th) * np.sin(phi)),
        "Delta_w": np.abs(c("w") * np.cos(th) * np.cos(phi)),
        "Delta_r": np.abs(c("r") * np.sin(phi)),
        "Delta_phi": np.abs(np.cos(phi) - 1),
        "Delta_zd": np.abs(c("z_d_dot")),
        "Delta_theta_d_dot": np.abs(c("theta_d_dot")),
        "Delta_d": np.abs(d_dot),
        "u": c("u"),
        "theta_max_deg": np.degrees(np.abs(th)),
    }


def measure_bounds(result, t_from: float = DEFAULT_T_FROM) -> dict:
    """The Δ bounds as the measured sup of each term over ``t >= t_from`` of a run.

    Parameters
    ----------
    result : SimResult
        A ``backstepping-ndo`` run (``decimate = 1``: ḋ is a finite difference;
        θ̇_d is the law's own, recorded).
    t_from : float
        Start of the window, s (u starts at 0 and condition 1 needs u_min > 0).

    Returns
    -------
    dict
        Keys :data:`BOUND_NAMES` (see :data:`MEASURED`).
    """
    terms = _sample_terms(result)
    win = result.t >= t_from
    if win.sum() < 2:
        raise InputError(f"the run has fewer than 2 samples at t >= {t_from:g} s; lower --t-from or raise --t-final")
    out = {k: float(np.nanmax(v[win])) for k, v in terms.items() if k != "u"}
    out["u_max"] = float(np.max(terms["u"][win]))
    out["u_min"] = float(max(np.min(terms["u"][win]), 0.0))
    return {k: out[k] for k in BOUND_NAMES}


@dataclasses.dataclass
class RunCheck:
    """Eq. 34-37 with bounds measured along a run, and eq. 37 checked at every sample (:func:`from_run`).

    Attributes
    ----------
    scenario : str
    t_final, t_from : float
        Run length and start of the window (bounds measured and eq. 37 checked on ``t >= t_from``), s.
    backend : str
        ``generated`` or ``interpreted``.
    gains : GainCheck
        Conditions, ε, ρ, μ, bound with the measured bounds.
    eq37 : dict or None
        ``worst_margin`` (min over the window of the right side minus the left
        side of eq. 37, with Ω(0) := Ω(t_from)), ``worst_margin_t``,
        ``violated_fraction``, ``holds``, ``omega0``, ``max_omega``,
        ``worst_margin_assumptions_hold`` and ``holds_where_assumptions_hold``
        (the same restricted to the samples where every assumption holds),
        ``n_window``, ``n_assumptions_hold``, and ``restarted``
        (``n_intervals``, ``worst_margin``, ``worst_margin_t``, ``holds``:
        eq. 37 restarted at the start of every maximal interval of the window
        on which every assumption holds, the only form the comparison lemma
        supports when the assumptions fail in between); None when ρ <= 0.
    assumptions : list of dict
        ``name``, ``fraction_run``, ``fraction_window`` for each assumption.
    reference_kinks : list of dict
        :func:`reference_kinks` of the run's reference (up to its end).
    q_d_dot_error : float
        sup over the window of |q̇_d (finite differences of q_d) - q̇_d used in
        eq. 26|, the term the analysis does not contain (module docstring).
    failure : str or None
        The run's failure message, if it stopped early.
    """

    scenario: str
    t_final: float
    t_from: float
    backend: str
    gains: GainCheck
    eq37: dict | None
    assumptions: list
    reference_kinks: list
    q_d_dot_error: float
    failure: str | None

    def as_dict(self) -> dict:
        """JSON-ready: the :class:`GainCheck` keys plus ``from_run``."""
        out = self.gains.as_dict()
        out["from_run"] = {"scenario": self.scenario, "t_final": self.t_final, "t_from": self.t_from,
                           "backend": self.backend, "measured": MEASURED, "eq37": self.eq37,
                           "assumptions": self.assumptions, "reference_kinks": self.reference_kinks,
                           "q_d_dot_error": finite_or_none(self.q_d_dot_error), "failure": self.failure}
        return out


def reference_kinks(ref) -> list:
    """Segment starts where z_d, z_d_dot or z_d_ddot jump.

    There α (eq. 18) or β (eq. 22) jump, so Ω and V4 are discontinuous and
    the comparison-lemma argument of eq. 37 does not apply across them
    (Assumption 2 asks for bounded ż_d and z̈_d; the derivation also needs
    them continuous).

    Parameters
    ----------
    ref : Reference

    Returns
    -------
    list of dict
        ``{"t": t_start, "jumps": [names of the derivatives that jump]}``.
    """
    out = []
    names = ("z_d", "z_d_dot", "z_d_ddot")
    for row in ref.rows[1:]:
        ts = row[0]
        left, right = ref.evaluate(np.array([ts - 1e-9, ts]))[:3].T
        jumps = [n for n, a, b in zip(names, left, right, strict=True) if abs(a - b) > 1e-6 * (1 + abs(b))]
        if jumps:
            out.append({"t": float(ts), "jumps": jumps})
    return out


def _eq37_margins(t, omega, win, all_hold, rho, bound):
    """Eq. 37 along a run: from the window start, and restarted on each interval where all assumptions hold."""
    iw = np.nonzero(win)[0]
    t0 = t[iw[0]]
    rhs = omega[iw[0]] * np.exp(-rho * (t[iw] - t0)) + bound                     # eq. 37 with Ω(0) = Ω(t_from)
    margin = rhs - omega[iw]
    k = int(np.argmin(margin))
    hold = all_hold[iw]
    out = {"omega0": float(omega[iw[0]]), "max_omega": float(np.max(omega[iw])),
           "worst_margin": float(margin[k]), "worst_margin_t": float(t[iw[k]]),
           "violated_fraction": float(np.mean(margin < 0)), "holds": bool(np.all(margin >= 0)),
           "n_window": len(iw), "n_assumptions_hold": int(hold.sum()),
           "worst_margin_assumptions_hold": float(np.min(margin[hold])) if hold.any() else None,
           "holds_where_assumptions_hold": bool(np.all(margin[hold] >= 0)) if hold.any() else None}
    # Restarted: on every maximal interval of the window where all assumptions hold, Ω(0) := Ω(start).
    ok = win & all_hold
    edges = np.diff(np.concatenate([[0], ok.astype(int), [0]]))
    starts, ends = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]
    worst, worst_t = math.inf, math.nan
    for a, b in zip(starts, ends, strict=True):
        m = omega[a] * np.exp(-rho * (t[a:b] - t[a])) + bound - omega[a:b]
        j = int(np.argmin(m))
        if m[j] < worst:
            worst, worst_t = float(m[j]), float(t[a + j])
    out["restarted"] = {"n_intervals": len(starts), "worst_margin": worst if starts.size else None,
                        "worst_margin_t": worst_t if starts.size else None,
                        "holds": bool(worst >= 0) if starts.size else None}
    return out


def check_run(result, vehicle, *, gains=None, eps=None, variant: str = "printed",
              t_from: float = DEFAULT_T_FROM, backend: str = "interpreted") -> RunCheck:
    """Measure the bounds along a run, evaluate eqs. 34-35 with them, and check eq. 37 at every sample.

    Parameters
    ----------
    result : SimResult
        A ``backstepping-ndo`` run, not decimated.
    vehicle : Vehicle
    gains, eps : mapping, optional
        Default: the run's gains; fixed ε (others optimised).
    variant : str
    t_from : float
        Window start, s.
    backend : str
        Recorded in the result.

    Returns
    -------
    RunCheck

    Notes
    -----
    Eq. 37 is checked on the window with Ω(0) := Ω(t_from) and t - t_from in
    the exponential (the comparison lemma restarted where the measured
    bounds begin to apply); Ω = [e, α, β, d - d_hat] from the recorded
    columns.  The assumptions checked at each sample: the law's x_G applied
    (no saturation, else eq. 26 and V̇3 do not hold), the |g_q| guard off,
    no reference kink (z_d, ż_d or z̈_d jumping makes α or β, hence Ω, jump),
    |θ| <= 70 deg (Assumption 3 as printed) and every term within its bound
    (by construction inside the window; the fractions show where they fail
    before it, e.g. u < u_min while the vehicle accelerates from rest).
    Because a violation invalidates eq. 37 from then on, the check is also
    reported restarted on each interval where all assumptions hold.
    """
    if result.settings.controller != "backstepping-ndo":
        raise InputError("the Lyapunov analysis is for the backstepping-ndo controller")
    if result.settings.decimate != 1:
        raise InputError("check_run needs an undecimated run (finite differences of d and q_d)")
    if gains is None:
        gains = dict(zip(GAIN_NAMES, run_gains(vehicle, result.settings.controller, result.settings.gains,
                                               result.settings.estimator_used)[:5], strict=True))
    bounds = measure_bounds(result, t_from)
    gc = analyse(gains, eps, bounds, variant)

    t = result.t
    win = t >= t_from
    c = result.col
    omega = np.sqrt(c("e") ** 2 + c("alpha") ** 2 + c("beta") ** 2 + (c("d") - c("d_hat")) ** 2)   # ‖Ω‖
    kinks, at_kink = _kinks_on_samples(result)
    all_hold, assumptions = _assumptions(result, bounds, at_kink, win)
    eq37 = None
    if gc.ultimate_bound is not None:
        eq37 = _eq37_margins(t, omega, win, all_hold, gc.rho, gc.ultimate_bound)
    return RunCheck(scenario=result.reference.name, t_final=float(result.settings.t_final), t_from=float(t_from), backend=backend,
                    gains=gc, eq37=eq37,
                    assumptions=assumptions, reference_kinks=kinks, q_d_dot_error=_q_d_dot_error(result, at_kink, win),
                                                                                                 failure=result.failure_message())


def _kinks_on_samples(result) -> tuple[list, np.ndarray]:
    """The reference's kinks within the run, and a mask of the first sample at or after each."""
    t = result.t
    kinks = [k for k in reference_kinks(result.reference) if k["t"] <= t[-1]]
    at_kink = np.zeros_like(t, dtype=bool)
    for k in kinks:
        at_kink[int(np.searchsorted(t, k["t"] - 1e-9))] = True
    return kinks, at_kink


def _assumptions(result, bounds: dict, at_kink, win) -> tuple[np.ndarray, list]:
    """Where each assumption of eqs. 34-37 fails along the run (see :func:`check_run`).

    Returns the samples where all hold and, per assumption, the fractions of the run and of
    the window ``win`` where it fails.
    """
    c = result.col
    terms = _sample_terms(result)
    checks = {
        "law's x_G applied (not saturated): eq. 26 in V3_dot": c("saturated") > 0.5,
        "|g_q| guard inactive (eq. 26 as designed)": c("guard") > 0.5,
        "Assumption 2: z_d, z_d_dot, z_d_ddot continuous (Omega continuous)": at_kink,
        "Assumption 3: |theta| <= 70 deg": terms["theta_max_deg"] > 70.0,
        "Assumption 3 (bound used): |theta| <= theta_max_deg": terms["theta_max_deg"] > bounds["theta_max_deg"],
        "Assumption 4: u_min <= u <= u_max": (terms["u"] < bounds["u_min"]) | (terms["u"] > bounds["u_max"]),
    }
    for k in ("Delta_v", "Delta_w", "Delta_r", "Delta_phi", "Delta_zd", "Delta_theta_d_dot", "Delta_d"):
        checks[f"{MEASURED[k].replace('sup ', '', 1)} <= {k}"] = terms[k] > bounds[k]
    all_hold = np.ones_like(result.t, dtype=bool)
    assumptions = []
    for name, bad in checks.items():
        bad = np.nan_to_num(bad, nan=0).astype(bool)
        all_hold &= ~bad
        assumptions.append({"name": name, "fraction_run": float(bad.mean()),
                            "fraction_window": float(bad[win].mean())})
    return all_hold, assumptions


def _q_d_dot_error(result, at_kink, win) -> float:
    """Largest gap, on the window, between q_d_dot used in eq. 26 and the finite-difference
    derivative of the recorded q_d (steps across a reference kink excluded: q_d jumps there)."""
    t, q_d = result.t, result.col("q_d")
    q_err = np.full_like(q_d, np.nan)
    q_err[:-1] = np.abs(np.diff(q_d) / np.diff(t) - result.col("q_d_dot")[:-1])
    q_err[np.nonzero(at_kink)[0] - 1] = np.nan
    ok_w = win & np.isfinite(q_err)
    return float(np.max(q_err[ok_w])) if ok_w.any() else math.nan


def from_run(scenario: str, vehicle=None, gains=None, eps=None, variant: str = "printed", t_final=None,
             t_from: float = DEFAULT_T_FROM, uncertainty=None, backend: str = "generated") -> RunCheck:
    """Simulate a scenario with ``backstepping-ndo`` and run :func:`check_run` on it.

    Parameters
    ----------
    scenario : str
        ``constant``, ``composite``, ``uncertain`` or a reference TOML file.
    vehicle : Vehicle, optional
        Default: the packaged AUV2000.
    gains : mapping, optional
        Gain overrides (k1, k2, k3, L, U0).
    eps : mapping, optional
        Fixed ε (others optimised).
    variant : str
    t_final : float, optional
        Default: the scenario's.
    t_from : float
        Window start, s; must be before ``t_final``.
    uncertainty : float, optional
        Model error F: the controller's f_q × (1 + F), g_q × (1 − F) (as ``sim --uncertainty``).
    backend : {"generated", "interpreted"}
        As :func:`auvdepth.scripts.simulation.simulate.simulate`.

    Returns
    -------
    RunCheck

    Raises
    ------
    InputError
        Bad scenario, times or gains.
    SimulationError
        The run stopped before the window started.
    """
    vehicle = vehicle or load_vehicle()
    ref, t_default = resolve(scenario)
    t_final = float(t_default if t_final is None else t_final)
    if not (math.isfinite(t_from) and t_from >= 0):
        raise InputError(f"--t-from {t_from:g} must be a time >= 0 s")
    if not (math.isfinite(t_final) and t_final > t_from):
        raise InputError(f"--t-final {t_final:g} s must be after --t-from {t_from:g} s")
    fq, gq = (1.0, 1.0) if uncertainty is None else uncertainty_scales(uncertainty)
    s = SimSettings(controller="backstepping-ndo", t_final=t_final, gains=dict(gains or {}), fq_scale=fq,
                    gq_scale=gq)
    checked_gains(s.gains)
    result = simulate(vehicle, ref, s, backend=backend)
    if result.fail_code and result.fail_time < t_from:
        raise SimulationError(f"{result.failure_message()}; nothing to measure at t >= {t_from:g} s")
    return check_run(result, vehicle, gains=None, eps=eps, variant=variant, t_from=t_from, backend=backend)


def eq34_refusal(settings: SimSettings, vehicle, force: bool) -> str | None:
    """Refuse a run whose gains violate eq. 34 under the default bounds, or with ``force`` return a warning.

    Parameters
    ----------
    settings : SimSettings
    vehicle : Vehicle
        Its U0 is the law's unless overridden (as in the run).
    force : bool
        Run anyway: return the warning line instead of raising.

    Returns
    -------
    str or None
        The warning (with ``force``), or None when every condition holds.

    Raises
    ------
    InputError
        When a condition fails and ``force`` is False.
    """
    failed = violated_conditions(settings.controller, settings.gains, vehicle)
    if not failed:
        return None
    names = "; ".join(f"{c['name']} (margin {c['margin']:.3g})" for c in failed)
    if not force:
        raise InputError(f"the gains violate eq. 34: {names}; change the gains or pass --force to run anyway")
    return f"the gains violate eq. 34: {names}"
