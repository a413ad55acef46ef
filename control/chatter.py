"""The shifter's chatter diagnostics of one plant step, symbolic, for both loops (issue 20).

Each step outputs three values made so that a batch's sum of squares (its ``sumsq`` statistic) gives
the chatter metrics without the series (``scripts/simulation/metrics.chatter_from_stats``):
sqrt|dx_m| (their squares sum to the travel, m), 1 on a reversal of the shifter's direction, and 1 on
a step at >= :data:`AT_RATE_SHARE` of the speed limit from :data:`AT_RATE_FROM_S` on.  The paper-setting
step (``closed_loop``) and the environment's plant step (``environment_loop``) both call
:func:`shifter_chatter`, so a Monte Carlo or sweep table has the same columns with or without an
environment.
"""

from __future__ import annotations

import casadi as ca

#: Chatter diagnostics of one plant step (see the module docstring).
CHATTER_Y = ("shifter_travel_root", "shifter_reversal", "shifter_at_rate")
CHATTER_UNITS = {"shifter_travel_root": "m^0.5", "shifter_reversal": "1", "shifter_at_rate": "1"}
#: A step is "at rate" when the shifter moved at least this share of its speed limit times h.
AT_RATE_SHARE = 0.9
#: ... counted from this time on (after the reference's kinks), s.
AT_RATE_FROM_S = 150.0
#: A step moves the shifter (for its direction and the reversals) when |dx_m| exceeds this, m: a micron,
#: below any real shifter's resolution, above the rounding dither of a law's continuous command.
MOVE_MIN_M = 1e-6


def shifter_chatter(x_m_prev, x_m, direction_prev, t, rate_max, h) -> tuple:
    """The chatter diagnostics (:data:`CHATTER_Y`) of one shifter step and the direction of its last move.

    Parameters
    ----------
    x_m_prev, x_m
        Shifter position before and after the step, m.
    direction_prev
        Direction of the last move before the step (+1, -1; 0 before the first).
    t
        Time at the start of the step, s.
    rate_max, h
        The shifter's speed limit (m/s) and the plant step (s).

    Returns
    -------
    tuple
        ``(direction, {name: value})``.
    """
    dx = x_m - x_m_prev
    direction = ca.if_else(dx > MOVE_MIN_M, 1, ca.if_else(dx < -MOVE_MIN_M, -1, direction_prev))
    at_rate = ca.logic_and(ca.fabs(dx) >= AT_RATE_SHARE * rate_max * h, t >= AT_RATE_FROM_S)
    return direction, {"shifter_travel_root": ca.sqrt(ca.fabs(dx)),
                       "shifter_reversal": ca.if_else(ca.logic_and(ca.fabs(dx) > MOVE_MIN_M, dx * direction_prev < 0), 1, 0),
                       "shifter_at_rate": ca.if_else(at_rate, 1, 0)}
