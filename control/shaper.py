"""The reference shaper: a z_d table the vehicle can fly (issue 21).

A table of ramps and steps asks for infinite accelerations at its kinks and infinite speeds at its
steps; a slow counterweight shifter cannot pitch the vehicle that fast, so the law overshoots (0.96 m
after a 0.5 m/s ramp at 0.05 m/s, 1.02 m after a 2 m step at 0.02 m/s, a +-27 deg pitch oscillation).
:func:`shape_reference` rewrites the table, as data, into one whose z_d, z_d_dot and z_d_ddot stay within

- the sink-rate limit ``v_max = U0 sin(theta_max)`` (the rate-aware law's bounded desired pitch), and
- an acceleration limit ``a_max = ROA_FRACTION * U0 * |d theta / d x_m| * x_m_rate_max``: the vertical
  acceleration the shifter can give at its full speed near level flight (the steady pitch per metre of
  travel, :func:`auvdepth.model.trim.steady_pitch`, times the shifter speed, times U0), of which the
  shaper asks only :data:`ROA_FRACTION`, so the law stays well inside the region where the shifter is not
  rate-limited (chosen by measurement, docs/guide/straight-and-safe.md; a bound derived from the rate-aware
  law's Lyapunov region, docs/rate_aware_law.md, is not done).

Every velocity change (a kink between two ramps) becomes a half-cosine velocity blend centred on the
kink, and every step between two constant segments an S-curve (accelerate, cruise at at most v_max,
decelerate).  A half-cosine velocity blend from v0 to v1 over T is exactly one table row
(``c0 + c1 t + c2 cos(c3 t + c4)``), with peak acceleration pi |v1 - v0| / (2 T), so the shaped reference
is a table like any other: the generated paths run it unchanged.  It anticipates (the table is known in
advance), so it cuts corners instead of overshooting them.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

from ..errors import InputError
from ..model.parameters import Vehicle
from ..model.trim import steady_pitch
from .gains import DEFAULT_GAINS, RATE_LAW
from .reference import MAX_SEGMENTS, Reference

#: Share of the shifter-limited vertical acceleration the shaped reference may ask for.
ROA_FRACTION = 0.1
#: Share of the sink-rate limit U0 sin(theta_max) the shaped reference cruises at: at theta_max itself the
#: rate-aware law's bounded pitch saturates and, with a slow shifter, limit-cycles (measured).
SINK_FRACTION = 1.0
#: Counterweight offset used to measure the steady pitch per metre of travel near level, m.
_PITCH_PROBE_M = 0.02


@dataclasses.dataclass(frozen=True)
class ShaperLimits:
    """The limits of a shaped reference.

    Attributes
    ----------
    v_max : float
        Sink/climb-rate limit U0 sin(theta_max), m/s.
    a_max : float
        Vertical acceleration limit, m/s^2.
    theta_max : float
        Pitch bound behind v_max, rad.
    x_m_rate_max : float
        Shifter speed behind a_max, m/s.
    roa_fraction : float
        The share of the shifter-limited vertical acceleration a_max is (:data:`ROA_FRACTION` by default).
    """

    v_max: float
    a_max: float
    theta_max: float
    x_m_rate_max: float
    roa_fraction: float = ROA_FRACTION

    def describe(self) -> str:
        """One line for the console and the provenance."""
        return (f"reference shaper: |z_d_dot| <= {self.v_max:.3g} m/s (U0 sin {math.degrees(self.theta_max):.1f} deg), "
                f"|z_d_ddot| <= {self.a_max:.3g} m/s^2 ({self.roa_fraction:g} of what a {self.x_m_rate_max:g} m/s "
                f"shifter gives near level)")


def shaper_limits(vehicle: Vehicle, x_m_rate_max: float, theta_max: float | None = None,
                  roa_fraction: float = ROA_FRACTION) -> ShaperLimits:
    """The shaper's limits for a vehicle and a shifter speed (see the module docstring; ``roa_fraction``
    replaces :data:`ROA_FRACTION`)."""
    theta = DEFAULT_GAINS[RATE_LAW]["theta_max"] if theta_max is None else theta_max
    U0 = vehicle["U0"]
    level, _ = steady_pitch(vehicle, 0.0)
    probe, _ = steady_pitch(vehicle, _PITCH_PROBE_M)
    pitch_per_m = abs(probe - level) / _PITCH_PROBE_M
    return ShaperLimits(v_max=SINK_FRACTION * U0 * math.sin(theta), a_max=roa_fraction * U0 * pitch_per_m * x_m_rate_max,
                        theta_max=theta, x_m_rate_max=x_m_rate_max, roa_fraction=roa_fraction)


def _blend_row(t_a: float, z_a: float, v0: float, v1: float, T: float) -> tuple:
    """The table row of a half-cosine velocity blend from v0 to v1 over [t_a, t_a + T], from z_a."""
    c, A, w = (v0 + v1) / 2, (v1 - v0) / 2, math.pi / T
    # z = z_a + c (t - t_a) - (A T / pi) sin(w (t - t_a)) = c0 + c1 t + c2 cos(w t + c4)
    return (t_a, z_a - c * t_a, c, A * T / math.pi, w, math.pi / 2 - w * t_a)


def _line(t0: float, z0: float, v: float) -> tuple:
    """The table row of z = z0 + v (t - t0) from t0."""
    return (t0, z0 - v * t0, v, 0.0, 0.0, 0.0)


def _value(row, t):
    _, c0, c1, c2, c3, c4 = row
    return c0 + c1 * t + c2 * math.cos(c3 * t + c4), c1 - c2 * c3 * math.sin(c3 * t + c4)


def _s_curve(t_k: float, z_a: float, z_b: float, lim: ShaperLimits) -> tuple[list, float]:
    """Rows of an S-curve from rest at z_a (at t_k) to rest at z_b, and its end time."""
    dz = z_b - z_a
    s = 1.0 if dz > 0 else -1.0
    v = min(lim.v_max, math.sqrt(2 * lim.a_max * abs(dz) / math.pi))   # pi v^2 / (2 a) <= |dz|
    T = math.pi * v / (2 * lim.a_max)                                   # each blend: 0 -> v at a_max peak
    cruise = (abs(dz) - v * T) / v
    rows = [_blend_row(t_k, z_a, 0.0, s * v, T)]
    t, z = t_k + T, z_a + s * v * T / 2
    if cruise > 1e-9:
        rows.append(_line(t, z, s * v))
        t, z = t + cruise, z + s * v * cruise
    rows.append(_blend_row(t, z, s * v, 0.0, T))
    return rows, t + T


def shape_reference(ref: Reference, lim: ShaperLimits, z0: float | None = None) -> Reference:
    """The shaped reference (see the module docstring).

    Parameters
    ----------
    ref : Reference
    lim : ShaperLimits
    z0 : float, optional
        The vehicle's initial depth: a first constant segment elsewhere is then reached by an S-curve from
        it (the start is a step too).

    Returns
    -------
    Reference
        Named ``<name>-shaped``.

    Raises
    ------
    InputError
        If a segment is too short for its blend, a ramp is faster than v_max, or the shaped table needs more
        than MAX_SEGMENTS rows.
    """
    rows = [tuple(float(v) for v in r) for r in ref.rows]
    for r in rows:
        if r[3] == 0 and abs(r[2]) > lim.v_max:
            raise InputError(f"{ref.name}: a ramp of {r[2]:g} m/s from t = {r[0]:g} s is faster than the sink-rate "
                             f"limit {lim.v_max:.3g} m/s; the shaper cannot slow it down without changing its timing")
    out = [rows[0]]
    if z0 is not None and rows[0][2] == 0 and rows[0][3] == 0 and abs(rows[0][1] - z0) > 1e-9:
        curve, t_end = _s_curve(0.0, z0, rows[0][1], lim)
        out = [*curve, _line(t_end, rows[0][1], 0.0)]
    for prev, nxt in itertools.pairwise(rows):
        out = _join(out, prev, nxt, lim, ref.name)
    if len(out) > MAX_SEGMENTS:
        raise InputError(f"{ref.name}: the shaped reference needs {len(out)} segments, more than {MAX_SEGMENTS}; "
                         f"give fewer steps and kinks")
    return Reference(f"{ref.name}-shaped", tuple(out), heading_deg=ref.heading_deg, headings=ref.headings)


def _join(out: list, prev: tuple, nxt: tuple, lim: ShaperLimits, name: str) -> list:
    """Append the shaped junction from ``prev`` into ``nxt`` (at nxt's start) to ``out``."""
    t_k = nxt[0]
    z_l, v_l = _value(out[-1], t_k)
    z_r, v_r = _value(nxt, t_k)
    if abs(z_r - z_l) > 1e-9:                                    # a step
        if abs(v_l) > 1e-12 or abs(v_r) > 1e-12 or nxt[3] != 0:
            raise InputError(f"{name}: a step at t = {t_k:g} s between moving segments; the shaper shapes steps "
                             f"between constant segments and kinks between ramps")
        curve, t_end = _s_curve(t_k, z_l, z_r, lim)
        return [*out, *curve, _line(t_end, z_r, 0.0)]
    if abs(v_r - v_l) < 1e-12:
        return [*out, nxt]
    if nxt[3] != 0:
        return _into_cosine(out, nxt, t_k, z_l, v_l, lim, name)
    T = math.pi * abs(v_r - v_l) / (2 * lim.a_max)
    if out[-1][0] > t_k - T / 2:
        raise InputError(f"{name}: the segment before t = {t_k:g} s is shorter than the {T / 2:.3g} s its "
                         f"velocity blend needs at {lim.a_max:.3g} m/s^2; lengthen it or use a faster shifter")
    t_a = t_k - T / 2
    blend = _blend_row(t_a, _value(out[-1], t_a)[0], v_l, v_r, T)
    # after the blend: the next segment, shifted to start at the blend's end (a ramp continues from there;
    # a cosine keeps its own expression, which the blend meets in value and slope up to its curvature)
    tail = (t_k + T / 2, *nxt[1:])
    return [*out, blend, tail]


def _into_cosine(out: list, nxt: tuple, t_k: float, z_l: float, v_l: float, lim: ShaperLimits, name: str) -> list:
    """A ramp's blend into a cosine segment, ending on the cosine in value and slope.

    The blend joins the ramp to the cosine's tangent at the blend's end t_e; the two lines meet at the
    blend's centre, and t_e follows from the velocity change (a fixed point, found in a few iterations
    because the cosine bends slowly over a blend).  The acceleration then steps to the cosine's own.
    """
    t_e = t_k
    for _ in range(50):
        z2, v2 = _value(nxt, t_e)
        T = math.pi * abs(v2 - v_l) / (2 * lim.a_max)
        if T < 1e-9:
            return [*out, (t_e, *nxt[1:])]
        centre = (z2 - v2 * t_e - z_l + v_l * t_k) / (v_l - v2)
        t_new = centre + T / 2
        if abs(t_new - t_e) < 1e-10:
            break
        t_e = t_new
    t_a = t_e - T
    if out[-1][0] > t_a:
        raise InputError(f"{name}: the segment before t = {t_k:g} s is too short for its {T:.3g} s velocity "
                         f"blend at {lim.a_max:.3g} m/s^2; lengthen it or use a faster shifter")
    blend = _blend_row(t_a, _value(out[-1], t_a)[0], v_l, v2, T)
    return [*out, blend, (t_e, *nxt[1:])]
