"""The bench's targets as one table: which result key each is measured by, its direction, limit and text.

A row ``(name, key, direction, limit, text)`` is met when ``r[key] >= TARGETS[limit]`` (direction ``">="``)
or ``r[key] <= TARGETS[limit]`` (``"<="``); ``text`` formats the limit (``"{:g}x"``).  A row whose key
the result lacks (a part not measured: no SIMD lanes, ``--quick``) is left out.
"""

from __future__ import annotations

import operator

__all__ = ["target_rows"]

_COMPARE = {">=": operator.ge, "<=": operator.le}


def target_rows(r: dict, table: tuple, targets: dict) -> dict:
    """``{name: (target text, measured, met)}`` of each row of ``table`` that ``r`` measured."""
    rows = {}
    for name, key, direction, limit, text in table:
        if direction not in _COMPARE:
            raise ValueError(f"a target's direction is >= or <=, got {direction!r}")
        if key in r:
            bound = targets[limit]
            rows[name] = (f"{direction} {text.format(bound)}", r[key], _COMPARE[direction](r[key], bound))
    return rows
