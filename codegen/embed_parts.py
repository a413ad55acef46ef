"""The heading autopilot and the depth envelope's supervisor in the standalone C99 export (issue 21).

Both sit in :func:`auvdepth.control.closed_loop.controller_outputs`, the step the export generates, and are
switched by ``opts`` entries.  Without them the export keeps those entries 0 (off) in its graph, and every
file it writes is byte for byte what it was before these parts existed.  With them
(``auvdepth export --heading DEG``, ``--z-min``/``--z-max`` or the vehicle file's ``[envelope]``) their
entries become fields of the C config struct, with the export's values as the defaults of
``auvdepth_config_default``; the state struct carries the autopilot's rudder angle and heading integral and
the supervisor's record.

This module writes the text of the ``@PART_*@`` template fields of :mod:`.embed` (all empty without the
parts) and the values and checks of the parts' config fields.  Numbers reach the C text only through
:func:`_c_double` (a round-tripping literal of a finite float), never as text from a file.
"""

from __future__ import annotations

import dataclasses
import math

from ..control.heading import DEFAULT_HEADING_LAW, HEADING_LAWS, degrees_to_psi_d, heading_gains
from ..control.supervisor import envelope_opts, level_counterweight
from ..errors import InputError
from .c_text import c_double as _c_double
from .embed_vectors import check_parts

#: Config fields held as ``int`` (0 or 1) in the C struct.
INT_FIELDS = ("use_ndo", "heading_on", "envelope_on")

#: The C check of each part's config field (``{f}``: the field), as auvdepth_config_check runs it.
_CHECKS = {
    "heading_on": "cfg->{f} != 0 && cfg->{f} != 1",
    "psi_d": "!isfinite(cfg->{f})",
    "K_psi": "!(isfinite(cfg->{f}) && cfg->{f} >= 0.0)",
    "K_r": "!(isfinite(cfg->{f}) && cfg->{f} >= 0.0)",
    "K_psi_i": "!(isfinite(cfg->{f}) && cfg->{f} >= 0.0)",
    "envelope_on": "cfg->{f} != 0 && cfg->{f} != 1",
    "z_min": "!(isfinite(cfg->{f}) && cfg->{f} >= 0.0)",
    "z_max": "!(isfinite(cfg->{f}) && cfg->{f} > cfg->z_min)",
    "envelope_margin_s": "!(isfinite(cfg->{f}) && cfg->{f} >= 0.0)",
    "envelope_push": "!(isfinite(cfg->{f}) && cfg->{f} >= 0.0 && cfg->{f} <= 1.0)",
}


@dataclasses.dataclass(frozen=True)
class ExportParts:
    """Which optional parts an export carries, with the values its config starts with.

    Attributes
    ----------
    heading_deg : float or None
        Heading the autopilot holds by default, deg (``cfg.psi_d`` in rad); None: no autopilot in the export.
    envelope : tuple or None
        ``(z_min, z_max)`` of the supervisor by default, m; None: no supervisor in the export.
    heading_gains : dict
        Overrides of the autopilot's gains by name (:class:`auvdepth.control.heading.HeadingGains`).
    """

    heading_deg: float | None = None
    envelope: tuple | None = None
    heading_gains: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        if self.heading_deg is not None and not (math.isfinite(self.heading_deg) and abs(self.heading_deg) <= 360):
            raise InputError(f"--heading {self.heading_deg!r}: give a heading in degrees, -360 to 360")
        if self.envelope is not None:
            envelope_opts(*self.envelope)                      # one line if not 0 <= z_min < z_max
        heading_gains(self.heading_gains)

    @property
    def names(self) -> tuple:
        """The parts, in :data:`auvdepth.codegen.embed_vectors.PARTS` order."""
        return check_parts([n for n, on in (("heading", self.heading_deg is not None),
                                            ("envelope", self.envelope is not None)) if on])

    def heading_opts(self) -> dict | None:
        """The autopilot's opts entries of the export's defaults (None without the autopilot)."""
        if self.heading_deg is None:
            return None
        return heading_gains(self.heading_gains).opts(degrees_to_psi_d(self.heading_deg))

    def envelope_opts(self) -> dict | None:
        """The supervisor's opts entries of the export's defaults (None without the supervisor)."""
        return None if self.envelope is None else envelope_opts(*self.envelope)


#: No optional part: the export as it was before issue 21.
NO_PARTS = ExportParts()


def config_check(field: str) -> str | None:
    """The C line of auvdepth_config_check for a part's field (None: not a part's field)."""
    rule = _CHECKS.get(field)
    return None if rule is None else f"    if ({rule.format(f=field)}) return AUVDEPTH_E_CONFIG;"


_HEADING_HEADER = """
/* Heading autopilot '{law}' (auvdepth.control.heading), exported with --heading:
 *   delta_c = K_psi e + K_r r + K_psi_i (integral of e dt),   e = ssa(psi - psi_d) in (-pi, pi]
 * then the rudder servo's rate limit (AUVDEPTH_DELTA_R_RATE_MAX rad/s) and travel (+-AUVDEPTH_DELTA_R_MAX rad);
 * the integral is frozen while the rudder is limited.
 * Feed it: x[AUVDEPTH_IX_PSI] = heading (rad, 0 = north, clockwise positive, unwrapped or not) and
 *   x[AUVDEPTH_IX_R] = yaw rate (rad/s, body z down), from the AHRS and the gyro, in the same x the depth law
 *   reads (auvdepth_estimate, where exported, writes its estimates of psi and r there).
 * Read it: after an AUVDEPTH_OK step, st.delta_r (equal to diag[AUVDEPTH_DIAG_DELTA_R]) is the rudder angle to
 *   apply, rad (positive turns the bow to port: Prestero's signs, N_uudr < 0).  cfg.heading_on = 0 holds it at 0.
 * Its config: heading_on 0 or 1, psi_d any finite value, K_psi, K_r and K_psi_i finite and >= 0. */
#define AUVDEPTH_WITH_HEADING 1
#define AUVDEPTH_DELTA_R_MAX ({delta_max})
#define AUVDEPTH_DELTA_R_RATE_MAX ({delta_rate})
"""

_ENVELOPE_HEADER = """
/* Depth envelope's supervisor (auvdepth.control.supervisor), exported with --z-min/--z-max or the vehicle
 * file's [envelope]: it sits between the law and the counterweight's limits.  Rising, if the vehicle would
 * pass above cfg.z_min before the counterweight could travel to level trim (AUVDEPTH_X_M_LEVEL, plus
 * cfg.envelope_margin_s), it forbids any command nose-up of level: it pitches down.  Sinking, mirrored below
 * cfg.z_max: it pitches up.  It reads z, the attitude and the body velocities of x.
 * Record: diag[AUVDEPTH_DIAG_SUPERVISOR] is +1 while it holds the vehicle off the surface, -1 off z_max, 0 not
 * acting; st.supervisor_steps counts the steps it acted and st.supervisor_last_t is the t of the last one
 * (-1 before the first).  cfg.envelope_on = 0 switches it off.
 * Its config: envelope_on 0 or 1, 0 <= z_min < z_max, envelope_margin_s >= 0, 0 <= envelope_push <= 1. */
#define AUVDEPTH_WITH_ENVELOPE 1
#define AUVDEPTH_X_M_LEVEL ({x_level})
"""

_README_HEADING = """
Heading autopilot (exported with --heading; see auvdepth_controller.h)
  x[AUVDEPTH_IX_PSI] = heading (rad, 0 = north, clockwise), x[AUVDEPTH_IX_R] = yaw rate (rad/s)
  after each step: drive the rudder to st.delta_r (rad); cfg.psi_d is the heading to hold (rad)
"""

_README_ENVELOPE = """
Depth envelope's supervisor (see auvdepth_controller.h)
  cfg.z_min, cfg.z_max: the envelope (m, down; defaults {z_min:g} and {z_max:g} m from the export)
  diag[AUVDEPTH_DIAG_SUPERVISOR]: +1/-1 while it acts; st.supervisor_steps, st.supervisor_last_t: its record
"""


def _state_and_steps(names: tuple) -> dict:
    """The state struct's fields and the C that carries them through init and step."""
    heading, envelope = "heading" in names, "envelope" in names
    return {
        "PART_STATE": ("    double delta_r;    /* rudder angle applied at the last step (the autopilot's output), rad */\n"
                       "    double psi_int;    /* the autopilot's integral of the heading error, rad s */\n"
                       if heading else "") +
                      ("    long supervisor_steps;     /* steps in which the envelope's supervisor acted */\n"
                       "    double supervisor_last_t;  /* t of the last of them, s (-1 before the first) */\n"
                       if envelope else ""),
        "PART_INIT": ("    st->delta_r = xc0[4];\n    st->psi_int = xc0[5];\n" if heading else "") +
                     ("    st->supervisor_steps = 0;\n    st->supervisor_last_t = -1.0;\n" if envelope else ""),
        "PART_XC": "    xc[4] = st->delta_r;\n    xc[5] = st->psi_int;\n" if heading else "",
        "PART_UPDATE": ("    st->delta_r = xc_next[4];\n    st->psi_int = xc_next[5];\n" if heading else "") +
                       ("    if (d[AUVDEPTH_DIAG_SUPERVISOR] != 0.0) {\n        st->supervisor_steps++;\n"
                        "        st->supervisor_last_t = t;\n    }\n" if envelope else ""),
    }


def _test_program(names: tuple) -> dict:
    """The test program's checks of the parts' state against the recorded diagnostics."""
    heading, envelope = "heading" in names, "envelope" in names
    return {
        "PART_TEST_DECL": ("    long n_rudder = 0;\n" if heading else "") +
                          ("    long n_acted = 0;\n    double t_acted = -1.0;\n" if envelope else ""),
        "PART_TEST_STEP": ("        if (st.delta_r != diag[AUVDEPTH_DIAG_DELTA_R])\n"
                           "            return api_fail(\"the state does not hold the applied rudder angle\", 0);\n"
                           "        n_rudder += diag[AUVDEPTH_DIAG_DELTA_R] != 0.0;\n" if heading else "") +
                          ("        if (diag[AUVDEPTH_DIAG_SUPERVISOR] != 0.0) {\n            n_acted++;\n"
                           "            t_acted = t;\n        }\n" if envelope else ""),
        "PART_TEST_END": ("    printf(\"rudder nonzero in %ld steps\\n\", n_rudder);\n"
                          "    bad = cfg;\n    bad.K_r = -1.0;\n"
                          "    if ((rc = auvdepth_config_check(&bad)) != AUVDEPTH_E_CONFIG)\n"
                          "        return api_fail(\"a negative K_r was not refused\", rc);\n" if heading else "") +
                         ("    printf(\"supervisor acted in %ld steps, the last at t = %.2f s\\n\", n_acted, t_acted);\n"
                          "    if (st.supervisor_steps != n_acted || st.supervisor_last_t != t_acted)\n"
                          "        return api_fail(\"the state's supervisor record differs from its flags\", 0);\n"
                          "    bad = cfg;\n    bad.z_max = bad.z_min;\n"
                          "    if ((rc = auvdepth_config_check(&bad)) != AUVDEPTH_E_CONFIG)\n"
                          "        return api_fail(\"an empty envelope (z_max = z_min) was not refused\", rc);\n"
                          if envelope else ""),
    }


def substitutions(vehicle, parts: ExportParts) -> dict:
    """The ``@PART_*@`` fields of the templates (all empty without parts)."""
    names = parts.names
    p = vehicle.params
    law = HEADING_LAWS.get(DEFAULT_HEADING_LAW).name
    header = (_HEADING_HEADER.format(law=law, delta_max=_c_double(p["delta_r_max"]),
                                     delta_rate=_c_double(p["delta_r_rate_max"])) if "heading" in names else "") + \
             (_ENVELOPE_HEADER.format(x_level=_c_double(level_counterweight(p))) if "envelope" in names else "")
    return {"PART_HEADER": header, **_state_and_steps(names), **_test_program(names)}


def readme_text(parts: ExportParts) -> str:
    """The README.txt lines of the parts ('' without)."""
    text = _README_HEADING if parts.heading_deg is not None else ""
    if parts.envelope is not None:
        text += _README_ENVELOPE.format(z_min=parts.envelope[0], z_max=parts.envelope[1])
    return text

