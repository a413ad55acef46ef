"""Vehicle parameter files: loading and validation (the schema is :mod:`.schema`).

A vehicle file is TOML; its tables only group the values.  The resolved
parameter set uses the flat canonical names of
``docs/reference/parameter-names.md`` (SI units).  Loading validates the file
completely: a malformed or non-physical file raises :class:`VehicleError`
naming the key and the file, never a traceback and never a silently wrong
model.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import pathlib
import re
from importlib import resources

import numpy as np

from ..errors import VehicleError
from ..files import parse_toml, read_input
from . import mechanisms
from .dynamics import mass_matrix_function, mass_matrix_min_eigenvalue
from .schema import ENVELOPE_INFO, PARAM_NAMES, SCHEMA, TABLE_OF

_TOP_LEVEL = ("name",)

#: Parameters a file may leave out, with their default.  ``counterweight_inertia`` switches on the
#: counterweight's own contribution to the pitch and yaw inertias, I_yy(x_m) = I_yy + m_m x_m**2 (and
#: I_zz), as a point mass; 0 (off) is the paper's model, where I_yy is constant.  Absent from older files.
#: A file without a [rudder] table has no rudder (zero lift, zero travel): the paper's model.
OPTIONAL = {"counterweight_inertia": 0.0, "Y_uudr": 0.0, "N_uudr": 0.0, "delta_r_max": 0.0,
            "delta_r_rate_max": 1.0}
#: Parameters that are switches (0 = off, 1 = on); the file may write them as true / false.
SWITCHES = ("counterweight_inertia",)

#: Strictly positive parameters (name -> what it is, for the message).
POSITIVE = {
    "rho": "fluid density", "g": "gravity", "m_h": "hull mass", "m_m": "counterweight mass",
    "I_xx": "roll inertia", "I_yy": "pitch inertia", "I_zz": "yaw inertia",
    "x_m_rate_max": "counterweight speed limit", "V_fix": "fixed volume",
    "S_c": "cylinder cross-section", "l_c": "cylinder length", "U0": "operating speed",
    "n0": "propeller speed", "K_T": "thrust coefficient", "delta_r_rate_max": "rudder rate limit",
}
#: Damping coefficients that must be negative for the hull to be dissipative.
NEGATIVE = ("X_uu", "Y_vv", "Z_ww", "M_qq", "N_rr", "K_pp")

DEFAULT_VEHICLE = "auv2000.toml"
#: Characters a vehicle name may hold (1 to 80 of them).  The name is copied into generated C
#: (as an escaped string literal) and into comment lines of the test-vector file; this set has no
#: quote, backslash, '?', '*', '#', control or non-ASCII character, so no name can close a comment,
#: splice a line, form a trigraph or start a new line there (issue 14).
NAME_PATTERN = re.compile(r"[A-Za-z0-9 _.,:;()+/-]{1,80}")
#: Largest magnitude of any parameter (SI).  No physical value comes near it (a ship's mass is 1e8 kg),
#: and it keeps every product in the model (the mass matrix, the moments, W and B) far from overflow;
#: values past it are typing errors.
MAX_MAGNITUDE = 1e12


@dataclasses.dataclass(frozen=True)
class Vehicle:
    """A loaded, validated vehicle.

    Attributes
    ----------
    name : str
        Human-readable vehicle name from the file.
    params : dict[str, float]
        Resolved parameters by canonical flat name, SI units; the piston
        position ``x_p`` is numeric (solved for B = W when the file says
        ``"neutral"``).
    source : pathlib.Path
        The file the vehicle was loaded from.
    x_p_neutral : bool
        True when the file asked for the piston to be solved for B = W.
    envelope : tuple or None
        ``(z_min, z_max)`` of the file's optional ``[envelope]`` table, m (None: no envelope).
    """

    name: str
    params: dict
    source: pathlib.Path
    x_p_neutral: bool = False
    envelope: tuple | None = None

    def __getitem__(self, key: str) -> float:
        return self.params[key]

    def params_json(self) -> str:
        """Return the parameters as canonical JSON (keys sorted): the key of every cache built from this vehicle.

        The one spelling of that key: the symbolic functions' in-memory caches and the generated
        libraries' build keys are all filed under it, and ``json.loads`` gives the parameters back.
        """
        return json.dumps(self.params, sort_keys=True)

    def vector(self) -> list[float]:
        """Return the parameters as a list in :data:`PARAM_NAMES` order."""
        return [self.params[n] for n in PARAM_NAMES]

    def derived(self, x_m: float = 0.0) -> dict[str, float]:
        """Return the derived quantities of parameter-names.md at counterweight position ``x_m``.

        Parameters
        ----------
        x_m : float
            Counterweight position in m (eq. 7).

        Returns
        -------
        dict
            ``m``, ``W`` (eq. 8), ``x_G``, ``y_G``, ``z_G`` (eq. 7), ``B`` (eq. 6),
            ``x_B``, ``y_B``, ``z_B`` (eq. 5), ``V_var`` (eq. 4), and the
            propeller thrust and torque at ``n0``.
        """
        p = self.params
        out = dict(zip(("m", "W"), mechanisms.mass_and_weight(p), strict=True))
        out.update(zip(("x_G", "y_G", "z_G"), mechanisms.centre_of_gravity(p, x_m), strict=True))
        out.update(zip(("B", "x_B", "y_B", "z_B", "V_var"), mechanisms.buoyancy(p, p["x_p"]), strict=True))
        thrust, torque = mechanisms.propeller(p, p["n0"])
        out["X_prop_n0"], out["K_prop_n0"] = thrust, torque
        return {k: float(v) for k, v in out.items()}

    def replace(self, **changes: float) -> Vehicle:
        """Return a copy with some parameters changed (validated again).

        Parameters
        ----------
        **changes : float
            New values by flat name.

        Returns
        -------
        Vehicle
            If the file solved the piston for B = W and ``x_p`` is not among
            the changes, the piston is solved again for the new parameters.
        """
        unknown = [k for k in changes if k not in self.params]
        if unknown:
            raise VehicleError(f"unknown parameter(s) {unknown}; valid names: {', '.join(PARAM_NAMES)}")
        params = dict(self.params, **{k: float(v) for k, v in changes.items()})
        neutral = self.x_p_neutral and "x_p" not in changes
        if neutral:                                  # the file asks for B = W: re-trim for the new masses
            params["x_p"] = _neutral_piston(params)
        _check_physical(params, self.source)
        return dataclasses.replace(self, params=params, x_p_neutral=neutral)


def default_vehicle_path() -> pathlib.Path:
    """Return the path of the packaged default vehicle file (AUV2000)."""
    return pathlib.Path(str(resources.files("auvdepth.model") / "vehicles" / DEFAULT_VEHICLE))


def load_vehicle(path: str | pathlib.Path | None = None) -> Vehicle:
    """Load and validate a vehicle parameter file.

    Parameters
    ----------
    path : str or pathlib.Path, optional
        TOML file; the packaged AUV2000 file when None.

    Returns
    -------
    Vehicle
        The validated vehicle with resolved flat parameters.

    Raises
    ------
    VehicleError
        On a syntax error (with line), an unknown key (with the nearest valid
        name), a missing key, a wrong type, NaN/inf, or a non-physical value.
        The message names the key and the file.
    """
    path = pathlib.Path(path) if path is not None else default_vehicle_path()
    text = read_input(path, "vehicle file", VehicleError, hint="; pass an existing TOML file with --vehicle")
    return parse_vehicle(text, path)


def parse_vehicle(text: str, path: str | pathlib.Path = "<string>") -> Vehicle:
    """Parse and validate the text of a vehicle file (see :func:`load_vehicle`).

    Parameters
    ----------
    text : str
        TOML text.
    path : str or pathlib.Path
        Where the text came from, for messages.

    Returns
    -------
    Vehicle
    """
    path = pathlib.Path(path)
    data = parse_toml(text, path, VehicleError)

    params = _read_tables(data, path)

    for name, default in OPTIONAL.items():
        params.setdefault(name, default)
    missing = [f"{TABLE_OF[n]}.{n}" for n in PARAM_NAMES if n not in params]
    if missing:
        raise VehicleError(f"{path}: missing key(s) {', '.join(missing)}; every parameter must be given "
                           f"(copy the default file from `auvdepth params --path` and edit it)")

    neutral = params["x_p"] == "neutral"
    if neutral:
        params["x_p"] = _neutral_piston(params)
    _check_physical(params, path)
    name = data.get("name", path.stem)
    if not NAME_PATTERN.fullmatch(name):           # no name in the file: the file's stem, made safe
        name = re.sub(r"[^A-Za-z0-9 _.,:;()+/-]", "_", name)[:80] or "vehicle"
    return Vehicle(name=name, params=params, source=path, x_p_neutral=neutral,
                   envelope=read_envelope(data.get(ENVELOPE_TABLE), path))


#: The optional table of the depth envelope (:data:`~auvdepth.model.schema.ENVELOPE_INFO`).
ENVELOPE_TABLE = "envelope"


def read_envelope(table, path) -> tuple | None:
    """``(z_min, z_max)`` of an ``[envelope]`` table, m, checked; None without one.

    ``z_max`` is given, or follows from ``bottom_depth - min_altitude``; 0 <= z_min < z_max.
    """
    if table is None:
        return None
    if not isinstance(table, dict):
        raise VehicleError(f"{path}: '{ENVELOPE_TABLE}' must be a table [{ENVELOPE_TABLE}] with z_min and z_max "
                           f"(or bottom_depth and min_altitude)")
    for name in table:
        if name not in ENVELOPE_INFO:
            raise VehicleError(f"{path}: unknown key '{ENVELOPE_TABLE}.{name}'{_suggest(name, ENVELOPE_INFO)}")
    v = {n: _number(path, ENVELOPE_TABLE, n, x) for n, x in table.items()}
    bottom = ("bottom_depth" in v, "min_altitude" in v)
    if "z_min" not in v or ("z_max" in v) == any(bottom) or any(bottom) != all(bottom):
        raise VehicleError(f"{path}: [{ENVELOPE_TABLE}] needs z_min and either z_max or both bottom_depth and "
                           f"min_altitude (m), e.g. z_min = 0.5 and z_max = 60")
    z_max = v["z_max"] if "z_max" in v else v["bottom_depth"] - v["min_altitude"]
    if "min_altitude" in v and v["min_altitude"] < 0:
        _fail(path, "min_altitude", f"= {v['min_altitude']:g} m: the altitude over the bottom must be >= 0")
    if not 0 <= v["z_min"] < z_max:
        raise VehicleError(f"{path}: [{ENVELOPE_TABLE}] gives z_min = {v['z_min']:g} m and z_max = {z_max:g} m: "
                           f"need 0 <= z_min < z_max (z positive down)")
    return (v["z_min"], z_max)


def _read_tables(data: dict, path) -> dict:
    """The parameters of a parsed vehicle file by flat name (tables and keys checked, values numbers)."""
    params: dict[str, float] = {}
    for key, value in data.items():
        if key in _TOP_LEVEL:
            _check_name(value, path)
            continue
        if key == ENVELOPE_TABLE:                    # not model parameters: read_envelope
            continue
        if key not in SCHEMA:
            raise VehicleError(f"{path}: unknown table or key '{key}'{_suggest(key, [*SCHEMA, *_TOP_LEVEL, ENVELOPE_TABLE])}")
        if not isinstance(value, dict):
            raise VehicleError(f"{path}: '{key}' must be a table [{key}] of parameters")
        for name, v in value.items():
            if name not in SCHEMA[key]:
                where = TABLE_OF.get(name)
                hint = (f"; '{name}' belongs in table [{where}]" if where
                        else _suggest(name, SCHEMA[key]))
                raise VehicleError(f"{path}: unknown key '{key}.{name}'{hint}")
            params[name] = _number(path, key, name, v)
    return params


def _check_name(value, path) -> None:
    """Refuse a vehicle ``name`` that is not a short plain string (it is copied into generated C)."""
    if not isinstance(value, str):
        raise VehicleError(f"{path}: 'name' must be a string, got {type(value).__name__}")
    if not NAME_PATTERN.fullmatch(value):
        raise VehicleError(f"{path}: 'name' = {value!r} must be 1 to 80 characters among letters, digits, "
                           f"space and _ . , : ; ( ) + / - (it is copied into generated C)")


def _neutral_piston(params: dict) -> float:
    """The piston for B = W, or NaN when it cannot be computed (the checks then name the cause)."""
    try:
        with np.errstate(all="ignore"):
            return float(mechanisms.piston_for_neutral_buoyancy(params))
    except (ZeroDivisionError, OverflowError):
        return math.nan


def _number(path, table, name, v):
    if name == "x_p" and v == "neutral":
        return v
    if name in SWITCHES:
        if isinstance(v, bool) or v in (0, 1):
            return float(v)
        raise VehicleError(f"{path}: '{table}.{name}' must be true or false (or 1 / 0), got {v!r}")
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        extra = ' or the string "neutral"' if name == "x_p" else ""
        raise VehicleError(f"{path}: '{table}.{name}' must be a number{extra}, got {type(v).__name__} {v!r}")
    try:
        v = float(v)
    except OverflowError:
        raise VehicleError(f"{path}: '{table}.{name}' is an integer too large for a floating-point number; "
                           f"every parameter must be a finite number of magnitude <= {MAX_MAGNITUDE:g}") from None
    if not math.isfinite(v):
        raise VehicleError(f"{path}: '{table}.{name}' is {v}; every parameter must be a finite number")
    if abs(v) > MAX_MAGNITUDE:
        raise VehicleError(f"{path}: '{table}.{name}' = {v:g} is beyond the magnitude {MAX_MAGNITUDE:g} of any "
                           f"physical value in SI units; check its unit and exponent")
    return v


def _suggest(name, candidates):
    close = difflib.get_close_matches(name, list(candidates), n=1, cutoff=0.5)
    return f"; did you mean '{close[0]}'?" if close else f"; valid names: {', '.join(candidates)}"


def _fail(path, name, msg):
    raise VehicleError(f"{path}: '{TABLE_OF.get(name, '')}.{name}' {msg}")


#: Derived quantities checked finite at load time, and the parameters they come from (for the message).
_DERIVED_INPUTS = {
    "m": ("m_h", "m_m"), "W": ("m_h", "m_m", "g"), "x_G": ("m_h", "l_hx", "m_m", "x_m_min", "x_m_max"),
    "y_G": ("m_h", "l_hy"), "z_G": ("m_h", "l_hz"), "B": ("rho", "g", "V_fix", "S_c", "x_p"),
    "x_B": ("l_fix", "x_p"), "y_B": ("V_fix",), "z_B": ("V_fix",), "V_var": ("S_c", "x_p"),
    "X_prop_n0": ("K_T", "n0"), "K_prop_n0": ("K_Q", "K_T", "n0"),
}


def _check_derived_finite(p: dict, path) -> None:
    """Refuse a parameter set whose derived quantities (eqs. 4-8) or mass matrix are not finite."""
    probe = Vehicle(name="probe", params=p, source=pathlib.Path(path))
    for x_m in (p["x_m_min"], p["x_m_max"]):
        try:
            with np.errstate(all="ignore"):
                derived = probe.derived(x_m)
        except (ZeroDivisionError, OverflowError):
            derived = dict.fromkeys(_DERIVED_INPUTS, math.inf)
        for q, v in derived.items():
            if not math.isfinite(v):
                inputs = ", ".join(f"{TABLE_OF[n]}.{n} = {p[n]:g}" for n in _DERIVED_INPUTS.get(q, ()))
                raise VehicleError(f"{path}: the derived {q} = {v} is not finite (it overflows); check the "
                                   f"magnitudes of {inputs}")
    with np.errstate(all="ignore"):
        finite = all(np.all(np.isfinite(np.array(mass_matrix_function()(x_m, [p[n] for n in PARAM_NAMES]))))
                     for x_m in (p["x_m_min"], p["x_m_max"]))
    if not finite:
        big = sorted(PARAM_NAMES, key=lambda n: -abs(p[n]))[:3]
        raise VehicleError(f"{path}: the mass matrix is not finite (it overflows); the largest values are "
                           + ", ".join(f"{TABLE_OF[n]}.{n} = {p[n]:g}" for n in big))


def _check_rudder(p: dict, path) -> None:
    """The rudder's travel is a half-angle in [0, 45 deg]; its lift and moment coefficients have Prestero's signs."""
    if not 0.0 <= p["delta_r_max"] <= math.radians(45.0):
        _fail(path, "delta_r_max", f"= {p['delta_r_max']:g} rad: the rudder travel must be in [0, 0.785] rad "
                                   f"(0 to 45 deg; REMUS-class fins stall past about 25 deg)")
    if p["Y_uudr"] < 0 or p["N_uudr"] > 0:
        _fail(path, "N_uudr" if p["N_uudr"] > 0 else "Y_uudr",
              f": Y_uudr = {p['Y_uudr']:g}, N_uudr = {p['N_uudr']:g}: a tail rudder has Y_uudr >= 0 and "
              f"N_uudr <= 0 (Prestero: 9.64, -6.15); flip both signs if your file uses the opposite convention")


def _check_physical(p: dict, path) -> None:
    """Reject non-physical parameter sets (see :func:`load_vehicle`)."""
    _check_signs(p, path)
    _check_rudder(p, path)
    _check_derived_finite(p, path)
    for name in SWITCHES:
        if p[name] not in (0.0, 1.0):
            _fail(path, name, f"= {p[name]:g}: a switch must be 0 (off) or 1 (on)")
    _check_mass_matrix_definite(p, path)
    _check_ballast(p, path)
    _check_trim_reachable(p, path)


def _check_signs(p: dict, path) -> None:
    """Positive sizes, dissipative damping, positive total inertias and masses, an ordered travel."""
    for name, what in POSITIVE.items():
        if p[name] <= 0:
            _fail(path, name, f"= {p[name]:g}: the {what} must be > 0")
    for name in NEGATIVE:
        if p[name] >= 0:
            _fail(path, name, f"= {p[name]:g}: this damping coefficient must be < 0 (dissipative)")
    for inertia, added in (("I_xx", "K_pdot"), ("I_yy", "M_qdot"), ("I_zz", "N_rdot")):
        if p[inertia] - p[added] <= 0:
            _fail(path, added, f"= {p[added]:g} makes {inertia} - {added} = {p[inertia] - p[added]:g} <= 0: "
                               f"the total (rigid + added) inertia must be positive")
    m = p["m_h"] + p["m_m"]
    for name in ("X_udot", "Y_vdot", "Z_wdot"):
        if m - p[name] <= 0:
            _fail(path, name, f"= {p[name]:g} makes m - {name} <= 0: the total mass must be positive")
    if p["x_m_min"] >= p["x_m_max"]:
        _fail(path, "x_m_min", f"= {p['x_m_min']:g} is not below x_m_max = {p['x_m_max']:g}: "
                               f"the counterweight travel must have x_m_min < x_m_max")


def _check_mass_matrix_definite(p: dict, path) -> None:
    """The mass matrix (rigid body + added mass, with the counterweight anywhere in its travel) must be
    positive definite: M is affine in x_m, so checking both ends of the travel covers it."""
    try:
        with np.errstate(all="ignore"):
            lam = mass_matrix_min_eigenvalue([p[n] for n in PARAM_NAMES], (p["x_m_min"], p["x_m_max"]))
    except np.linalg.LinAlgError:
        lam = math.nan
    if not lam > 0:
        _fail(path, "m_m", f"= {p['m_m']:g} kg with the CG offsets (l_hz = {p['l_hz']:g} m) and travel "
                           f"[{p['x_m_min']:g}, {p['x_m_max']:g}] m gives a mass matrix that is not positive "
                           f"definite (smallest eigenvalue {lam:.3g}): reduce the CG offsets, the counterweight's "
                           f"mass or travel, or raise the inertias")


def _check_ballast(p: dict, path) -> None:
    """Ballast: the piston must lie inside the cylinder (eq. 4)."""
    if 0.0 <= p["x_p"] <= p["l_c"]:
        return
    m = p["m_h"] + p["m_m"]
    need = mechanisms.piston_for_neutral_buoyancy(p)
    if 0 <= need <= p["l_c"]:
        _fail(path, "x_p", f"= {p['x_p']:g} m is outside the cylinder [0, l_c = {p['l_c']:g}] m")
    # B = W out of reach: the usual cause is a changed mass (e.g. m_m edited alone), so say which
    # total mass the ballast can balance and the m_h that keeps the piston mid-cylinder.
    lo, hi = sorted(mechanisms.buoyancy(p, x)[0] / p["g"] for x in (0.0, p["l_c"]))
    m_mid = mechanisms.buoyancy(p, 0.5 * p["l_c"])[0] / p["g"]
    _fail(path, "x_p", f"= {p['x_p']:g} m: the total mass m = m_h + m_m = {m:.4g} kg cannot be ballasted to "
                       f"B = W (the piston can balance {lo:.4g} to {hi:.4g} kg; B = W would need x_p = "
                       f"{need:.4g} m, outside [0, l_c = {p['l_c']:g}] m). If you changed m_m, keep the total "
                       f"mass by changing m_h by the opposite amount (m_h = {m_mid - p['m_m']:.6g} kg puts the "
                       f"piston mid-cylinder); else change V_fix, S_c or l_c")


def _check_trim_reachable(p: dict, path) -> None:
    """The counterweight must be able to reach the level-flight trim position
    (x_G W = x_B B at theta = 0, eqs. 3e and 7)."""
    m = p["m_h"] + p["m_m"]
    W = m * p["g"]
    B, x_B, *_ = mechanisms.buoyancy(p, p["x_p"])
    x_m_trim = (m * x_B * B / W - p["m_h"] * p["l_hx"]) / p["m_m"]
    if not p["x_m_min"] <= x_m_trim <= p["x_m_max"]:
        _fail(path, "x_m_max" if x_m_trim > p["x_m_max"] else "x_m_min",
              f": the counterweight travel [{p['x_m_min']:g}, {p['x_m_max']:g}] m cannot reach the level-trim "
              f"position x_m = {x_m_trim:.4g} m; move l_hx or widen the travel")
