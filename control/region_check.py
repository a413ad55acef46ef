"""What ``check-gains --controller backstepping-ndo-rate`` reports: conditions, the sampled and the certified region.

:func:`check_rate_law` evaluates R1-R3 (:mod:`.lyapunov_rate`), picks V's
weight γ by the sampled estimate (:mod:`.region_estimate`), certifies the
level at that γ (:mod:`.region`) and checks the certificate on random points
inside it.  The admissible reference step it reports (``step_m``) is the
certified one.
"""

from __future__ import annotations

import math
import sys

import casadi as ca
import numpy as np

from ..errors import InputError, bounded_number
from .closed_loop import SHIFTER_SPEED_RANGE
from .gains import RATE_LAW, gain_vector
from .lyapunov_rate import GAIN_NAMES, GAMMA_FACTORS, rate_conditions
from .region import BALL_FRACTION, MAX_ENCLOSED, Envelope, certify, ellipsoid_map, equilibrium, region_function
from .region_estimate import check_inside, sampled_level, vdot_nonnegative_level

#: Random points of the in-command check of the certificate (the test suite uses 10⁶).
N_CHECK = 50_000
#: c_ball >= BALL_MARGIN × the largest sampled V with V̇ >= 0 (heave moves the equilibrium off the origin).
BALL_MARGIN = 10.0


def ball_level(fn: ca.Function, envelope: Envelope, c_estimate: float) -> dict:
    """The ball of the certificate: max(BALL_FRACTION c_estimate, BALL_MARGIN × c_vdot), c_vdot sampled.

    c_vdot (:func:`.region_estimate.vdot_nonnegative_level`) is the largest V found with V̇ >= 0: no
    smaller ball can hold.  The certificate then proves V̇ < 0 on c_ball <= V < c_cert, so every
    trajectory that starts in V < c_cert enters V < c_ball and stays there (ultimate boundedness).

    Returns
    -------
    dict
        ``c_ball``, ``c_vdot`` (0 without heave: V̇ < 0 at every sampled point), ``vdot_point``.
    """
    found = vdot_nonnegative_level(fn, envelope, 1.5 * math.sqrt(2 * c_estimate))
    return {"c_ball": max(BALL_FRACTION * c_estimate, BALL_MARGIN * found["c"]), "c_vdot": found["c"],
            "vdot_point": None if found["z"] is None else found["z"].tolist()}


def envelope_model(envelope: Envelope) -> dict:
    """What the reduced model takes for u and w (``check-gains --json``'s ``u_model`` and ``w_model``)."""
    u = (f"u = {envelope.u_lo:g} m/s" if envelope.u_hi == envelope.u_lo else
         f"u any constant in [{envelope.u_lo:g}, {envelope.u_hi:g}] m/s")
    w = ("w = 0" if envelope.w_max == 0 else f"w any constant in [-{envelope.w_max:g}, {envelope.w_max:g}] m/s")
    return {"u_model": u + " (u_dot = 0 in V_dot and in the commanded shifter speed)",
            "w_model": w + (" (w_dot = 0 in V_dot and in the commanded shifter speed)" if envelope.w_max else "")}


def budget_for(envelope: Envelope) -> int:
    """Boxes of the certificate: :data:`.region.MAX_ENCLOSED`, three times that with u free, four with w free too.

    One more dimension each; with heave the residual's enclosure is loosest across w.  Measured: the
    surge envelope at 0.02 m/s stops at a gap of 10.9 % after 280,589 boxes; the step envelope
    (examples/bounds_step.toml) at 0.05 m/s converges within 497,371 boxes (29 s of CPU).
    """
    return MAX_ENCLOSED * (4 if envelope.w_max > 0 else 3 if envelope.u_hi > envelope.u_lo else 1)


def largest_step(fn_identity: ca.Function, U0: float, c: float) -> float:
    """Largest reference step s (e = s, θ = q = d̃ = 0, u = U0, w = 0) with V < c, by bisection."""
    lo, hi = 0.0, 100.0
    for _ in range(60):
        m = (lo + hi) / 2
        lo, hi = (m, hi) if float(fn_identity([m, 0, 0, 0, U0, 0])[0]) < c else (lo, m)
    return lo


def physical_point(gains: dict, to_state: np.ndarray, z) -> dict:
    """(e, θ, q, d̃, u, w) of a point z = (η, u, w): y = y*(u, w) + M η."""
    u, w = float(z[4]), float(z[5])
    y = np.array(ca.DM(ca.evalf(equilibrium(gains, ca.DM(u), ca.DM(w))))).ravel() + to_state @ np.asarray(z[:4])
    return dict(zip(("e", "theta", "q", "d_tilde", "u", "w"), [*map(float, y), u, w], strict=True))


def _choose_gamma(vehicle, gains, rate, u_max, envelope):
    """The γ among :data:`GAMMA_FACTORS` × γ_min whose sampled level admits the largest step."""
    gmin = u_max ** 2 / (4 * gains["k1"] * gains["k2"])
    best = None
    for factor in GAMMA_FACTORS:
        gamma = factor * gmin
        fn = region_function(vehicle, gains, gamma, rate, 20.0, ellipsoid_map(vehicle, gains, gamma))
        est = sampled_level(fn, envelope, math.inf, n_rays=1000, n_radii=60, n_starts=0)
        step = largest_step(region_function(vehicle, gains, gamma, rate), vehicle["U0"], est["c_estimate"])
        if best is None or step > best[1]:
            best = (gamma, step)
    return best[0]


def certified_region(vehicle, gains: dict, gamma: float, rate: float, envelope: Envelope,
                     max_enclosed: int = MAX_ENCLOSED, n_check: int = N_CHECK, progress=sys.stderr) -> dict:
    """The sampled estimate, the certificate and its check at one γ and shifter speed.

    Returns
    -------
    dict
        ``c`` (= ``c_cert``), ``c_cert``, ``c_ball`` (V̇ < 0 is proven for c_ball <= V < c_cert:
        :func:`ball_level`), ``c_vdot`` and ``vdot_point`` (the largest sampled V with V̇ >= 0),
        ``ultimately_bounded`` (c_cert > c_ball: every trajectory from V < c_cert enters V < c_ball and
        stays), ``u_model`` and ``w_model`` (:func:`envelope_model`), ``vdot_proven``, ``c_estimate`` (and ``c_scan``, ``c_refined``), ``gap``
        (c_estimate − c_cert), ``ratio`` (c_cert / c_estimate), ``certificate`` (method,
        tolerance, ...), ``step_m`` (certified) and ``step_estimate_m``, ``binding``, ``argmin`` (the
        violating point of the estimate), ``check`` (random points in V < c_cert), and the
        sampled V̇ keys ``n_inside``, ``vdot_max``, ``vdot_negative_fraction``.
    """
    to_state = ellipsoid_map(vehicle, gains, gamma)
    fn = region_function(vehicle, gains, gamma, rate, 20.0, to_state)
    est = sampled_level(fn, envelope, math.inf, n_rays=3000, n_radii=100)
    if not math.isfinite(est["c_estimate"]):
        raise InputError(f"no violation of the {rate:g} m/s rate limit found up to V = 2: raise the scan range")
    if progress is not None:
        print(f"  sampled estimate, shifter {rate:g} m/s: c_estimate = {est['c_estimate']:.4g} "
              f"({est['n_points']} points, ipopt {'lowered it' if est['c_refined'] else 'found nothing lower'})",
              file=progress, flush=True)
    ball = ball_level(fn, envelope, est["c_estimate"])
    cert = certify(vehicle, gains, gamma, rate, envelope, est["c_estimate"], max_enclosed=max_enclosed,
                   progress=progress, c_ball=ball["c_ball"])
    check = check_inside(fn, envelope, cert.c_cert, cert.c_ball or 0.0, n_points=n_check) if cert.c_cert > 0 else None
    step_fn = region_function(vehicle, gains, gamma, rate)
    vals = est["values"]
    return {"rate": rate, "depth": 20.0, "gamma": gamma, "c": cert.c_cert, "c_cert": cert.c_cert, "c_ball": cert.c_ball,
            "vdot_proven": cert.vdot_proven, "c_vdot": ball["c_vdot"], "vdot_point": ball["vdot_point"],
            "ultimately_bounded": cert.c_cert > (cert.c_ball or 0.0), **envelope_model(envelope),
            "c_estimate": est["c_estimate"], "c_scan": est["c_scan"], "c_refined": est["c_refined"],
            "gap": est["c_estimate"] - cert.c_cert, "ratio": cert.c_cert / est["c_estimate"],
            "certificate": cert.as_dict(), "binding": "rate" if abs(vals[2]) >= 1 else "travel",
            "argmin": physical_point(gains, to_state, est["z"]),
            "step_m": largest_step(step_fn, vehicle["U0"], cert.c_cert),
            "step_estimate_m": largest_step(step_fn, vehicle["U0"], est["c_estimate"]), "check": check,
            "n_inside": check["n_points"] if check else 0,
            "vdot_max": check["max_vdot_outside_ball"] if check else None,
            "vdot_negative_fraction": (1 - check["n_violations"] / check["n_points"]) if check else None}


def check_rate_law(vehicle, gain_overrides: dict | None, rate: float, u_max: float, envelope: Envelope | None = None,
                   max_enclosed: int = MAX_ENCLOSED, progress=sys.stderr) -> dict:
    """Everything ``check-gains --controller backstepping-ndo-rate`` reports.

    Parameters
    ----------
    vehicle : Vehicle
    gain_overrides : dict, optional
        On top of the law's defaults.
    rate : float
        Shifter speed limit, m/s.
    u_max : float
        Largest surge speed of the conditions, m/s.
    envelope : Envelope, optional
        u, w of the reduced model; default :meth:`Envelope.frozen` (u = U0, w = 0).
    max_enclosed : int
        Budget of the certificate's branch-and-bound (boxes).
    progress : file or None

    Returns
    -------
    dict
        ``gains``, ``conditions`` (at the region's gamma), ``ok``, ``gamma``, ``decay_rate`` (1/s),
        ``envelope`` and ``region`` (:func:`certified_region`; None when a condition fails).
    """
    rate = bounded_number(rate, "--rate (a positive shifter speed)", *SHIFTER_SPEED_RANGE, "m/s")
    vec = gain_vector(RATE_LAW, dict(gain_overrides or {}))
    gains = dict(zip(GAIN_NAMES, (float(v) for v in vec[: len(GAIN_NAMES)]), strict=True))
    envelope = envelope or Envelope.frozen(vehicle["U0"])
    rc = rate_conditions(gains, u_max)
    region = None
    if rc.ok:
        gamma = _choose_gamma(vehicle, gains, rate, u_max, envelope)
        region = certified_region(vehicle, gains, gamma, rate, envelope, max_enclosed, progress=progress)
        rc = rate_conditions(gains, u_max, gamma)
    return {"controller": RATE_LAW, "gains": gains, "u_max": u_max, "rate": rate, "conditions": rc.conditions,
            "ok": rc.ok, "gamma": rc.gamma, "decay_rate": rc.decay_rate, "envelope": envelope.as_dict(),
            "region": region}
