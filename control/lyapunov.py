"""The Lyapunov analysis of Section 3 (eqs. 16-37), checked by the machine.

Three parts:

1. **Symbolic V1..V4 and the V̇4 identity** (:func:`depth_plane_lyapunov`).
   The closed-loop depth-plane system is built from the law as implemented
   (:func:`auvdepth.control.laws.law`, ``backstepping-ndo``) with the
   controller's model exact (``unc = (1, 1)``), no saturation (x_G = the
   law's x_G) and the |g_q| guard inactive.  Its state is
   ``s = [x (12), t, d~]`` with

   - ``x_dot`` = :func:`auvdepth.control.laws.assumed_state_derivative`
     (eq. 1 kinematics exact, u̇ = v̇ = ẇ = 0) except
     ``q_dot = f_q + g_q x_G + d`` (eq. 13),
   - ``t_dot = 1``,
   - ``d~_dot = d_dot - L d~`` (eq. 15),

   with ``d`` and ``d_dot`` free inputs.  ``V1 = e²/2``, ``V2 = V1 + α²/2``,
   ``V3 = V2 + β²/2``, ``V4 = V3 + d~²/2`` and ``V̇4 = ∇V4 · s_dot`` by AD
   (``casadi.jtimes``).  That is compared with eq. 30,
   ``-(u/U0) k1 e² - k2 α² - k3 β² - L d~² + p_d``, with p_d as printed above
   eq. 31.

2. **Conditions (34), ρ and μ (35), the ultimate bound sqrt(μ/ρ) (37)** for
   given gains, ε_1..ε_6 and bounds (:func:`check_conditions`,
   :func:`analyse`); the free ε_i are chosen by ipopt to give the tightest
   bound (:func:`optimise_eps`).

3. **Along a 6-DOF run** (:func:`from_run`): the Δ bounds measured as the sup
   of each term over the run after a transient window, and eq. 37 checked at
   every sample, with the fraction of samples where each assumption fails.

Finding: eq. 30 is right only at φ = 0 (a dropped cos φ in V̇2)
---------------------------------------------------------------
The machine check (``tests/test_lyapunov.py``, several hundred random states
with random φ, gains, d, ḋ and times on the composite reference) gives

    V̇4 (AD) = eq. 30 with p_d as printed  -  k2 α² (cos φ - 1)

to rounding, and equality with the printed p_d only at φ = 0.  The step that
is wrong is the last line of the V̇2 derivation (between eqs. 22 and 23):
substituting q_d = -k2 α + θ̇_d + u e into α q_d cos φ gives
``-k2 α² cos φ``, but the paper writes ``-k2 α²`` and groups only
``(θ̇_d + u e)(cos φ - 1)`` into p_α.  So p_α of eq. 23 (and hence p_β, eq.
27, and p_d, eq. 29-31) is missing the term ``-k2 α² (cos φ - 1)``;
equivalently eq. 24 should read ``V̇2 = -(u/U0) k1 e² - k2 α² cos φ + p_α +
α β cos φ``.  The term is ``k2 α² (1 - cos φ) >= 0``, i.e. it *helps*
(roll makes the α-decay slower, not faster), so eq. 31's bound on p_d as
printed does not cover it.  With ``cos φ >= 1 - Δ_φ`` (the paper's
Δ_φ bound), ``-k2 α² cos φ <= -k2 (1 - Δ_φ) α²``: condition 2 of eq. 34 and
the second entry of ρ (eq. 35) become

    k2 (1 - Δ_φ) - u_max Δ_φ/(4 ε2) - 1/(4 ε3) - Δ_φ/(4 ε4) > 0,

the ``corrected`` variant here (``variant="corrected"``); ``printed`` (the
default) is eq. 34 as in the paper.  With Δ_φ of the order of 1e-3 the
numbers barely move, but the printed inequality chain (31)-(33) is not a
valid bound for φ ≠ 0 without it.

Everything else of eqs. 16-30 checks out against the implementation, given
the two misprints of shared/reference/seed-notes.md that the implementation
already corrects: eq. 22b must use θ̇_d (with θ_d as printed,
``α (θ_d cos φ - θ̇_d)`` would remain in V̇2, a term no p_α contains), and
the second equality on the first line of V̇2 must read ``-(u/U0) k1 e² + p_e
+ α (q cos φ - r sin φ - θ̇_d - u e)`` (the printed ``-k1 e²`` drops the
factor u/U0 of eq. 19 and the term p_e; the next lines restore both).  θ̇ = q cos φ - r sin φ (eq. 9b) holds in
``assumed_state_derivative`` because it uses the full eq. 1 kinematics, and
p_d's terms ``v cos θ sin φ + w cos θ cos φ`` (eq. 17) and ``-r sin φ`` (eq.
21) are exactly what eq. 1 gives.  The identity also needs q̇_d in eq. 26 to
be the true derivative of q_d along the system: the implementation takes it
along ``assumed_state_derivative`` (u̇ = v̇ = ẇ = 0), so the identity holds
exactly for the depth-plane system above; on the 6-DOF plant the neglected
u̇, v̇, ẇ terms add ``β (q̇_d,used - q̇_d,true)`` to V̇3, a term outside the
paper's analysis (its size along a run is reported by :func:`from_run`).

Conventions
-----------
- Condition 1 and the first entry of ρ contain the surge speed u (eqs.
  33-35); it is replaced by its lower bound ``u_min`` (the e² coefficient
  grows with u, so u_min is the worst case).  u_min > 0 is needed: at u = 0
  (the vehicle starts at rest) condition 1 cannot hold, which is why the
  measured bounds of :func:`from_run` start after a transient window.
- Assumption 3's term is ``u_max (θ_max - sin θ_max)`` with θ_max = 70 deg in
  the paper; ``theta_max_deg`` is a bound here so measured runs can use their
  own.
- Eq. 31 bounds ``ż_d (u/U0 - 1)`` by Δ_zd using Assumption 4's
  ``|u/U0 - 1| <= 1`` (valid for 0 <= u <= 2 U0), kept as in the paper.

Bounds
------
The keys (:data:`BOUND_NAMES`) are ``Delta_v``, ``Delta_w``, ``Delta_r``
(Assumption 5), ``Delta_phi`` (|cos φ - 1|), ``Delta_zd``,
``Delta_theta_d_dot`` (Assumption 2), ``Delta_d`` (Assumption 1),
``u_max``, ``u_min`` (Assumption 4) and ``theta_max_deg`` (Assumption 3).
The defaults (:func:`default_bounds`) live in the packaged file
``bounds_default.toml`` next to this module, which says where each value
comes from; a ``--bounds FILE`` has the same keys.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import pathlib
import tomllib
from importlib import resources

import casadi as ca
import numpy as np

from ..files import read_toml
from ..errors import InputError, SimulationError
from ..model.dynamics import IX
from . import laws
from .reference import MAX_SEGMENTS, ROW

#: Free constants of Young's inequality in eq. 32.
EPS_NAMES = ("eps1", "eps2", "eps3", "eps4", "eps5", "eps6")
#: Keys of a bounds mapping / file (see the module docstring).
BOUND_NAMES = ("Delta_v", "Delta_w", "Delta_r", "Delta_phi", "Delta_zd", "Delta_theta_d_dot", "Delta_d",
               "u_max", "u_min", "theta_max_deg")
#: ``printed``: eq. 34 as in the paper; ``corrected``: with -k2 α² cos φ kept (condition 2 scaled by 1 - Δ_φ).
VARIANTS = ("printed", "corrected")
#: Names of the backstepping gains, in gain-vector order.
GAIN_NAMES = laws.GAIN_NAMES["backstepping"]
#: Search box of each ε_i in the optimisation (log-spaced variables).
EPS_RANGE = (1e-6, 1e6)
#: Default start of the measuring window of :func:`from_run`, s (u starts at 0; see module notes).
DEFAULT_T_FROM = 30.0
DEFAULT_BOUNDS_FILE = "bounds_default.toml"


# --------------------------------------------------------------------------------------------
# Bounds
# --------------------------------------------------------------------------------------------

def validate_bounds(values, where: str = "bounds") -> dict:
    """Check a bounds mapping and return it as a dict of floats in :data:`BOUND_NAMES` order.

    Parameters
    ----------
    values : mapping
        One value per name of :data:`BOUND_NAMES`.
    where : str
        Name for messages (file name).

    Returns
    -------
    dict

    Raises
    ------
    InputError
        Naming the key, for unknown or missing keys, non-numbers, negative
        values, ``u_min > u_max``, ``theta_max_deg`` outside (0, 90) or
        ``Delta_phi`` above 2 (|cos φ - 1| <= 2).
    """
    if not isinstance(values, dict):
        raise InputError(f"{where}: expected a table of bounds ({', '.join(BOUND_NAMES)})")
    unknown = [k for k in values if k not in BOUND_NAMES]
    if unknown:
        raise InputError(f"{where}: unknown key(s) {', '.join(map(repr, unknown))}; the keys are "
                         f"{', '.join(BOUND_NAMES)}")
    out = {}
    for k in (k for k in BOUND_NAMES if k in values):
        v = values[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InputError(f"{where}: '{k}' must be a finite number, got {v!r}")
        if v < 0:
            raise InputError(f"{where}: '{k}' = {v:g} must be >= 0 (it bounds an absolute value)")
        out[k] = float(v)
    missing = [k for k in BOUND_NAMES if k not in values]
    if missing:
        raise InputError(f"{where}: missing key(s) {', '.join(missing)}")
    out = {k: out[k] for k in BOUND_NAMES}
    if out["u_min"] > out["u_max"]:
        raise InputError(f"{where}: 'u_min' = {out['u_min']:g} is above 'u_max' = {out['u_max']:g}")
    if not 0 < out["theta_max_deg"] < 90:
        raise InputError(f"{where}: 'theta_max_deg' = {out['theta_max_deg']:g} must be in (0, 90) deg")
    if out["Delta_phi"] > 2:
        raise InputError(f"{where}: 'Delta_phi' = {out['Delta_phi']:g} bounds |cos(phi) - 1| and cannot exceed 2")
    return out


def load_bounds(path) -> dict:
    """Read a bounds TOML file (flat ``key = number`` lines, keys :data:`BOUND_NAMES`).

    Parameters
    ----------
    path : str or pathlib.Path

    Returns
    -------
    dict
        Validated bounds (:func:`validate_bounds`).

    Raises
    ------
    InputError
        File missing, TOML syntax error, or invalid content (key named).
    """
    path = pathlib.Path(path)
    data = read_toml(path, "bounds file")
    return validate_bounds(data, str(path))


@functools.lru_cache(maxsize=1)
def _default_bounds_cached():
    text = resources.files(__package__).joinpath(DEFAULT_BOUNDS_FILE).read_text()
    return json.dumps(validate_bounds(tomllib.loads(text), DEFAULT_BOUNDS_FILE))


def default_bounds() -> dict:
    """The default bounds: the packaged ``bounds_default.toml`` (each value's source is commented there).

    Returns
    -------
    dict
        Keys :data:`BOUND_NAMES`.
    """
    return json.loads(_default_bounds_cached())


def default_bounds_path() -> pathlib.Path:
    """Path of the packaged default bounds file (a template for ``--bounds FILE``)."""
    return pathlib.Path(str(resources.files(__package__).joinpath(DEFAULT_BOUNDS_FILE)))


def default_eps():
    """The default ε: ``None``, meaning "chosen by :func:`optimise_eps` for the gains and bounds".

    Returns
    -------
    None
    """
    return None


def _gains(gains) -> dict:
    """Backstepping gains by name, defaults filled in and validated."""
    from .simulate import gain_vector
    vec = gain_vector("backstepping-ndo", dict(gains or {}))
    return dict(zip(GAIN_NAMES, (float(v) for v in vec[: len(GAIN_NAMES)])))


def _eps_partial(eps) -> dict:
    """Validate an ε mapping that may give only some of :data:`EPS_NAMES`."""
    out = {}
    for k, v in dict(eps or {}).items():
        if k not in EPS_NAMES:
            raise InputError(f"unknown epsilon '{k}'; the names are {', '.join(EPS_NAMES)}")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
            raise InputError(f"epsilon {k} = {v!r} must be a positive finite number")
        out[k] = float(v)
    return out


# --------------------------------------------------------------------------------------------
# 1. Symbolic V1..V4 and the V̇4 identity
# --------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class DepthPlaneLyapunov:
    """The closed-loop depth-plane system of the analysis and its Lyapunov functions (SX).

    Attributes
    ----------
    x, t, d_tilde, d, d_dot, gains, table : casadi.SX
        Symbols: 6-DOF state (12), time, NDO error d~ = d - d_hat, true d and
        ḋ (free inputs), gains (k1, k2, k3, L, U0), reference table.
    s, s_dot : casadi.SX
        State ``[x, t, d~]`` and its derivative along the closed loop.
    V : dict
        ``V1..V4`` (Section 3.2).
    V4_dot : casadi.SX
        ``∇V4 · s_dot`` by AD.
    V4_dot_eq30 : casadi.SX
        Eq. 30 with p_d as printed (above eq. 31).
    missing_term : casadi.SX
        ``-k2 α² (cos φ - 1)``, the term the printed p_α (eq. 23) drops.
    terms : dict
        e, alpha, beta, theta_d, theta_d_dot, q_d, x_G, f_q, g_q, guard, p_d.
    """

    x: ca.SX
    t: ca.SX
    d_tilde: ca.SX
    d: ca.SX
    d_dot: ca.SX
    gains: ca.SX
    table: ca.SX
    s: ca.SX
    s_dot: ca.SX
    V: dict
    V4_dot: ca.SX
    V4_dot_eq30: ca.SX
    missing_term: ca.SX
    terms: dict

    def function(self) -> ca.Function:
        """``lyapunov(x, t, d_tilde, d, d_dot, gains[5], table) -> (V1..V4, V4_dot, V4_dot_eq30, missing_term, ...)``.

        Returns
        -------
        casadi.Function
            Outputs ``V1, V2, V3, V4, V4_dot, V4_dot_eq30, missing_term,
            theta_dot, guard``.
        """
        ins = [self.x, self.t, self.d_tilde, self.d, self.d_dot, self.gains, self.table]
        names = ["x", "t", "d_tilde", "d", "d_dot", "gains", "table"]
        theta_dot = ca.jtimes(self.x[IX["theta"]], self.s, self.s_dot)
        outs = [self.V["V1"], self.V["V2"], self.V["V3"], self.V["V4"], self.V4_dot, self.V4_dot_eq30,
                self.missing_term, theta_dot, self.terms["guard"]]
        return ca.Function("lyapunov", ins, outs, names,
                           ["V1", "V2", "V3", "V4", "V4_dot", "V4_dot_eq30", "missing_term", "theta_dot", "guard"])


def depth_plane_lyapunov(params: dict) -> DepthPlaneLyapunov:
    """Build the closed-loop depth-plane system and V1..V4 from the implemented law.

    Parameters
    ----------
    params : dict
        Vehicle parameters by flat name (``Vehicle.params``): the controller's
        model, taken exact (``unc = (1, 1)``).

    Returns
    -------
    DepthPlaneLyapunov

    Notes
    -----
    No saturation (x_G is the law's x_G, eq. 26) and a vanishing |g_q| guard
    (``g_q_min = 1e-12``; the ``guard`` output says whether it is active, it is
    not for |θ| < 70 deg and moderate u q).  The NDO state is set from d~:
    ``F_hat = d_hat - L q`` with ``d_hat = d - d~`` (eq. 14).
    """
    x = ca.SX.sym("x", 12)
    t = ca.SX.sym("t")
    d_tilde = ca.SX.sym("d_tilde")
    d = ca.SX.sym("d")
    d_dot = ca.SX.sym("d_dot")
    g = ca.SX.sym("gains", len(GAIN_NAMES))
    table = ca.SX.sym("table", MAX_SEGMENTS * ROW)
    k1, k2, k3, L, U0 = (g[i] for i in range(5))
    gains = ca.vertcat(g, ca.SX.zeros(laws.N_GAINS - len(GAIN_NAMES)))
    q = x[IX["q"]]
    d_hat = d - d_tilde                                                # d~ = d - d_hat (eq. 15)
    xc = ca.vertcat(laws.ndo_state_for(d_hat, q, L), ca.SX.zeros(laws.N_XC - 1))   # F_hat (eq. 14)
    x_G, _, diag = laws.law("backstepping-ndo", x, xc, t, table, gains, ca.DM([1.0, 1.0]), params, 1e-12, 1)

    x_dot = laws.assumed_state_derivative(x)
    x_dot[IX["q"]] = diag["f_q"] + diag["g_q"] * x_G + d              # eq. 13
    s = ca.vertcat(x, t, d_tilde)
    s_dot = ca.vertcat(x_dot, 1, d_dot - L * d_tilde)                  # eq. 15

    e, alpha, beta = diag["e"], diag["alpha"], diag["beta"]
    V1 = e ** 2 / 2
    V2 = V1 + alpha ** 2 / 2
    V3 = V2 + beta ** 2 / 2
    V4 = V3 + d_tilde ** 2 / 2
    V4_dot = ca.jtimes(V4, s, s_dot)

    theta_d_dot = diag["theta_d_dot"]                                  # the law's, by AD along the model
    th, phi, u, v, w, r = (x[IX[n]] for n in ("theta", "phi", "u", "v", "w", "r"))
    cphi, sphi, cth = ca.cos(phi), ca.sin(phi), ca.cos(th)
    # p_d as printed above eq. 31 (from eqs. 20, 23, 27, 29).
    p_d = (e * (u * (th - ca.sin(th)) + v * cth * sphi + w * cth * cphi + diag["z_d_dot"] * (u / U0 - 1))
           + alpha * ((theta_d_dot + u * e) * (cphi - 1) - r * sphi)
           + alpha * beta * (cphi - 1) + beta * d_tilde + d_tilde * d_dot)
    V4_dot_eq30 = -(u / U0) * k1 * e ** 2 - k2 * alpha ** 2 - k3 * beta ** 2 - L * d_tilde ** 2 + p_d   # eq. 30
    missing = -k2 * alpha ** 2 * (cphi - 1)          # dropped from p_alpha (eq. 23): -k2 α² cos φ is exact
    terms = dict(e=e, alpha=alpha, beta=beta, theta_d=diag["theta_d"], theta_d_dot=theta_d_dot, q_d=diag["q_d"],
                 x_G=x_G, f_q=diag["f_q"], g_q=diag["g_q"], guard=diag["guard"], p_d=p_d)
    return DepthPlaneLyapunov(x, t, d_tilde, d, d_dot, g, table, s, s_dot,
                              dict(V1=V1, V2=V2, V3=V3, V4=V4), V4_dot, V4_dot_eq30, missing, terms)


@functools.lru_cache(maxsize=8)
def _lyapunov_function_cached(params_json):
    return depth_plane_lyapunov(json.loads(params_json)).function()


def lyapunov_function(vehicle) -> ca.Function:
    """The CasADi function of :meth:`DepthPlaneLyapunov.function` for a vehicle (cached).

    Parameters
    ----------
    vehicle : Vehicle

    Returns
    -------
    casadi.Function
    """
    return _lyapunov_function_cached(json.dumps(vehicle.params, sort_keys=True))


# --------------------------------------------------------------------------------------------
# 2. Conditions (34), rho and mu (35), the bound (37)
# --------------------------------------------------------------------------------------------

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
        return {k: _finite_or_none(v) if isinstance(v, float) else v for k, v in dataclasses.asdict(self).items()}


def _finite_or_none(v):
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
    for name, (gain, coef, thr) in zip(condition_names(variant), forms):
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


_IPOPT_OPTS = {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-10,
               "ipopt.max_iter": 500}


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
    g = _gains(gains)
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
    sol1 = nlp1(x0=y0 + [0.0], lbx=lby + [-ca.inf], ubx=uby + [ca.inf], lbg=0, ubg=ca.inf)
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
    sol2 = nlp2(x0=list(z1[:-1]) + [best / 2], lbx=lby + [1e-9], ubx=uby + [ca.inf], lbg=0, ubg=ca.inf)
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
        return all(c.ok for c in self.conditions)

    def as_dict(self) -> dict:
        """JSON-ready: ``conditions, eps, bounds, rho, mu, ultimate_bound`` plus gains, variant, solver."""
        return {"conditions": [c.as_dict() for c in self.conditions], "eps": self.eps, "bounds": self.bounds,
                "rho": _finite_or_none(self.rho), "mu": _finite_or_none(self.mu),
                "ultimate_bound": None if self.ultimate_bound is None else _finite_or_none(self.ultimate_bound),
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
    g = _gains(gains)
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
    return GainCheck(conds, g, e, b, variant, rho, mu, bound, solver is not None, solver)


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
    from .simulate import gain_vector, run_gains
    if laws.family(controller) != "backstepping":
        return []
    vec = gain_vector(controller, gain_overrides) if vehicle is None else run_gains(vehicle, controller, gain_overrides)
    gains = dict(zip(laws.GAIN_NAMES["backstepping"], vec))
    return [c for c in check_conditions(gains, default_eps(), default_bounds()) if not c.ok]


# --------------------------------------------------------------------------------------------
# 3. Along a 6-DOF closed-loop run
# --------------------------------------------------------------------------------------------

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
                           "q_d_dot_error": _finite_or_none(self.q_d_dot_error), "failure": self.failure}
        return out


def _simulate(vehicle, ref, settings, backend):
    """Run the closed loop: generated C when available (and asked), else the interpreted step.

    ``auto`` uses :func:`auvdepth.codegen.runner.simulate` (generated C) when
    the build succeeds, and falls back to
    :func:`auvdepth.control.simulate.simulate_interpreted` otherwise (the
    returned backend name says which ran).
    """
    from ..codegen.runner import simulate
    from ..errors import BuildError
    from .simulate import simulate_interpreted
    if backend in ("auto", "generated"):
        try:
            return simulate(vehicle, ref, settings, backend="generated"), "generated"
        except BuildError as err:
            if backend == "generated":
                raise
            return simulate_interpreted(vehicle, ref, settings), f"interpreted (generated C failed: {err})"
    return simulate_interpreted(vehicle, ref, settings), "interpreted"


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
        jumps = [n for n, a, b in zip(names, left, right) if abs(a - b) > 1e-6 * (1 + abs(b))]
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
           "n_window": int(len(iw)), "n_assumptions_hold": int(hold.sum()),
           "worst_margin_assumptions_hold": float(np.min(margin[hold])) if hold.any() else None,
           "holds_where_assumptions_hold": bool(np.all(margin[hold] >= 0)) if hold.any() else None}
    # Restarted: on every maximal interval of the window where all assumptions hold, Ω(0) := Ω(start).
    ok = win & all_hold
    edges = np.diff(np.concatenate([[0], ok.astype(int), [0]]))
    starts, ends = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]
    worst, worst_t = math.inf, math.nan
    for a, b in zip(starts, ends):
        m = omega[a] * np.exp(-rho * (t[a:b] - t[a])) + bound - omega[a:b]
        j = int(np.argmin(m))
        if m[j] < worst:
            worst, worst_t = float(m[j]), float(t[a + j])
    out["restarted"] = {"n_intervals": int(len(starts)), "worst_margin": worst if starts.size else None,
                        "worst_margin_t": worst_t if starts.size else None,
                        "holds": bool(worst >= 0) if starts.size else None}
    return out


def check_run(result, vehicle, gains=None, eps=None, variant: str = "printed",
              t_from: float = DEFAULT_T_FROM, backend: str = "interpreted") -> RunCheck:
    """Measure the bounds along a run, evaluate eqs. 34-35 with them, and check eq. 37 at every sample.

    Parameters
    ----------
    result : SimResult
        A ``backstepping-ndo`` run, not decimated.
    vehicle : Vehicle
    gains : mapping, optional
        Default: the run's gains.
    eps : mapping, optional
        Fixed ε (others optimised).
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

    What to expect (composite scenario, paper's gains): the conditions hold,
    but after each ż_d kink θ_d jumps by Δż_d/U0, the law asks for far more
    than the counterweight's travel, and ‖Ω‖ grows to several times its
    value at t_from while saturated, so eq. 37 from t_from fails there; the
    restarted form holds.  The ultimate bound itself (a fraction of a metre
    to metres on ‖Ω‖) is orders of magnitude above the centimetre-level
    tracking error: it is a valid but loose bound.
    """
    if result.settings.controller != "backstepping-ndo":
        raise InputError("the Lyapunov analysis is for the backstepping-ndo controller")
    if result.settings.decimate != 1:
        raise InputError("check_run needs an undecimated run (finite differences of d and q_d)")
    if gains is None:
        from .simulate import run_gains
        gains = dict(zip(GAIN_NAMES, run_gains(vehicle, result.settings.controller, result.settings.gains)[:5]))
    bounds = measure_bounds(result, t_from)
    gc = analyse(gains, eps, bounds, variant)

    t = result.t
    win = t >= t_from
    c = result.col
    omega = np.sqrt(c("e") ** 2 + c("alpha") ** 2 + c("beta") ** 2 + (c("d") - c("d_hat")) ** 2)   # ‖Ω‖

    terms = _sample_terms(result)
    kinks = [k for k in reference_kinks(result.reference) if k["t"] <= t[-1]]
    at_kink = np.zeros_like(t, dtype=bool)
    for k in kinks:
        at_kink[int(np.searchsorted(t, k["t"] - 1e-9))] = True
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
    all_hold = np.ones_like(t, dtype=bool)
    assumptions = []
    for name, bad in checks.items():
        bad = np.nan_to_num(bad, nan=0).astype(bool)
        all_hold &= ~bad
        assumptions.append({"name": name, "fraction_run": float(bad.mean()),
                            "fraction_window": float(bad[win].mean())})

    eq37 = None
    if gc.ultimate_bound is not None:
        eq37 = _eq37_margins(t, omega, win, all_hold, gc.rho, gc.ultimate_bound)

    # q_d_dot used in eq. 26 against the finite-difference derivative of the recorded q_d
    # (steps across a reference kink excluded: q_d jumps there).
    q_d = c("q_d")
    q_err = np.full_like(q_d, np.nan)
    q_err[:-1] = np.abs(np.diff(q_d) / np.diff(t) - c("q_d_dot")[:-1])
    q_err[np.nonzero(at_kink)[0] - 1] = np.nan
    ok_w = win & np.isfinite(q_err)
    q_err_sup = float(np.max(q_err[ok_w])) if ok_w.any() else math.nan
    return RunCheck(result.reference.name, float(result.settings.t_final), float(t_from), backend, gc, eq37,
                    assumptions, kinks, q_err_sup, result.failure_message())


def from_run(scenario: str, vehicle=None, gains=None, eps=None, variant: str = "printed", t_final=None,
             t_from: float = DEFAULT_T_FROM, uncertainty=None, backend: str = "auto") -> RunCheck:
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
    backend : str
        ``auto`` (generated C if :mod:`auvdepth.codegen.runner` exists, else
        interpreted), ``generated`` or ``interpreted``.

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
    from ..model import load_vehicle
    from .reference import resolve
    from .simulate import SimSettings, uncertainty_scales, validate_settings
    if backend not in ("auto", "generated", "interpreted"):
        raise InputError(f"unknown backend '{backend}'; choose auto, generated or interpreted")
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
    validate_settings(s)
    _gains(s.gains)
    result, used = _simulate(vehicle, ref, s, backend)
    if result.fail_code and result.fail_time < t_from:
        raise SimulationError(f"{result.failure_message()}; nothing to measure at t >= {t_from:g} s")
    return check_run(result, vehicle, gains=None, eps=eps, variant=variant, t_from=t_from, backend=used)
