"""A certified region of attraction of ``backstepping-ndo-rate`` under the shifter's rate limit.

The reduced model (``docs/rate_aware_law.md`` §4, ``docs/guide/stability.md``)
is the closed-loop depth plane of :func:`.lyapunov_rate.rate_law_lyapunov`
at a constant reference depth, with v = r = φ = 0 and d = ḋ = 0, and the
surge and heave speeds u, w **free parameters** in an :class:`Envelope`
(each constant in time: u̇ = ẇ = 0 in V̇ and in ẋ_m,cmd).  The state is
y = (e, θ, q, d̃).

:func:`certify` proves a level ``c_cert``: at every (y, u, w) of the envelope
with V < c_cert,

- the commanded shifter speed obeys |ẋ_m,cmd| < R and the command lies
  inside the travel (so the rate limiter and the travel stop never act and
  the closed loop is the analysed one), and
- V̇ < 0, except inside the small ball V < ``ball`` around the origin where
  the heave term w cos θ of θ_d leaves a residual p_e ≠ 0.

Method: best-first branch-and-bound over boxes of (y, u, w).  On each box,
V, V̇, ẋ_m,cmd/R and the travel use are enclosed by interval arithmetic over
the law's CasADi expression graph (:mod:`.interval`: the natural enclosure
intersected with the mean-value form on the AD Jacobian).  A box is settled
when every constraint holds on it, or when V ≥ an actual violating point's V
there.  ``c_cert`` is the smallest lower bound of V over the boxes not
settled; each point below it was proven good.  The search box of y is
chosen to contain the sublevel set (its faces count as violations), so the
connected component of {V < c_cert} that contains the origin is inside it.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time

import casadi as ca
import numpy as np

from ..errors import InputError
from ..model.dynamics import IX
from . import laws
from .interval import IntervalFunction, MeanValueForm, SecondOrderForm
from .lyapunov_rate import GAIN_NAMES, decay_rate, rate_lyapunov_function
from .reference import constant

#: Default budget of :func:`certify`: boxes enclosed (about 35 s on the development machine).
MAX_ENCLOSED = 140_000
#: c_ball / c_hint: V̇ < 0 is proven for c_ball <= V < c_cert (inside, the heave term moves the equilibrium).
BALL_FRACTION = 1e-2
#: Half-width of the search box in η at u fixed, in units of √(2 c_hint) (times (u_hi/u_lo)² with u free).
SEARCH_MARGIN = 1.5
#: Names of the branch-and-bound coordinates: the state y, then the parameters.
COORDINATES = ("e", "theta", "q", "d_tilde", "u", "w")


@dataclasses.dataclass(frozen=True)
class Envelope:
    """Ranges of the parameters the reduced model leaves free (constant in time).

    Attributes
    ----------
    u_lo, u_hi : float
        Surge speed range, m/s.
    w_max : float
        Largest heave speed |w|, m/s.
    """

    u_lo: float
    u_hi: float
    w_max: float

    @classmethod
    def from_bounds(cls, bounds: dict, U0: float, heave: bool = True) -> Envelope:
        """u in [u_min, u_max] of a bounds file widened to contain U0; |w| <= Delta_w (w = 0 without ``heave``)."""
        return cls(min(bounds["u_min"], U0), max(bounds["u_max"], U0), bounds["Delta_w"] if heave else 0.0)

    @classmethod
    def frozen(cls, U0: float) -> Envelope:
        """u = U0, w = 0: the constant-depth operating point of the earlier (frozen) analysis."""
        return cls(U0, U0, 0.0)

    def as_dict(self) -> dict:
        """JSON-ready."""
        return dataclasses.asdict(self)


def region_function(vehicle, gains: dict, gamma: float, rate: float, depth: float = 20.0,
                    to_state: np.ndarray | None = None) -> ca.Function:
    """``region(z[6]) -> [V, V_dot, x_m_cmd_dot / R, (x_m_cmd - mid) / half_travel, residual, guard, ζ (4), χ (4)]``.

    z = (η, u, w) with y = (e, θ, q, d̃) = y*(u, w) + ``to_state`` η (identity by default;
    :func:`ellipsoid_map`); depth + e is the depth, v = r = φ = 0, d = ḋ = 0.
    The rate and travel constraints hold where entries 2 and 3 lie in (−1, 1).  V_dot is V̇ by AD;
    ``residual`` is V̇ + ξᵀQ(u)ξ built from its terms (:class:`.lyapunov_rate.RateLawLyapunov`),
    so V̇ <= -λ V + residual with λ = :func:`.lyapunov_rate.decay_rate` over the u range;
    ``guard`` is 1 where the |g_q| guard of eq. 26 acts (the identity then fails), else 0;
    ζ = (e, √γ α, √γ β, √γ d̃), so that V = |ζ|²/2 exactly; χ (:func:`quadratic_factors`), so that
    V̇ = −|χ|² + residual exactly.  SX.
    """
    f = rate_lyapunov_function(vehicle)
    z = ca.SX.sym("z", 6)
    y = equilibrium(gains, z[4], z[5]) + ca.mtimes(ca.DM(np.eye(4) if to_state is None else to_state), z[:4])
    x = ca.SX.zeros(12)
    x[IX["z"]], x[IX["theta"]], x[IX["q"]], x[IX["u"]], x[IX["w"]] = depth + y[0], y[1], y[2], z[4], z[5]
    g = ca.DM([gains[n] for n in GAIN_NAMES])
    out = f(x, 0, y[3], 0, 0, g, gamma, ca.DM(constant(depth).table()))
    V, V_dot, x_m, x_m_dot, e, alpha, beta, guard, residual = (out[i] for i in (0, 1, 3, 4, 5, 6, 7, 8, 9))
    lo_t, hi_t = vehicle["x_m_min"], vehicle["x_m_max"]
    mid, half = (hi_t + lo_t) / 2, (hi_t - lo_t) / 2
    zeta = ca.vertcat(e, math.sqrt(gamma) * ca.vertcat(alpha, beta, y[3]))
    return ca.Function("region", [z], [ca.vertcat(V, V_dot, x_m_dot / rate, (x_m - mid) / half, residual, guard,
                                                  zeta, quadratic_factors(gains, gamma, z[4], e, alpha, beta,
                                                                          y[3]))], ["z"], ["values"])


def quadratic_factors(gains: dict, gamma: float, u, e, alpha, beta, d_tilde):
    """χ (4) with |χ|² = ξᵀQ(u)ξ, ξ = (e, α, β, d̃): Q's two 2×2 blocks completed to squares (LDLᵀ by hand).

    k1 e² + u e α + γ k2 α² = k1 (e + u α / (2 k1))² + (γ k2 − u²/(4 k1)) α², and
    γ (k3 β² − β d̃ + L d̃²) = γ k3 (β − d̃/(2 k3))² + γ (L − 1/(4 k3)) d̃².  Valid (real) where Q(u) ≻ 0, i.e.
    R1-R3 hold at u; :func:`certify` uses it only then.  V̇ = −|χ|² + residual exactly, and
    the enclosure of |χ|² from χ's is far tighter than λ V where Q's eigenvalues spread (w ≠ 0).
    """
    k1, k2, k3, L = (gains[n] for n in ("k1", "k2", "k3", "L"))
    return ca.vertcat(math.sqrt(k1) * (e + u * alpha / (2 * k1)),
                      ca.sqrt(ca.fmax(gamma * k2 - u ** 2 / (4 * k1), 0)) * alpha,
                      math.sqrt(gamma * k3) * (beta - d_tilde / (2 * k3)),
                      math.sqrt(max(gamma * (L - 1 / (4 * k3)), 0.0)) * d_tilde)


def bound_function(fn: ca.Function) -> ca.Function:
    """``(ζ (4), residual, rate use, travel use, χ (4))`` of ``region``: what the branch-and-bound encloses.

    V is enclosed as |ζ|²/2 from the enclosures of ζ: ζ ≈ η, so its mean-value enclosure is tight
    where V's own (a sum of squares that all vanish at the origin) is not.
    """
    z = ca.SX.sym("z", 6)
    return ca.Function("region_bounds", [z], [fn(z)[[6, 7, 8, 9, 4, 2, 3, 10, 11, 12, 13]]])


def violates(values: np.ndarray, ball: float) -> np.ndarray:
    """Points (columns of ``region``'s output) where the rate or travel limit acts or V̇ >= 0 outside the ball."""
    V, V_dot, rate_use, travel_use = values[:4]
    return (np.abs(rate_use) >= 1) | (np.abs(travel_use) >= 1) | ((V_dot >= 0) & (ball <= V))


def equilibrium(gains: dict, u, w, iterations: int = 4):
    """y* = (0, θ*, 0, 0): θ* = θ_d(e = 0, θ*, u, w), by a few fixed-point steps (contraction ≈ |w|/u).

    The error origin moves with w (θ_d holds the heave term w cos θ); centring the boxes there
    keeps the sublevel sets inside the search box for every w.  Any explicit y* is rigorous (it
    only places the boxes); a few steps make it near-exact.
    """
    theta = ca.SX(0)
    for _ in range(iterations):
        theta = laws.rate_theta_d(0, 0, theta, u, w, gains["k1"], gains["theta_max"], gains["u_min"])
    return ca.vertcat(0, theta, 0, 0)


def ellipsoid_map(vehicle, gains: dict, gamma: float, depth: float = 20.0) -> np.ndarray:
    """M with y = M η, in which V = |η|²/2 + O(|η|³) at u = U0, w = 0: the sublevel sets are near-balls.

    M = J⁻¹ diag(1, γ^-½, γ^-½, γ^-½), J = ∂(e, α, β, d̃)/∂y at the origin (by AD).  Boxes in η
    fit the skewed ellipsoid {V < c} of y far better than boxes in y.
    """
    f = rate_lyapunov_function(vehicle)
    y = ca.SX.sym("y", 4)
    x = ca.SX.zeros(12)
    x[IX["z"]], x[IX["theta"]], x[IX["q"]], x[IX["u"]] = depth + y[0], y[1], y[2], vehicle["U0"]
    g = ca.DM([gains[n] for n in GAIN_NAMES])
    out = f(x, 0, y[3], 0, 0, g, gamma, ca.DM(constant(depth).table()))
    xi = ca.vertcat(out[5], out[6], out[7], y[3])
    J = np.array(ca.Function("xi_jac", [y], [ca.jacobian(xi, y)])(np.zeros(4)))
    return np.linalg.solve(J, np.diag([1.0] + [gamma ** -0.5] * 3))


def search_box(c_hint: float, envelope: Envelope, margin: float = 1.5):
    """Box of (η, u, w): |η_i| <= margin √(2 c_hint), u and w over the envelope.

    It holds {V < margin² c_hint} where V ≈ |η|²/2; the branch-and-bound treats its faces as
    violations, so a box too small shows as ``binding = "search box"``, never as a wrong answer.
    """
    half = np.full(4, margin * math.sqrt(2 * c_hint))
    lo = np.concatenate([-half, [envelope.u_lo, -envelope.w_max]])
    hi = np.concatenate([half, [envelope.u_hi, envelope.w_max]])
    return lo, hi


@dataclasses.dataclass
class Certificate:
    """The result of :func:`certify`.

    Attributes
    ----------
    c_cert : float
        Proven level: at every (y, u, w) of the envelope with V < c_cert the commanded shifter
        speed is below the limit and the command inside the travel, and (with ``vdot_proven``)
        V̇ < 0 unless V < ``c_ball``.
    c_upper : float
        Smallest V at a violating point found (an upper bound of the true level).
    c_ball : float or None
        With ``vdot_proven``: V̇ < 0 is proven for c_ball <= V < c_cert.
    vdot_proven : bool
        Whether V̇ < 0 was part of the proof (else it is only sampled: :func:`.region_estimate.check_inside`).
    decay_rate : float
        λ of V̇ <= -λ V + residual on the envelope's u range (:func:`.lyapunov_rate.decay_rate`).
    binding : str
        What limits c_cert: ``rate``, ``travel``, ``V_dot``, ``search box`` or ``budget``.
    tolerance : float
        Relative gap (c_upper - c_cert) / c_upper at which the search stops.
    gap : float
        The final relative gap.
    converged : bool
        True when the gap reached ``tolerance`` (not stopped by the time or box budget).
    n_boxes, n_evaluated : int
        Boxes left open at the end, boxes enclosed in all.
    seconds : float
    envelope : Envelope
    box_lo, box_hi : list
        The search box of (η, u, w).
    """

    c_cert: float
    c_upper: float
    c_ball: float | None
    vdot_proven: bool
    decay_rate: float
    binding: str
    tolerance: float
    gap: float
    converged: bool
    n_boxes: int
    n_evaluated: int
    seconds: float
    envelope: Envelope
    box_lo: list
    box_hi: list

    def as_dict(self) -> dict:
        """JSON-ready, with ``method``."""
        out = dataclasses.asdict(self)
        out["method"] = ("interval branch-and-bound over boxes of (eta, u, w), y = y*(u, w) + M eta: natural and "
                         "mean-value enclosures of V, the commanded shifter speed and travel"
                         + (" and of the residual of V_dot = -xi' Q(u) xi + residual, xi' Q xi bounded below by lambda V"
                            + (" and by |chi|^2 enclosed" if self.envelope.w_max > 0 else "") if self.vdot_proven else "")
                         + " (control/interval.py, control/region.py)")
        return out


def _enclose(form, lo, hi):
    """Enclosures (5, n) of (V, residual, rate use, travel use, ξᵀQξ) on the boxes, and the Jacobian (for the split).

    V = |ζ|²/2 and ξᵀQξ = |χ|² from the enclosures of ζ and χ (only their lower ends of ξᵀQξ are
    used); the Jacobian's V row is bounded by Σ_k |ζ_k| |∂ζ_k/∂z_i|.
    """
    ((zlo, zhi),), ((jlo, jhi),) = form.with_jacobian(lo, hi)
    v_lo, v_hi, mag = _sum_squares(zlo[:4], zhi[:4], 0.5)
    q_lo, q_hi, _ = _sum_squares(zlo[7:], zhi[7:], 1.0)
    vlo, vhi = np.vstack([v_lo, zlo[4:7], q_lo]), np.vstack([v_hi, zhi[4:7], q_hi])
    m = zlo.shape[0]
    jmag = np.maximum(np.abs(jlo), np.abs(jhi)).reshape(6, m, -1)          # entry i m + k: ∂o_k/∂z_i
    jv = np.einsum("ikn,kn->in", jmag[:, :4], mag)[:, None]
    jac = np.concatenate([jv, jmag[:, 4:7]], axis=1).reshape(6 * 4, -1)
    return vlo, vhi, (-jac, jac)


def _sum_squares(lo, hi, factor):
    """Enclosure of factor · Σ_k x_k² from the enclosures [lo_k, hi_k] (rounded outward), and max |x_k|."""
    mig = np.where((lo > 0) | (hi < 0), np.minimum(np.abs(lo), np.abs(hi)), 0.0)
    mag = np.maximum(np.abs(lo), np.abs(hi))
    s_lo = np.nextafter(factor * np.sum(np.nextafter(mig * mig, -np.inf), axis=0) * (1 - 1e-15), -np.inf)
    s_hi = np.nextafter(factor * np.sum(np.nextafter(mag * mag, np.inf), axis=0) * (1 + 1e-15), np.inf)
    return s_lo, s_hi, mag


def _split(lo, hi, smear):
    """Bisect every box across the coordinate of the largest smear |∂F/∂x_i| width_i."""
    k = np.argmax(smear, axis=0)
    n = lo.shape[1]
    mid = 0.5 * (lo[k, np.arange(n)] + hi[k, np.arange(n)])
    lo2, hi2 = np.concatenate([lo, lo], axis=1), np.concatenate([hi, hi], axis=1)
    hi2[k, np.arange(n)] = mid
    lo2[k, n + np.arange(n)] = mid
    return lo2, hi2


def _proven(vlo, vhi, ball, decay, exact_quadratic=False):
    """(4, n): V (never "proven"), V̇ < 0, rate, travel.

    V̇ = −ξᵀQξ + residual < 0 where residual's upper end lies below the larger of two lower bounds of
    ξᵀQξ: λ V_lo (the decay rate) and, with ``exact_quadratic``, |χ|²'s lower end (valid only where Q(u) ≻ 0
    on the envelope: decay > 0); or inside the ball.
    """
    # λ V_lo rounded down: V_lo >= 0, and the product's rounding error is below one ulp
    quad_lo = np.nextafter(decay * np.maximum(vlo[0], 0.0), -np.inf)
    if exact_quadratic and decay > 0:
        quad_lo = np.maximum(quad_lo, vlo[4])
    vdot_ok = (vhi[1] < quad_lo) | (vhi[0] < ball)
    return np.vstack([np.zeros_like(vdot_ok), vdot_ok, (vlo[2] > -1) & (vhi[2] < 1), (vlo[3] > -1) & (vhi[3] < 1)])


def _binding(proven, vhi, ball, on_face):
    if on_face:
        return "search box"
    if not proven[2]:
        return "rate"
    if not proven[3]:
        return "travel"
    return "V_dot" if vhi[0] >= ball else "rate"


def _local_scale(proof, vlo):
    """The smear's scale per output: V̇'s, with heave, is what V̇ must beat on the box (λ V_lo or |χ|²'s lower end).

    With heave the residual's enclosure is loosest across w, and near the ball a global scale (λ c_hint)
    lets V's smear choose the cut; the local scale makes the residual's Jacobian choose it there.
    """
    if not proof["exact_quadratic"]:
        return proof["scale"]
    scale = np.repeat(proof["scale"][:, None], vlo.shape[1], axis=1)
    scale[1] = np.maximum(np.maximum(proof["decay"] * vlo[0], vlo[4]), 1e-12)
    return scale


def _smear(jlo, jhi, lo, hi, scale, active):
    """max over the outputs not yet proven of |J_ki| (hi_i - lo_i) / scale_k, per coordinate (6, n)."""
    width = hi - lo
    m = len(scale)
    mag = np.maximum(np.abs(jlo), np.abs(jhi))                  # (6 m, n): entry i m + k is ∂F_k/∂z_i
    weight = active / (scale[:, None] if scale.ndim == 1 else scale)
    out = np.zeros_like(lo)
    for i in range(6):
        out[i] = np.max(mag[i * m:(i + 1) * m] * weight, axis=0) * width[i]
    return np.nan_to_num(out, nan=np.inf)


class _OpenBoxes:
    """The boxes not settled yet: bounds, V's lower bound, whether on a face of the search box, smear."""

    def __init__(self):
        self.lo, self.hi, self.v = np.zeros((6, 0)), np.zeros((6, 0)), np.zeros(0)
        self.face, self.smear = np.zeros(0, dtype=bool), np.zeros((6, 0))

    def _select(self, idx):
        self.lo, self.hi, self.v, self.face, self.smear = (a[..., idx] for a in (self.lo, self.hi, self.v,
                                                                                  self.face, self.smear))

    def add(self, lo, hi, v, face, smear, c_upper):
        """Add boxes and drop every box whose V lower bound reached ``c_upper``."""
        self.lo, self.hi = np.concatenate([self.lo, lo], axis=1), np.concatenate([self.hi, hi], axis=1)
        self.v, self.face = np.concatenate([self.v, v]), np.concatenate([self.face, face])
        self.smear = np.concatenate([self.smear, smear], axis=1)
        self._select(self.v < c_upper)

    def pop_lowest(self, n):
        """Remove and return (lo, hi, face, smear) of the n boxes of lowest V lower bound."""
        order = np.argsort(self.v)
        take = order[:n]
        out = (self.lo[:, take], self.hi[:, take], self.face[take], self.smear[:, take])
        self._select(order[n:])
        return out


def _search(form, point, box, c_hint, proof, limits, rate, progress):
    """The branch-and-bound loop of :func:`certify`: ``(open boxes, c_cert, c_upper, gap, boxes enclosed)``."""
    t0 = time.perf_counter()
    (box_lo, box_hi), ball, decay = box, proof["ball"], proof["decay"]
    lo, hi = _param_slices(box_lo, box_hi, limits["slices"])
    face = np.ones(lo.shape[1], dtype=bool)
    boxes, c_upper, n_eval, last_print = _OpenBoxes(), float(c_hint), 0, -math.inf
    while True:
        vlo, vhi, jac = _enclose(form, lo, hi)
        n_eval += lo.shape[1]
        c_upper = min(c_upper, _point_upper(point, lo, hi, ball, limits["batch"] * 2))
        proven = _proven(vlo, vhi, ball, decay, proof["exact_quadratic"])
        retry = ~proven[1] & (vlo[0] >= ball) & (vlo[0] < c_upper)
        if retry.any():                          # the second-order form, only where the first-order one failed
            (_, r_hi), = proof["second_order"](lo[:, retry], hi[:, retry])
            vhi[1, retry] = np.minimum(vhi[1, retry], r_hi[0])
            proven = _proven(vlo, vhi, ball, decay, proof["exact_quadratic"])
        keep = ~(proven[1:].all(axis=0) & ~face) & (vlo[0] < c_upper)
        active = ~proven
        active[1] &= vlo[0] >= ball            # a box reaching into the ball: shrink it (V), not V̇'s enclosure
        smear = _smear(*jac, lo, hi, _local_scale(proof, vlo), active)
        boxes.add(lo[:, keep], hi[:, keep], vlo[0, keep], face[keep], smear[:, keep], c_upper)
        c_cert = max(min(float(boxes.v.min()), c_upper) if boxes.v.size else c_upper, 0.0)   # V >= 0
        gap = (c_upper - c_cert) / c_upper
        now = time.perf_counter() - t0
        stop = (gap <= limits["tolerance"] or n_eval >= limits["max_enclosed"] or now > limits["time_budget"]
                or boxes.v.size > limits["max_boxes"] or not boxes.v.size)
        if progress is not None and (now - last_print > 2.0 or stop):
            print(f"  certificate, shifter {rate:g} m/s: c_cert in [{c_cert:.4g}, {c_upper:.4g}], gap "
                  f"{100 * gap:.1f} %, {boxes.v.size} open boxes, {n_eval} enclosed, {now:.1f} s",
                  file=progress, flush=True)
            last_print = now
        if stop:
            return boxes, c_cert, c_upper, gap, n_eval
        lo, hi, face, smear = boxes.pop_lowest(limits["batch"])
        lo, hi = _split(lo, hi, smear)
        face = np.concatenate([face, face]) & np.any((lo[:4] <= box_lo[:4, None]) | (hi[:4] >= box_hi[:4, None]),
                                                     axis=0)


def _check_guard(fn, box_lo, box_hi):
    """Refuse a search box on which the |g_q| guard of eq. 26 may act (the V̇ identity would not hold)."""
    z = ca.SX.sym("z", 6)
    (_, g_hi), = IntervalFunction(ca.Function("guard", [z], [fn(z)[5]]))(box_lo, box_hi)
    if np.any(g_hi > 0):
        raise InputError("the |g_q| guard of eq. 26 may act inside the certificate's search box: the analysis "
                         "needs g_q bounded away from zero there (a smaller level hint or a narrower envelope)")


def certify(vehicle, gains: dict, gamma: float, rate: float, envelope: Envelope, c_hint: float,
            depth: float = 20.0, tolerance: float = 0.1, ball_fraction: float = BALL_FRACTION, batch: int = 4096,
            max_enclosed: int = MAX_ENCLOSED, time_budget: float = 300.0, max_boxes: int = 2_000_000,
            progress=sys.stderr, prove_vdot: bool = True, slices: tuple = (1, 1), c_ball: float | None = None,
            margin: float | None = None) -> Certificate:
    """Prove a level c_cert of V below which no point of the envelope meets the rate limit or travel end.

    Parameters
    ----------
    vehicle, gains, gamma, rate, envelope : Vehicle, dict, float, float, Envelope
        The vehicle; all the gains of ``backstepping-ndo-rate``; V's weight; the shifter speed limit R, m/s.
    c_hint : float
        V at a known violating point (the sampled estimate): sizes the search box and starts the upper bound.
    depth : float
        Reference depth of the operating point, m.
    tolerance : float
        Stop when (c_upper - c_cert) / c_upper <= tolerance.
    ball_fraction : float
        With ``prove_vdot``: V̇ < 0 is proven for V >= c_ball = ball_fraction · c_hint.
    batch, max_enclosed, time_budget, max_boxes : int, int, float, int
        Boxes split per round; the budget in boxes enclosed (a count: the result does not depend on the
        load); wall-clock seconds and open boxes at most.  A stopped search keeps its bound.
    progress : file or None
        Where a progress line every 2 s goes.
    prove_vdot : bool
        Also prove V̇ < 0 (outside the ball), from V̇ <= -λ V + residual with the residual enclosed.
    slices : (int, int)
        Initial cuts of u and w.
    c_ball, margin : float, optional
        The ball, overriding ``ball_fraction`` (:func:`.region_check.ball_level` computes it from the
        sampled V̇ >= 0 points); the search box's half-width in √(2 c_hint) (:func:`search_box`), default
        :data:`SEARCH_MARGIN` (u_hi/u_lo)²: M is built at U0, and θ_d's k1 e/u stretches {V < c} at a lower u.
    """
    _check_inputs(c_hint, envelope)
    if margin is None:
        margin = SEARCH_MARGIN * (envelope.u_hi / envelope.u_lo) ** 2
    t0, fn = time.perf_counter(), region_function(vehicle, gains, gamma, rate, depth, ellipsoid_map(vehicle, gains, gamma, depth))
    form, point = MeanValueForm(bound_function(fn)), fn.map(batch * 2)
    box_lo, box_hi = search_box(c_hint, envelope, margin)
    _check_guard(fn, box_lo, box_hi)
    decay = decay_rate(gains, envelope.u_hi, gamma, envelope.u_lo) * (1 - 1e-9)
    # without prove_vdot the ball is everything: V̇ is neither proven nor counted as a violation
    ball = (ball_fraction * c_hint if c_ball is None else c_ball) if prove_vdot else math.inf
    z = ca.SX.sym("z", 6)
    # |χ|² with heave only: it changes the frozen and surge searches' paths (and their committed numbers) for nothing
    proof = dict(ball=ball, decay=decay, exact_quadratic=envelope.w_max > 0 and decay > 0,
                 scale=np.array([c_hint, max(decay * c_hint, 1e-12), 1.0, 1.0]),
                 second_order=SecondOrderForm(ca.Function("residual", [z], [fn(z)[4]])))
    boxes, c_cert, c_upper, gap, n_eval = _search(
        form, point, (box_lo, box_hi), c_hint, proof,
        dict(tolerance=tolerance, batch=batch, max_enclosed=max_enclosed, time_budget=time_budget,
             max_boxes=max_boxes, slices=slices), rate, progress)
    binding = _final_binding(form, boxes, proof) if gap <= tolerance and boxes.v.size else "budget"
    return Certificate(float(c_cert), float(c_upper), float(ball) if prove_vdot else None, prove_vdot, float(decay),
                       binding, tolerance, float(gap), bool(gap <= tolerance), int(boxes.v.size), int(n_eval),
                       time.perf_counter() - t0, envelope, box_lo.tolist(), box_hi.tolist())


def _check_inputs(c_hint, envelope):
    if not (math.isfinite(c_hint) and c_hint > 0):
        raise InputError(f"the certificate needs a positive level hint, got {c_hint:g}")
    if not envelope.u_lo > 0:
        raise InputError(f"the certificate needs a positive surge speed: the envelope's u_min is {envelope.u_lo:g} m/s "
                         "(u_min in the bounds file)")


def _final_binding(form, boxes, proof):
    """What binds at the open box of lowest V (:func:`_binding`)."""
    j = int(np.argmin(boxes.v))
    wlo, whi, _ = _enclose(form, boxes.lo[:, j:j + 1], boxes.hi[:, j:j + 1])
    proven = _proven(wlo, whi, proof["ball"], proof["decay"], proof["exact_quadratic"])
    return _binding(proven[:, 0], whi[:, 0], proof["ball"], bool(boxes.face[j]))


def _param_slices(box_lo, box_hi, slices):
    """The search box cut into slices[0] × slices[1] boxes along u and w (widths zero: one slice)."""
    edges = [np.linspace(box_lo[4 + i], box_hi[4 + i], (slices[i] if box_hi[4 + i] > box_lo[4 + i] else 1) + 1)
             for i in range(2)]
    cells = [(a, b, c, d) for a, b in zip(edges[0][:-1], edges[0][1:], strict=True)
             for c, d in zip(edges[1][:-1], edges[1][1:], strict=True)]
    lo = np.array([np.concatenate([box_lo[:4], [a, c]]) for a, _, c, _ in cells]).T
    hi = np.array([np.concatenate([box_hi[:4], [b, d]]) for _, b, _, d in cells]).T
    return lo, hi


def _point_upper(point, lo, hi, ball, n_map):
    """Smallest V at a box centre that violates (pointwise, in floating point): an upper bound of the level."""
    mid = 0.5 * (lo + hi)
    best = math.inf
    for s in range(0, mid.shape[1], n_map):
        chunk = mid[:, s:s + n_map]
        pad = n_map - chunk.shape[1]
        full = np.pad(chunk, ((0, 0), (0, pad)), mode="edge") if pad else chunk
        vals = np.array(point(full))[:, : chunk.shape[1]]
        bad = violates(vals, ball)
        if bad.any():
            best = min(best, float(vals[0, bad].min()))
    return best
