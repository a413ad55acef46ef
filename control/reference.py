"""Depth reference trajectories z_d(t) as a runtime table, with derivatives by AD.

A reference is a table of up to :data:`MAX_SEGMENTS` rows
``[t_start, c0, c1, c2, c3, c4]``; on ``t_start <= t < next t_start``

    z_d(t) = c0 + c1 t + c2 cos(c3 t + c4)       (t absolute, s; z_d in m, down)

which covers the paper's constant, ramp and cosine pieces (Section 4).  The
table is an input of the generated code, so a new reference never forces a
rebuild, and the loop never calls back to Python.  z_d_dot, z_d_ddot and
z_d_dddot come from automatic differentiation of the same expression.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib

import casadi as ca
import numpy as np

from ..errors import InputError, finite_number
from ..files import read_toml

#: Rows of a reference table (segments of z_d).
MAX_SEGMENTS = 8
#: Values per row: t_start, then c0..c4 of z_d = c0 + c1 t + c2 cos(c3 t + c4).
ROW = 6
#: Latest segment time a reference file may give, s (about 115 days).
MAX_TIME_S = 1e7
#: t_start of an unused row: never reached.
UNUSED = 1e300


def reference_expressions(t, table):
    """z_d and its first three time derivatives as SX expressions of ``t``.

    Parameters
    ----------
    t : casadi.SX
        Time (scalar symbol).
    table : casadi.SX
        Flattened reference table (``MAX_SEGMENTS * 6``), row-major.

    Returns
    -------
    tuple
        ``(z_d, z_d_dot, z_d_ddot, z_d_dddot)``.
    """
    derivs = [reference_depth(t, table)]
    for _ in range(3):
        derivs.append(ca.jacobian(derivs[-1], t))
    return tuple(derivs)


def reference_depth(t, table):
    """z_d at ``t`` (any SX expression: a time ahead or behind, for a law's preview), as an SX expression."""
    # Select the active row's coefficients first (cheap comparisons), then evaluate one cosine:
    # the generated loop pays for one cos per step, not one per segment.
    coef = [table[k] for k in range(1, ROW)]
    for i in range(1, MAX_SEGMENTS):
        active = t >= table[i * ROW]
        coef = [ca.if_else(active, table[i * ROW + k], c) for k, c in enumerate(coef, start=1)]
    c0, c1, c2, c3, c4 = coef
    return c0 + c1 * t + c2 * ca.cos(c3 * t + c4)


def reference_function() -> ca.Function:
    """CasADi function ``reference(t, table) -> (z_d, z_d_dot, z_d_ddot, z_d_dddot)``.

    Returns
    -------
    casadi.Function
    """
    t = ca.SX.sym("t")
    table = ca.SX.sym("table", MAX_SEGMENTS * ROW)
    return ca.Function("reference", [t, table], list(reference_expressions(t, table)),
                       ["t", "table"], ["z_d", "z_d_dot", "z_d_ddot", "z_d_dddot"])


@dataclasses.dataclass(frozen=True)
class Reference:
    """A depth reference: rows ``(t_start, c0, c1, c2, c3, c4)`` and a name.

    Attributes
    ----------
    name : str
        Scenario or file name.
    rows : tuple
        One tuple of six floats per segment, ``t_start`` increasing from 0.
    t_end : float or None
        End of the last segment when a file gives one (the default final time), s.
    heading_deg : float or None
        The file's ``heading`` (deg), or its first segment's: the heading autopilot holds it unless
        ``--heading`` is given.
    headings : tuple or None
        ``(t_start, heading_deg)`` of every segment when a segment gives a ``heading`` (a segment without one
        keeps the previous segment's): the autopilot turns to each at its start (``turn_rate`` of
        :class:`auvdepth.control.heading.HeadingGains`).  None: one heading (``heading_deg``) for the run.
    """

    name: str
    rows: tuple
    t_end: float | None = None
    heading_deg: float | None = None
    headings: tuple | None = None

    @classmethod
    def from_segments(cls, name: str, segments) -> Reference:
        """A reference from segments written as in a reference file (see :func:`load_reference`).

        Parameters
        ----------
        name : str
            Name of the reference (it names the outputs of a run).
        segments : sequence of dict
            ``{"t_start": 0, "kind": "ramp", "depth": 0, "rate": 0.2}`` ...: the ``[[segment]]`` tables.

        Returns
        -------
        Reference
            Checked as a file is (gaps, overlaps, z_d above the surface: :class:`InputError`).
        """
        return reference_from_document({"segment": [dict(x) for x in segments]}, name, name)

    def table(self) -> np.ndarray:
        """Flattened table for the generated code (unused rows never reached)."""
        tab = np.zeros((MAX_SEGMENTS, ROW))
        tab[:, 0] = UNUSED
        tab[: len(self.rows)] = np.array(self.rows, dtype=float)
        return tab.ravel()

    def evaluate(self, t) -> np.ndarray:
        """Evaluate ``(z_d, z_d_dot, z_d_ddot, z_d_dddot)`` at times ``t`` (array), shape (4, len(t))."""
        # A row of times is evaluated column by column by CasADi itself: the same values as map(len(t)),
        # whose construction grows faster than linearly (14 s for 300,001 times, against 1 s here).
        t = ca.DM(np.atleast_1d(np.asarray(t, dtype=float))[None, :])
        return np.array(ca.vertcat(*reference_function()(t, self.table()))).reshape(4, -1)


def reference_from_record(record: dict) -> Reference:
    """The :class:`Reference` of a run record's ``reference`` entry (name, rows, and headings when it has them)."""
    headings = record.get("headings")
    headings = tuple((float(t), float(h)) for t, h in headings) if headings else None
    return Reference(record["name"], tuple(tuple(r) for r in record["rows"]),
                     heading_deg=headings[0][1] if headings else None, headings=headings)


def constant(depth: float, name: str = "constant") -> Reference:
    """Constant depth ``z_d = depth`` (m)."""
    return Reference(name, ((0.0, float(depth), 0.0, 0.0, 0.0, 0.0),))


def composite() -> Reference:
    """The composite reference of the paper's Fig. 7.

    z_d = 5 + 0.3 t (0 <= t < 50); 30 - 0.2 t (50 <= t < 100);
    30 - 20 cos(0.005 pi t - 0.5 pi) (t >= 100).
    """
    w = 0.005 * math.pi
    return Reference("composite", ((0.0, 5.0, 0.3, 0.0, 0.0, 0.0),
                                   (50.0, 30.0, -0.2, 0.0, 0.0, 0.0),
                                   (100.0, 30.0, 0.0, -20.0, w, -0.5 * math.pi)))


def uncertain() -> Reference:
    """The reference of the paper's Fig. 9.

    z_d = 20 (0 <= t < 60); 35 - 0.25 t (60 <= t < 100);
    30 - 20 cos(0.005 pi t - 0.5 pi) (t >= 100).
    """
    w = 0.005 * math.pi
    return Reference("uncertain", ((0.0, 20.0, 0.0, 0.0, 0.0, 0.0),
                                   (60.0, 35.0, -0.25, 0.0, 0.0, 0.0),
                                   (100.0, 30.0, 0.0, -20.0, w, -0.5 * math.pi)))


#: Largest magnitude of each segment value: depths (m) past the deepest ocean, rates (m/s) and angular
#: frequencies (rad/s, 1e3 is past the Nyquist rate of any control period used here) far past what the
#: vehicle can follow; they keep z_d and its extrema finite and computable (issue 14).
VALUE_LIMITS = {"depth": 2e4, "mean": 2e4, "amplitude": 2e4, "rate": 100.0, "omega": 1e3, "phase": 1e6}
SEGMENT_KINDS = {"constant": ("depth",), "ramp": ("depth", "rate"), "cosine": ("mean", "amplitude", "omega", "phase")}
#: Segment key -> (type, unit, meaning), for the file-formats reference (a test checks every key has one).
SEGMENT_INFO = {
    "t_start": ("number", "s", "start of the segment (0 for the first; the previous segment's t_end after)"),
    "t_end": ("number", "s", "end of the segment; optional on the last one (then open-ended)"),
    "kind": ("string", "-", "constant | ramp | cosine"),
    "depth": ("number", "m", "constant: the depth; ramp: the depth at t_start (positive down, z_d >= 0)"),
    "rate": ("number", "m/s", "ramp: dz_d/dt (positive: diving)"),
    "mean": ("number", "m", "cosine: z_d = mean + amplitude cos(omega t + phase), t absolute"),
    "amplitude": ("number", "m", "cosine: amplitude"),
    "omega": ("number", "rad/s", "cosine: angular frequency"),
    "phase": ("number", "rad", "cosine: phase at t = 0"),
    "heading": ("number", "deg", "optional, any kind: compass heading the rudder autopilot turns to at t_start "
                                 "(0 = north, clockwise; the short way round: a step of the command unless the "
                                 "autopilot's turn_rate is set); later segments without one keep it; `--heading` "
                                 "overrides every segment"),
}
#: Optional segment keys -> what a segment without one gets (the formats page's default column).
SEGMENT_DEFAULTS = {"heading": "the previous segment's (the file's `heading` for the first)"}
#: Top-level keys of a reference file besides its segments -> (type, unit, meaning), for the formats page.
FILE_INFO = {"heading": ("number", "deg", "compass heading the rudder autopilot holds over the whole run "
                                          "(0 = north, clockwise); `--heading` overrides it")}
#: Largest |heading| a file may give, deg.
HEADING_LIMIT_DEG = 360.0
#: Default final time of a reference file whose last segment is open-ended: its start + this, s.
OPEN_END_S = 100.0


def load_reference(path: str | pathlib.Path) -> Reference:
    """Load a user reference from a TOML file of piecewise segments.

    Parameters
    ----------
    path : str or pathlib.Path
        File with ``[[segment]]`` tables, each with ``t_start``, ``t_end``
        (optional on the last one) and ``kind``:

        - ``constant``: ``depth`` (m)
        - ``ramp``: ``depth`` at ``t_start`` (m) and ``rate`` (m/s, positive down)
        - ``cosine``: ``mean + amplitude cos(omega t + phase)`` with absolute t

    Returns
    -------
    Reference

    Raises
    ------
    InputError
        On gaps or overlaps between segments, a first segment not starting at
        0, unknown kinds or keys, too many segments, or depths above the
        surface (z_d < 0).
    """
    path = pathlib.Path(path)
    # the name labels the run and names its output files: a file named with an ESC or a newline must not
    # put one in a file name or on the terminal
    name = "".join(c if c.isprintable() else "_" for c in path.stem)
    return reference_from_document(read_toml(path, "reference file"), str(path), name)


def reference_from_document(data: dict, where: str, name: str) -> Reference:
    """The :class:`Reference` of a parsed reference document (``{"segment": [...]}``), checked.

    ``where`` names the source in the messages, ``name`` is the reference's name.
    """
    path = where
    segs = data.get("segment")
    if not isinstance(segs, list) or not segs or not all(isinstance(x, dict) for x in segs):
        raise InputError(f"{path}: no [[segment]] tables; each segment needs t_start, kind and its values")
    extra = set(data) - {"segment", *FILE_INFO}
    if extra:
        raise InputError(f"{path}: unknown key(s) {sorted(extra)}; a reference file holds [[segment]] tables "
                         f"and optionally {', '.join(FILE_INFO)}")
    heading = _heading(data, path)
    if len(segs) > MAX_SEGMENTS:
        raise InputError(f"{path}: {len(segs)} segments; at most {MAX_SEGMENTS} are supported")
    rows, vals = [], {}
    for i, seg in enumerate(segs):
        where = f"{path}: segment {i + 1}"
        vals = _segment_values(seg, where)
        t0 = vals["t_start"]
        if i == 0 and t0 != 0.0:
            raise InputError(f"{where}: the first segment must start at t_start = 0, not {t0:g}")
        if i > 0:
            _check_joint(segs[i - 1].get("t_end"), t0, f"{path}: segment {i}", where)
        if "t_end" in vals and vals["t_end"] <= t0:
            raise InputError(f"{where}: t_end = {vals['t_end']:g} must be after t_start = {t0:g}")
        rows.append(_segment_row(seg["kind"], vals))
    heading, headings = _segment_headings(heading, [_heading(seg, f"{path}: segment {i + 1}") for i, seg in enumerate(segs)],
                                          [r[0] for r in rows], path)
    ref = Reference(name, tuple(rows), vals.get("t_end"), heading, headings)
    check_below_surface(ref, t_final=ref.t_end or max(r[0] for r in rows) + 600.0, where=path)
    return ref


def _heading(table: dict, where: str) -> float | None:
    """The ``heading`` of a file or a segment (deg), checked; None if it gives none."""
    if "heading" not in table:
        return None
    heading = finite_number(table["heading"], f"{where}: 'heading'")
    if abs(heading) > HEADING_LIMIT_DEG:
        raise InputError(f"{where}: 'heading' = {heading:g} deg is beyond +-{HEADING_LIMIT_DEG:g}; give a "
                         f"compass heading in degrees, e.g. heading = 90 for east")
    return heading


def _segment_headings(file_heading, given: list, starts: list, path: str) -> tuple:
    """``(heading_deg, headings)`` of a reference: the first segment's heading, and the per-segment
    ``(t_start, heading)`` pairs when a segment gives one (None otherwise); a segment without one keeps the
    previous one's (the file's ``heading`` for the first)."""
    if all(h is None for h in given):
        return file_heading, None
    current, out = file_heading, []
    for i, (h, t0) in enumerate(zip(given, starts, strict=True)):
        current = current if h is None else h
        if current is None:
            first = next(k for k, g in enumerate(given) if g is not None)
            raise InputError(f"{path}: segment {first + 1} gives a heading but segment {i + 1} before it has none; "
                             f"give the first segment a heading, or the file a top-level heading = DEG")
        out.append((t0, current))
    return out[0][1], tuple(out)


def _segment_values(seg: dict, where: str) -> dict:
    """The numbers of one ``[[segment]]`` by key, each checked (kind, keys, finiteness, limits, times)."""
    kind = seg.get("kind")
    if not isinstance(kind, str) or kind not in SEGMENT_KINDS:
        raise InputError(f"{where}: kind must be one of {', '.join(SEGMENT_KINDS)}, got {kind!r}")
    extra = set(seg) - {"t_start", "t_end", "kind", "heading", *SEGMENT_KINDS[kind]}
    if extra:
        raise InputError(f"{where}: unknown key(s) {sorted(extra)} for a {kind} segment "
                         f"(it takes {', '.join(SEGMENT_KINDS[kind])})")
    vals = {}
    for key in ("t_start", *SEGMENT_KINDS[kind], *(("t_end",) if "t_end" in seg else ())):
        vals[key] = finite_number(seg.get(key), f"{where}: '{key}'")
        limit = VALUE_LIMITS.get(key)
        if limit is not None and abs(vals[key]) > limit:
            raise InputError(f"{where}: '{key}' = {vals[key]:g} is beyond +-{limit:g}; no vehicle follows such "
                             f"a reference (check the unit and the exponent)")
    for key in ("t_start", "t_end"):
        if key in vals and not 0 <= vals[key] <= MAX_TIME_S:
            raise InputError(f"{where}: '{key}' = {vals[key]:g} s must be between 0 and {MAX_TIME_S:g} s")
    return vals


def _check_joint(prev_end, t0: float, previous: str, where: str) -> None:
    """Refuse a gap or an overlap between the previous segment (ending at ``prev_end``) and this one."""
    if prev_end is None:
        raise InputError(f"{previous} has no t_end; only the last segment may be open-ended")
    if t0 > prev_end:
        raise InputError(f"{where}: gap between t = {prev_end:g} and t_start = {t0:g} s; "
                         f"make t_start equal the previous segment's t_end")
    if t0 < prev_end:
        raise InputError(f"{where}: overlaps the previous segment (t_start = {t0:g} < its t_end "
                         f"= {prev_end:g} s); make t_start equal the previous t_end")


def _segment_row(kind: str, vals: dict) -> tuple:
    """The reference-table row of a segment: ``(t_start, c0, c1, c2, c3, c4)`` (see :class:`Reference`)."""
    t0 = vals["t_start"]
    if kind == "constant":
        return (t0, vals["depth"], 0.0, 0.0, 0.0, 0.0)
    if kind == "ramp":
        return (t0, vals["depth"] - vals["rate"] * t0, vals["rate"], 0.0, 0.0, 0.0)
    return (t0, vals["mean"], 0.0, vals["amplitude"], vals["omega"], vals["phase"])


def _extremum_candidates(ref: Reference, t_final: float) -> np.ndarray:
    """Times at which z_d can reach its extremes on [0, t_final] (see check_below_surface)."""
    starts = [r[0] for r in ref.rows if r[0] <= t_final]
    ends = [*starts[1:], t_final]
    out = []
    for (t0, _c0, _c1, c2, c3, c4), t1 in zip(ref.rows, ends, strict=False):   # rows after t_final: none
        # the next piece starts at t1: approach it from below
        pts = [t0, np.nextafter(t1, t0) if t1 > t0 else t0, *np.linspace(t0, t1, 2000, endpoint=False)]
        if c2 != 0 and c3 != 0:
            k0, k1 = sorted(((c3 * t0 + c4) / math.pi, (c3 * t1 + c4) / math.pi))
            first, last = math.ceil(k0), math.floor(k1)
            if last - first < 4000:
                ks = np.arange(first, last + 1, dtype=float)
            else:                                        # a fast cosine: its first and last 2000 extrema
                ks = np.concatenate([first + np.arange(2000.0), last - np.arange(2000.0)])
            pts.extend(((ks * math.pi - c4) / c3).tolist())
        out.extend(p for p in pts if t0 <= p <= t1)
    # sorted(set()) and not np.unique: the same array, without loading numpy.ma (~15 ms of every sim's start)
    return np.array(sorted(set(out)), dtype=float)


def check_below_surface(ref: Reference, t_final: float, where: str = "", depth_max: float | None = None,
                        z_min: float | None = None) -> None:
    """Raise :class:`InputError` if z_d < 0 (above the surface) or z_d > depth_max anywhere on [0, t_final].

    Parameters
    ----------
    ref : Reference
    t_final : float
        End of the checked window, s.  Each segment is checked at its ends
        and at the extrema of its cosine (where c3 t + c4 is a multiple of
        pi), plus up to 2000 samples in between, so the check is exact for
        the constant, ramp and cosine pieces and costs the same for any
        ``t_final``.
    where : str
        Name for the message.
    depth_max : float, optional
        Deepest allowed target, m (the simulation's depth limit).
    z_min : float, optional
        Shallowest allowed target, m (the depth envelope's surface margin, ``--z-min``).
    """
    t = _extremum_candidates(ref, t_final)
    z = ref.evaluate(t)[0]
    if np.any(z < 0):
        k = int(np.argmax(z < 0))
        raise InputError(f"{where or ref.name}: desired depth z_d = {z[k]:.3g} m at t = {t[k]:g} s is above "
                         f"the surface; depth targets must be below it (z_d >= 0, z positive down)")
    if z_min is not None and np.any(z < z_min):
        k = int(np.argmax(z < z_min))
        raise InputError(f"{where or ref.name}: desired depth z_d = {z[k]:.3g} m at t = {t[k]:g} s is shallower than "
                         f"the envelope's z_min = {z_min:g} m (the surface margin); keep z_d >= z_min or lower --z-min")
    if depth_max is not None and np.any(z > depth_max):
        k = int(np.argmax(z > depth_max))
        raise InputError(f"{where or ref.name}: desired depth z_d = {z[k]:.3g} m at t = {t[k]:g} s is deeper "
                         f"than --depth-max {depth_max:g} m; raise --depth-max or change the reference")


#: Depth of the ``constant`` preset (Fig. 5-6 give no value; 20 m is the first level of Fig. 9), m.
CONSTANT_DEPTH_M = 20.0
PRESETS = {"constant": lambda: constant(CONSTANT_DEPTH_M), "composite": composite, "uncertain": uncertain}
#: Default final time of each preset, s.
PRESET_T_FINAL = {"constant": 100.0, "composite": 300.0, "uncertain": 300.0}


def resolve(scenario: str) -> tuple[Reference, float]:
    """Reference and default final time of a preset name or a reference TOML file.

    Parameters
    ----------
    scenario : str
        ``constant``, ``composite``, ``uncertain``, or a path to a reference TOML file.

    Returns
    -------
    tuple
        ``(Reference, t_final_s)``; a file's default final time is its last
        segment's ``t_end`` or, if open-ended, its start + 100 s.

    Raises
    ------
    InputError
        For an unknown name that is not an existing file.
    """
    if scenario in PRESETS:
        return PRESETS[scenario](), PRESET_T_FINAL[scenario]
    path = pathlib.Path(scenario)
    if not path.is_file():
        raise InputError(f"unknown scenario '{scenario}': use one of {', '.join(PRESETS)} "
                         f"or the path of a reference TOML file")
    ref = load_reference(path)
    return ref, float(ref.t_end if ref.t_end is not None else ref.rows[-1][0] + OPEN_END_S)


#: A jump of z_d at a segment boundary larger than this is reported (``sim`` warns), m.
JUMP_WARN_M = 0.01


def discontinuities(ref: Reference, t_final: float | None = None) -> dict:
    """Where z_d jumps and where z_d_dot kinks at the segment boundaries (up to ``t_final``).

    A z_d jump asks the vehicle to be somewhere else at once: the error jumps
    by as much and the counterweight saturates (the README's first example
    reference once jumped 10 m this way).  A z_d_dot kink is milder: theta_d
    (eq. 18b) jumps by the kink over U0.

    Parameters
    ----------
    ref : Reference
    t_final : float, optional
        Boundaries after this time are ignored.

    Returns
    -------
    dict
        ``jumps``: ``{"t", "z_d_before_m", "z_d_after_m", "jump_m"}`` for each
        boundary where |jump| > :data:`JUMP_WARN_M`; ``kinks``: ``{"t",
        "z_d_dot_before_m_s", "z_d_dot_after_m_s"}`` for each boundary where
        z_d_dot changes (by more than 1e-9 m/s).
    """
    jumps, kinks = [], []
    for row in ref.rows[1:]:
        ts = row[0]
        if t_final is not None and ts >= t_final:
            break
        (z0, z1), (v0, v1) = ref.evaluate(np.array([np.nextafter(ts, -np.inf), ts]))[:2]
        if abs(z1 - z0) > JUMP_WARN_M:
            jumps.append({"t": float(ts), "z_d_before_m": float(z0), "z_d_after_m": float(z1),
                          "jump_m": float(z1 - z0)})
        if abs(v1 - v0) > 1e-9:
            kinks.append({"t": float(ts), "z_d_dot_before_m_s": float(v0), "z_d_dot_after_m_s": float(v1)})
    return {"jumps": jumps, "kinks": kinks}
