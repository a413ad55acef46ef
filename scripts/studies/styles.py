"""One drawing style per law, used by every figure (issue 26): colour, line and legend label.

Plain data (no matplotlib), so that the style of a law is the same in the paper's figures, the overlays of
``auvdepth plot``, the shifter-speed study, the robustness study and the Monte Carlo figures. A test
checks that every controller has a style and that no two share a colour.
"""

from __future__ import annotations

from ...control.gains import CONTROLLERS

#: Law -> matplotlib line keywords and ``label``. The proposed law is the wide translucent blue line drawn
#: under the others, so that thinner lines stay visible where they coincide.
LAW_STYLES = {
    "backstepping-ndo": {"color": "tab:blue", "lw": 2.6, "alpha": 0.55, "zorder": 2, "label": "backstepping + NDO"},
    "backstepping": {"color": "tab:red", "lw": 1.2, "ls": "--", "zorder": 5, "label": "backstepping, no NDO"},
    "los-smc": {"color": "tab:orange", "lw": 1.2, "zorder": 4, "label": "LOS + SMC"},
    "los-pid": {"color": "tab:green", "lw": 1.1, "zorder": 4, "label": "LOS + PID"},
    "pid": {"color": "tab:purple", "lw": 1.1, "ls": "-.", "zorder": 4, "label": "PID"},
    "backstepping-ndo-u": {"color": "tab:gray", "lw": 1.1, "ls": ":", "zorder": 4, "label": "backstepping + NDO, measured u"},
    "backstepping-ndo-rate": {"color": "tab:cyan", "lw": 1.6, "zorder": 5, "label": "rate-aware backstepping + NDO"},
}
#: Styles of further runs of a law already drawn (an overlay of two runs of one law), in order.
EXTRA_STYLES = ({"color": "tab:brown", "lw": 1.2, "ls": "--", "zorder": 6}, {"color": "tab:olive", "lw": 1.1, "ls": ":", "zorder": 6},
                {"color": "tab:pink", "lw": 1.1, "zorder": 6}, {"color": "k", "lw": 1.0, "ls": ":", "zorder": 6})


def line_style(law: str) -> dict:
    """The line keywords of ``law`` (without its label); a law without an entry draws in black."""
    style = dict(LAW_STYLES.get(law, {"color": "k", "lw": 1.0}))
    style.pop("label", None)
    return style


def law_label(law: str) -> str:
    """The legend label of ``law`` (its name when it has no entry)."""
    return LAW_STYLES.get(law, {}).get("label", law)


def missing_styles() -> list:
    """Controllers without a style (a test keeps this empty)."""
    return [c for c in CONTROLLERS if c not in LAW_STYLES]
