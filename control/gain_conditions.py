"""The stability conditions of the backstepping law: eq. 34, rho and mu (eq. 35), the bound (eq. 37).

The conditions come from the V̇4 of :mod:`.lyapunov` bounded with Young's
inequality (eq. 32, free constants ε_1..ε_6, chosen by ipopt for the
tightest bound) and the bounds of :mod:`.bounds`.  The derivation and the
eq. 30 finding are in ``docs/lyapunov.md``.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from ..errors import InputError, finite_number
from .bounds import default_bounds, validate_bounds
from .gains import GAIN_NAMES as _FAMILY_GAINS
from .gains import MAX_GAIN, MIN_GAIN, gain_vector, out_of_range, run_gains
from .registry import LAWS

#: Free constants of Young's inequality in eq. 32.
EPS_NAMES = ("eps1", "eps2", "eps3", "eps4", "eps5", "eps6")
#: ``printed``: eq. 34 as in the paper; ``corrected``: with -k2 α² cos φ kept (condition 2 scaled by 1 - Δ_φ).
VARIANTS = ("printed", "corrected")
#: Names of the backstepping gains, in gain-vector order.
GAIN_NAMES = _FAMILY_GAINS["backstepping"]
#: Search box of each ε_i in the optimisation (log-spaced variables).
EPS_RANGE = (1e-6, 1e6)


def default_eps():
    """The default ε: ``None``, meaning "chosen by :func:`optimise_eps` for the gains and bounds".

    Returns
    -------
    None
    """
    return None


def checked_gains(gains) -> dict:
    """Backstepping gains by name, defaults filled in and validated."""
    vec = gain_vector("backstepping-ndo", dict(gains or {}))
    out = dict(zip(GAIN_NAMES, (float(v) for v in vec[: len(GAIN_NAMES)]), strict=True))
    bad = out_of_range(out)
    if bad:
        raise InputError(f"gain(s) {bad} outside the analysed range [{MIN_GAIN:g}, {MAX_GAIN:g}]: "
                         f"eq. 34's margins overflow there (and no vehicle runs such gains); change them")
    return out


def _eps_partial(eps) -> dict:
    """Validate an ε mapping that may give only some of :data:`EPS_NAMES`."""
    out = {}
    for k, v in dict(eps or {}).items():
        if k not in EPS_NAMES:
            raise InputError(f"unknown epsilon '{k}'; the names are {', '.join(EPS_NAMES)}")
        v = finite_number(v, f"epsilon {k}")
        if not EPS_RANGE[0] <= v <= EPS_RANGE[1]:             # the optimiser's range; eps1 = 1e308 gave the bound inf
            raise InputError(f"epsilon {k} = {v!r} must be from {EPS_RANGE[0]:g} to {EPS_RANGE[1]:g}")
        out[k] = v
    return out


@dataclasses.dataclass(frozen=True)
class Condition:
    """One condition of eq. 34 in the form ``gain > threshold``.

    Attributes
    ----------
    name : str
        E.g. ``"(34.3) k3 > eps4 Delta_phi + eps5"``.
    lhs : float
        The gain (k1, k2, k3 or L).
    rhs : float
        The threshold (inf if no value of the gain can satisfy it, e.g. u_min = 0).
    margin : float
        ``lhs - rhs`` (> 0 when the condition holds).
    ok : bool
    rho_term : float
        The condition's left form of eq. 34, the entry of the min in ρ (eq. 35).
    """

    name: str
    lhs: float
    rhs: float
    margin: float
    ok: bool
    rho_term: float

    def __getitem__(self, key):
        return getattr(self, key)

    def as_dict(self) -> dict:
        """JSON-ready dict (non-finite numbers as None)."""
        return {k: finite_or_none(v) if isinstance(v, float) else v for k, v in dataclasses.asdict(self).items()}


def finite_or_none(v):
    """``v`` as a float for JSON, or None where it is missing or not finite (JSON has no inf or NaN)."""
    return float(v) if v is not None and math.isfinite(v) else None


def _condition_terms(g, eps, b, variant):
    """Left forms of eq. 34 (the entries of ρ), gain-form (gain, coefficient, threshold) and μ.

    Plain arithmetic, so ``eps`` may be floats or SX (the optimisation uses the same code).
    """
    e1, e2, e3, e4, e5, e6 = eps
    dphi, umax, umin = b["Delta_phi"], b["u_max"], b["u_min"]
    thm = math.radians(b["theta_max_deg"])
    delta_e = umax * (thm - math.sin(thm)) + b["Delta_v"] + b["Delta_w"] + b["Delta_zd"]     # Δ_e (after eq. 31)
    c2 = 1.0 - dphi if variant == "corrected" else 1.0                # -k2 α² cos φ <= -k2 (1 - Δ_φ) α²
    # gain, coefficient of the gain in the left form, threshold: left form = coef * gain - threshold  (eq. 34)
    forms = [
        (g["k1"], umin / g["U0"], 1 / (4 * e1) + e2 * umax * dphi),
        (g["k2"], c2, umax * dphi / (4 * e2) + 1 / (4 * e3) + dphi / (4 * e4)),
        (g["k3"], 1.0, e4 * dphi + e5),
        (g["L"], 1.0, 1 / (4 * e5) + 1 / (4 * e6)),
    ]
    mu = e1 * delta_e ** 2 + e3 * (b["Delta_theta_d_dot"] * dphi + b["Delta_r"]) ** 2 + e6 * b["Delta_d"] ** 2  # eq. 35
    return forms, mu, delta_e


def condition_names(variant: str = "printed") -> tuple:
    """Names of the four conditions of eq. 34 in ``gain > threshold`` form.

    Parameters
    ----------
    variant : str
        ``printed`` or ``corrected`` (see the module docstring).

    Returns
    -------
    tuple of str
    """
    _check_variant(variant)
    k2 = ("k2 > (u_max Delta_phi/(4 eps2) + 1/(4 eps3) + Delta_phi/(4 eps4))/(1 - Delta_phi)"
          if variant == "corrected" else "k2 > u_max Delta_phi/(4 eps2) + 1/(4 eps3) + Delta_phi/(4 eps4)")
    return ("(34.1) k1 > (1/(4 eps1) + eps2 u_max Delta_phi) U0/u_min", "(34.2) " + k2,
            "(34.3) k3 > eps4 Delta_phi + eps5", "(34.4) L > 1/(4 eps5) + 1/(4 eps6)")


def _check_variant(variant):
    if variant not in VARIANTS:
        raise InputError(f"unknown variant '{variant}'; choose one of {', '.join(VARIANTS)}")


def _evaluate(g, eps, b, variant):
    forms, mu, _ = _condition_terms(g, [eps[k] for k in EPS_NAMES], b, variant)
    out = []
    for name, (gain, coef, thr) in zip(condition_names(variant), forms, strict=True):
        rho_term = coef * gain - thr
        rhs = thr / coef if coef > 0 else math.inf
        out.append(Condition(name, float(gain), float(rhs), float(gain - rhs), bool(rho_term > 0), float(rho_term)))
    return out, float(mu)


@dataclasses.dataclass
class EpsResult:
    """Result of :func:`optimise_eps`.

    Attributes
    ----------
    eps : dict
        ε_1..ε_6 by name.
    success : bool
        ipopt converged (both phases that ran).
    status : str
        ipopt's return status of the last phase.
    feasible : bool
        Some ε make all four conditions hold (max over ε of min of the ρ
        entries is > 0).
    best_min_margin : float
        That max-min value (phase 1).
    """

    eps: dict
    success: bool
    status: str
    feasible: bool
    best_min_margin: float


# show_eval_warnings: a NaN in an evaluation is ipopt's to handle (it backtracks); CasADi's WARNING
# lines about it would break the one-line output of the commands.
_IPOPT_OPTS = {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-10,
               "ipopt.max_iter": 500, "show_eval_warnings": False}


def optimise_eps(gains=None, bounds=None, variant: str = "printed", fixed=None) -> EpsResult:
    """Choose ε_1..ε_6 (eq. 32) for the tightest ultimate bound sqrt(μ/ρ) (eq. 37), by ipopt.

    Parameters
    ----------
    gains : mapping, optional
        k1, k2, k3, L, U0 (missing ones: the paper's).
    bounds : mapping, optional
        :data:`BOUND_NAMES` (default :func:`default_bounds`).
    variant : str
        ``printed`` or ``corrected``.
    fixed : mapping, optional
        ε values to hold fixed (the others are optimised).

    Returns
    -------
    EpsResult

    Notes
    -----
    Variables ``y_i = log ε_i`` in ``log EPS_RANGE`` and ``r``.  Phase 1
    maximises ``r`` subject to every entry of ρ (the left forms of eq. 34)
    ``>= r``: the most feasible ε (if its r is <= 0 no ε satisfies eq. 34
    and the conditions are reported at that ε).  Phase 2, from there,
    minimises ``log μ - log r`` with the same constraints and ``r >= 1e-9``,
    i.e. the smallest μ/ρ = (ultimate bound)²; at the optimum r = ρ.
    """
    _check_variant(variant)
    g = checked_gains(gains)
    b = validate_bounds(dict(bounds)) if bounds is not None else default_bounds()
    fixed = _eps_partial(fixed)
    y = ca.SX.sym("y", len(EPS_NAMES))
    r = ca.SX.sym("r")
    forms, mu, _ = _condition_terms(g, [ca.exp(y[i]) for i in range(len(EPS_NAMES))], b, variant)
    rho_terms = ca.vertcat(*[coef * gain - thr for gain, coef, thr in forms])
    lo, hi = math.log(EPS_RANGE[0]), math.log(EPS_RANGE[1])
    lby = [math.log(fixed[k]) if k in fixed else lo for k in EPS_NAMES]
    uby = [math.log(fixed[k]) if k in fixed else hi for k in EPS_NAMES]
    y0 = [math.log(fixed.get(k, 1.0)) for k in EPS_NAMES]
    z = ca.vertcat(y, r)
    cons = rho_terms - r

    nlp1 = ca.nlpsol("eps_phase1", "ipopt", {"x": z, "f": -r, "g": cons}, _IPOPT_OPTS)
    sol1 = nlp1(x0=[*y0, 0.0], lbx=[*lby, -ca.inf], ubx=[*uby, ca.inf], lbg=0, ubg=ca.inf)
    st1 = nlp1.stats()
    z1 = np.array(sol1["x"]).ravel()
    best = float(np.min(np.array(ca.Function("rt", [y], [rho_terms])(z1[:-1])).ravel()))
    eps1 = {k: fixed.get(k, float(math.exp(z1[i]))) for i, k in enumerate(EPS_NAMES)}
    if best <= 0:
        return EpsResult(eps1, bool(st1["success"]), st1["return_status"], False, best)
    mu_f = ca.Function("mu", [y], [mu])
    if float(mu_f(z1[:-1])) <= 0:                 # all Δ zero: μ = 0 for every ε, the bound is 0 anyway
        return EpsResult(eps1, bool(st1["success"]), st1["return_status"], True, best)
    nlp2 = ca.nlpsol("eps_phase2", "ipopt", {"x": z, "f": ca.log(mu) - ca.log(r), "g": cons}, _IPOPT_OPTS)
    sol2 = nlp2(x0=[*list(z1[:-1]), best / 2], lbx=[*lby, 1e-09], ubx=[*uby, ca.inf], lbg=0, ubg=ca.inf)
    st2 = nlp2.stats()
    z2 = np.array(sol2["x"]).ravel()
    eps2 = {k: fixed.get(k, float(math.exp(z2[i]))) for i, k in enumerate(EPS_NAMES)}
    return EpsResult(eps2, bool(st1["success"] and st2["success"]), st2["return_status"], True, best)


@dataclasses.dataclass
class GainCheck:
    """Eq. 34-37 for one set of gains, ε and bounds (:func:`analyse`).

    Attributes
    ----------
    conditions : list of Condition
    gains, eps, bounds : dict
    variant : str
    rho, mu : float
        Eq. 35 (ρ = min of the conditions' ``rho_term``).
    ultimate_bound : float or None
        sqrt(μ/ρ) (eq. 37); None when ρ <= 0.
    eps_optimised : bool
        The ε (or some of them) were chosen by :func:`optimise_eps`.
    solver : dict or None
        ``{"success", "status", "feasible", "best_min_margin"}`` of the optimisation.
    """

    conditions: list
    gains: dict
    eps: dict
    bounds: dict
    variant: str
    rho: float
    mu: float
    ultimate_bound: float | None
    eps_optimised: bool
    solver: dict | None

    @property
    def ok(self) -> bool:
        """All four conditions of eq. 34 hold."""
        # A bound that is not a finite number bounds nothing: not a pass (eq. 37).
        return all(c.ok for c in self.conditions) and self.ultimate_bound is not None and math.isfinite(self.ultimate_bound)

    def as_dict(self) -> dict:
        """JSON-ready: ``conditions, eps, bounds, rho, mu, ultimate_bound`` plus gains, variant, solver."""
        return {"conditions": [c.as_dict() for c in self.conditions], "eps": self.eps, "bounds": self.bounds,
                "rho": finite_or_none(self.rho), "mu": finite_or_none(self.mu),
                "ultimate_bound": None if self.ultimate_bound is None else finite_or_none(self.ultimate_bound),
                "gains": self.gains, "variant": self.variant, "eps_optimised": self.eps_optimised,
                "solver": self.solver, "ok": self.ok}


def analyse(gains=None, eps=None, bounds=None, variant: str = "printed") -> GainCheck:
    """Conditions (34), ρ and μ (35) and the ultimate bound sqrt(μ/ρ) (37).

    Parameters
    ----------
    gains : mapping, optional
        k1, k2, k3, L, U0 (missing ones: the paper's, ``laws.DEFAULT_GAINS``).
    eps : mapping, optional
        ε by name (:data:`EPS_NAMES`); those not given are chosen by
        :func:`optimise_eps`.  None: all optimised.
    bounds : mapping, optional
        :data:`BOUND_NAMES`; default :func:`default_bounds`.
    variant : str
        ``printed`` (eq. 34 as in the paper) or ``corrected`` (module docstring).

    Returns
    -------
    GainCheck

    Raises
    ------
    InputError
        Unknown or non-positive gains or ε, invalid bounds, unknown variant.
    """
    _check_variant(variant)
    g = checked_gains(gains)
    b = validate_bounds(dict(bounds), "bounds") if bounds is not None else default_bounds()
    given = _eps_partial(eps)
    solver = None
    if len(given) == len(EPS_NAMES):
        e = {k: given[k] for k in EPS_NAMES}
    else:
        res = optimise_eps(g, b, variant, fixed=given)
        e = res.eps
        solver = {"success": res.success, "status": res.status, "feasible": res.feasible,
                  "best_min_margin": res.best_min_margin}
    conds, mu = _evaluate(g, e, b, variant)
    rho = min(c.rho_term for c in conds)                                               # eq. 35
    bound = math.sqrt(mu / rho) if rho > 0 else None                                   # eq. 37
    return GainCheck(conditions=conds, gains=g, eps=e, bounds=b, variant=variant, rho=rho, mu=mu, ultimate_bound=bound,
                     eps_optimised=solver is not None, solver=solver)


def check_conditions(gains=None, eps=None, bounds=None, variant: str = "printed") -> list:
    """The four conditions of eq. 34 for the gains; the hook the ``sim`` command warns with.

    Parameters
    ----------
    gains : mapping, optional
        k1, k2, k3, L, U0 by name (missing ones: the paper's).
    eps : mapping or None
        ε_1..ε_6 (:data:`EPS_NAMES`); None (:func:`default_eps`) or a partial
        mapping: the missing ones are chosen by :func:`optimise_eps`, so a
        failed condition then means *no* ε makes all four hold under these
        bounds (phase 1 of the optimisation maximises the smallest margin).
    bounds : mapping or None
        :data:`BOUND_NAMES`; None: :func:`default_bounds`.
    variant : str
        ``printed`` or ``corrected``.

    Returns
    -------
    list of Condition
        Four results with ``name`` (e.g. ``"(34.3) k3 > eps4 Delta_phi +
        eps5"``), ``lhs`` (the gain), ``rhs`` (threshold), ``margin = lhs -
        rhs`` and ``ok``; subscriptable (``c["ok"]``) as well as attributes.

    Examples
    --------
    >>> bad = [c for c in check_conditions({"k3": 0.01}) if not c.ok]   # doctest: +SKIP
    >>> bad[0].name                                                      # doctest: +SKIP
    '(34.3) k3 > eps4 Delta_phi + eps5'
    """
    return analyse(gains, eps, bounds, variant).conditions


def violated_conditions(controller: str, gain_overrides=None, vehicle=None) -> list:
    """The conditions of eq. 34 that a run's gains violate (default bounds, ε optimised).

    Parameters
    ----------
    controller : str
        Controller name; the baselines have no eq. 34 and give ``[]``.
    gain_overrides : mapping, optional
        Gains by name on top of the defaults (as ``SimSettings.gains``).
    vehicle : Vehicle, optional
        Its U0 is the law's U0 unless overridden (as in a run).

    Returns
    -------
    list of Condition
        The failed conditions (empty when all hold).
    """
    if "eq34" not in LAWS.get(controller).supports:
        return []
    vec = gain_vector(controller, gain_overrides) if vehicle is None else run_gains(vehicle, controller, gain_overrides)
    gains = dict(zip(GAIN_NAMES, vec, strict=False))
    bad = out_of_range(gains)
    if bad:                        # eq. 34 cannot be evaluated there: reported as a failed condition
        name = f"gains in the analysed range [{MIN_GAIN:g}, {MAX_GAIN:g}] ({', '.join(bad)})"
        return [Condition(name, math.nan, math.nan, math.nan, False, math.nan)]
    return [c for c in check_conditions(gains, default_eps(), default_bounds()) if not c.ok]
