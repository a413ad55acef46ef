"""Environment files: sensors, control period, actuators, current and waves, loaded and validated.

An environment is a TOML file with the sections of :data:`SCHEMA` (every key
required, units in the key names; the ``[waves]`` section may be left out: calm sea), or the name of a
packaged preset (:data:`PRESETS`: ``realistic``, ``realistic-waves`` (``realistic`` in a sea state),
and ``calm``, the paper's world through the environment loop).  Every error is one :class:`~auvdepth.errors.InputError`
line naming the file and the key: syntax, unknown keys (with the nearest
valid name), missing keys, types, NaN, ranges.  What depends on the plant
step h (periods and delays must be whole numbers of steps) is checked when
the run's inputs are built (:mod:`.env_inputs`).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import pathlib
from importlib import resources

from ...errors import InputError
from ...files import read_toml
from ...model.waves import MAX_WAVE_COMPONENTS, WAVE_COMPONENTS, deep_water_period, deep_water_wavelength

#: Packaged presets (``--environment NAME``).
PRESETS = ("realistic", "realistic-waves", "realistic-no-dvl", "calm")

#: Per section: key -> (kind, lower bound, upper bound, what it is). kind: "num" (finite),
#: "num_inf" (may be +inf: "none"/"never"; finite values are bounded), "step" (0 = none, or a
#: quantisation step >= STEP_MIN_FRACTION * upper bound), "bool", "vec3" (3 finite numbers), "count" (a whole number). Bounds
#: are inclusive; a lower bound written as ">0" is strict.  Every number is bounded (issue 25): what
#: the run derives from it (steps per period, value / step, exp(-h / tau)) stays representable; what
#: depends on the plant step is checked with the run (:mod:`.env_inputs`).
SCHEMA = {
    "depth_sensor": {"rate_hz": ("num", 1e-6, 1e6, "sample rate"), "noise_m": ("num", 0, 1e4, "noise (1 sigma)"),
                     "bias_m": ("num", -1e4, 1e4, "constant bias"), "resolution_m": ("step", 0, 1e3, "quantisation step"),
                     "delay_s": ("num", 0, 3600, "delay")},
    "imu": {"rate_hz": ("num", 1e-6, 1e6, "sample rate"), "delay_s": ("num", 0, 3600, "delay"),
            "attitude_noise_deg": ("num", 0, 360, "attitude noise (1 sigma)"),
            "attitude_bias_deg": ("num", -10, 10, "attitude bias"),
            "attitude_resolution_deg": ("step", 0, 90, "attitude quantisation step"),
            "rate_noise_deg_s": ("num", 0, 1e4, "rate noise (1 sigma)"),
            "rate_bias_deg_s": ("num", -10, 10, "rate bias"),
            "rate_resolution_deg_s": ("step", 0, 1e3, "rate quantisation step")},
    "dvl": {"rate_hz": ("num", 1e-6, 1e6, "ping rate"), "delay_s": ("num", 0, 3600, "delay"),
            "noise_m_s": ("num", 0, 100, "noise (1 sigma)"), "bias_m_s": ("num", -100, 100, "constant bias"),
            "resolution_m_s": ("step", 0, 100, "quantisation step"), "dropout": ("num", 0, 1, "dropout probability (1: no DVL)")},
    "control": {"period_s": ("num", ">0", 3600, "control period"), "compute_delay": ("bool", None, None, "compute delay")},
    "shifter": {"rate_max_m_s": ("num", 1e-9, 100, "speed limit"),
                "accel_max_m_s2": ("num_inf", 1e-9, 1e6, "acceleration limit"),
                "deadband_m": ("num", 0, 1, "deadband"), "resolution_m": ("step", 0, 1, "position resolution"),
                "stuck_at_s": ("num_inf", 0, None, "time the shifter sticks")},
    "propeller": {"time_constant_s": ("num", 0, 1e6, "lag time constant"), "start_from_rest": ("bool", None, None, "start")},
    "current": {"velocity_m_s": ("vec3", -3, 3, "earth-frame current"),
                "gauss_markov_sigma_m_s": ("vec3", 0, 3, "Gauss-Markov sigma"),
                "gauss_markov_tau_s": ("num", 1e-6, 1e9, "Gauss-Markov correlation time"),
                "shear_per_m": ("vec3", -1, 1, "linear shear")},
    # JONSWAP (auvdepth.model.waves): H_s up to sea state 7 (9 m), gamma within DNV-RP-C205's range of
    # the spectrum; a sea steeper than MAX_STEEPNESS is refused (_check_steepness).
    "waves": {"significant_height_m": ("num", 0, 9, "significant wave height H_s (0: no waves)"),
              "peak_period_s": ("num", 2, 25, "peak period T_p"),
              "from_deg": ("num", -360, 360, "direction the waves come from (0: north, 90: east)"),
              "peak_enhancement": ("num", 1, 7, "JONSWAP peak enhancement gamma (1: Pierson-Moskowitz)"),
              "components": ("count", 1, MAX_WAVE_COMPONENTS, "spectral components (equal-energy bins)")},
}
#: Sections a file may leave out, and what they are then (no waves).
OPTIONAL_SECTIONS = {"waves": {"significant_height_m": 0.0, "peak_period_s": 6.0, "from_deg": 0.0,
                               "peak_enhancement": 3.3, "components": WAVE_COMPONENTS}}
#: Steepest sea accepted: H_s / lambda_p <= 1 / 7 (the breaking limit of a regular wave), lambda_p = g T_p^2 / 2 pi.
MAX_STEEPNESS = 1.0 / 7.0
#: A quantisation step ("step" kind) is 0 (none) or at least this fraction of its upper bound: finer
#: steps make value / step overflow or lose every digit (v / 1e-320 is inf).
STEP_MIN_FRACTION = 1e-12


@dataclasses.dataclass(frozen=True)
class Environment:
    """A loaded, validated environment (one attribute per section of :data:`SCHEMA`)."""

    name: str
    """Preset name or file stem."""
    depth_sensor: dict
    """Pressure sensor: rate_hz, noise_m, bias_m, resolution_m, delay_s."""
    imu: dict
    """AHRS/IMU: rate_hz, delay_s, attitude (phi, theta, psi) and rate (p, q, r) noise, bias, resolution (deg)."""
    dvl: dict
    """DVL (u, v, w over ground): rate_hz, delay_s, noise_m_s, bias_m_s, resolution_m_s, dropout (1: no DVL,
    i.e. never a bottom lock: the law reads 0 without an estimator, the estimator runs DVL-free)."""
    control: dict
    """period_s, compute_delay (the command is applied one period later)."""
    shifter: dict
    """rate_max_m_s, accel_max_m_s2 (inf: none), deadband_m, resolution_m, stuck_at_s (inf: never)."""
    propeller: dict
    """time_constant_s (0: instantaneous), start_from_rest."""
    current: dict
    """velocity_m_s, gauss_markov_sigma_m_s, gauss_markov_tau_s, shear_per_m (earth frame: north, east, down)."""
    waves: dict = dataclasses.field(default_factory=lambda: dict(OPTIONAL_SECTIONS["waves"]))
    """significant_height_m (0: no waves), peak_period_s, from_deg, peak_enhancement (JONSWAP)."""
    source: str = ""
    """The file it was read from."""

    def replace(self, section: str, **values) -> Environment:
        """A copy with some keys of one section changed (validated like a file)."""
        if section not in SCHEMA:
            raise InputError(f"unknown environment section '{section}'{_suggest(section, SCHEMA)}")
        new = dict(getattr(self, section), **values)
        data = {s: dict(getattr(self, s)) for s in SCHEMA}
        data[section] = new
        return parse_environment(data, self.source or self.name, self.name)


def preset_path(name: str) -> pathlib.Path:
    """Path of a packaged preset."""
    return pathlib.Path(str(resources.files("auvdepth.scripts.simulation") / "environments" / f"{name}.toml"))


def load_environment(spec) -> Environment:
    """An environment from a preset name or a TOML file.

    Parameters
    ----------
    spec : str or pathlib.Path
        ``realistic``, ``calm`` or the path of a TOML file.

    Returns
    -------
    Environment

    Raises
    ------
    InputError
        One line naming the file and what is wrong.
    """
    spec = str(spec)
    if spec in PRESETS:
        path = preset_path(spec)
    else:
        path = pathlib.Path(spec)
        if path.suffix != ".toml" and not path.exists():
            raise InputError(f"--environment '{spec}' is neither a preset ({', '.join(PRESETS)}) nor a TOML file")
    data = read_toml(path, "environment file")
    return parse_environment(data, str(path), spec if spec in PRESETS else path.stem)


def parse_environment(data: dict, where: str, name: str) -> Environment:
    """Validate a parsed environment document (see :data:`SCHEMA`); raise one InputError line."""
    for sec in data:
        if sec not in SCHEMA:
            raise InputError(f"{where}: unknown section [{sec}]{_suggest(sec, SCHEMA)}")
        if not isinstance(data[sec], dict):
            raise InputError(f"{where}: '{sec}' must be a table [{sec}]")
    data = {**{s: dict(v) for s, v in OPTIONAL_SECTIONS.items()}, **data}
    missing = [s for s in SCHEMA if s not in data]
    if missing:
        raise InputError(f"{where}: missing section(s) {', '.join('[' + s + ']' for s in missing)}; "
                         f"every section of the environment must be given")
    out = {}
    for sec, keys in SCHEMA.items():
        table = data[sec]
        for k in table:
            if k not in keys:
                raise InputError(f"{where}: unknown key '{sec}.{k}'{_suggest(k, keys)}")
        absent = [k for k in keys if k not in table]
        if absent:
            raise InputError(f"{where}: missing key(s) {', '.join(sec + '.' + k for k in absent)}")
        out[sec] = {k: _value(where, sec, k, table[k], *spec) for k, spec in keys.items()}
    _check_steepness(where, out["waves"])
    return Environment(name=name, source=where, **out)


def _check_steepness(where, waves):
    """H_s / lambda_p at most :data:`MAX_STEEPNESS` (a steeper sea breaks; linear waves do not hold)."""
    hs, tp = waves["significant_height_m"], waves["peak_period_s"]
    if hs > MAX_STEEPNESS * deep_water_wavelength(tp):
        raise InputError(f"{where}: [waves] significant_height_m = {hs:g} m with peak_period_s = {tp:g} s is "
                         f"steeper than H_s / wavelength = 1/7 (breaking); use a longer period (at least "
                         f"{deep_water_period(hs / MAX_STEEPNESS):.3g} s) or a lower H_s")


def _value(where, sec, key, v, kind, lo, hi, what):
    label = f"{where}: '{sec}.{key}' ({what})"
    if kind == "bool":
        if not isinstance(v, bool):
            raise InputError(f"{label} must be true or false, got {_short(v)}")
        return v
    if kind == "count":
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise InputError(f"{label} must be a whole number from {lo} to {hi}, got {_short(v)}")
        return v
    if kind == "vec3":
        if not (isinstance(v, (list, tuple)) and len(v) == 3):
            raise InputError(f"{label} must be a list of 3 numbers [north, east, down], got {_short(v)}")
        return tuple(_number(label, x, "num", lo, hi) for x in v)
    return _number(label, v, kind, lo, hi)


def _number(label, v, kind, lo, hi):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise InputError(f"{label} must be a number, got {type(v).__name__} {_short(v)}")
    try:
        v = float(v)
    except OverflowError:                                   # a 400-digit integer
        raise InputError(f"{label} is an integer of {len(str(abs(v)))} digits; it must be a number in "
                         f"[{lo if lo != '>0' else 0:g}, {hi:g}]") from None
    if math.isnan(v) or (math.isinf(v) and not (kind == "num_inf" and v > 0)):
        raise InputError(f"{label} is {v}; it must be a finite number" + (" (or inf)" if kind == "num_inf" else ""))
    if math.isinf(v):
        return v
    if lo == ">0" and not v > 0:
        raise InputError(f"{label} must be > 0, got {v:g}")
    if lo not in (None, ">0") and v < lo:
        raise InputError(f"{label} must be >= {lo:g}, got {v:g}")
    if hi is not None and v > hi:
        raise InputError(f"{label} must be <= {hi:g}" + (" (or inf)" if kind == "num_inf" else "") + f", got {v:g}")
    if kind == "step" and 0 < v < STEP_MIN_FRACTION * hi:
        raise InputError(f"{label} = {v:g} is too fine to represent; use 0 (none) or at least "
                         f"{STEP_MIN_FRACTION * hi:g}")
    return v


def _short(v, limit=60):
    """``repr(v)`` cut to ``limit`` characters and stripped of control characters (for messages)."""
    text = "".join(c if c.isprintable() else "?" for c in repr(v))
    return text if len(text) <= limit else text[:limit] + "..."


def _suggest(name, candidates):
    close = difflib.get_close_matches(name, list(candidates), n=1, cutoff=0.5)
    return f" (did you mean '{close[0]}'?)" if close else f" (valid: {', '.join(candidates)})"
