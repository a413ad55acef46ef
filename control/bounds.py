"""Bounds of the Lyapunov analysis (Assumptions 1-5): the keys, their check, the packaged defaults.

The keys (:data:`BOUND_NAMES`) are ``Delta_v``, ``Delta_w``, ``Delta_r``
(Assumption 5), ``Delta_phi`` (|cos φ - 1|), ``Delta_zd``,
``Delta_theta_d_dot`` (Assumption 2), ``Delta_d`` (Assumption 1),
``u_max``, ``u_min`` (Assumption 4) and ``theta_max_deg`` (Assumption 3).
The defaults (:func:`default_bounds`) live in the packaged file
``bounds_default.toml`` next to this module, which says where each value
comes from; a ``--bounds FILE`` has the same keys.
"""

from __future__ import annotations

import functools
import json
import pathlib
import tomllib
from importlib import resources

from ..errors import InputError, finite_number
from ..files import read_toml

#: Keys of a bounds mapping / file.
BOUND_NAMES = ("Delta_v", "Delta_w", "Delta_r", "Delta_phi", "Delta_zd", "Delta_theta_d_dot", "Delta_d",
               "u_max", "u_min", "theta_max_deg")
DEFAULT_BOUNDS_FILE = "bounds_default.toml"



#: Bound -> (unit, meaning), for the file-formats reference; a test checks every name has one.
BOUND_INFO = {
    "Delta_v": ("m/s", "Assumption 5: sup |v cos(theta) sin(phi)|"),
    "Delta_w": ("m/s", "Assumption 5: sup |w cos(theta) cos(phi)|"),
    "Delta_r": ("rad/s", "Assumption 5: sup |r sin(phi)|"),
    "Delta_phi": ("-", "Remark 2: sup |cos(phi) - 1| (at most 2); enters condition 2 of eq. 34"),
    "Delta_zd": ("m/s", "Assumption 2: sup |z_d_dot|"),
    "Delta_theta_d_dot": ("rad/s", "Assumption 2: sup |theta_d_dot|"),
    "Delta_d": ("rad/s³", "Assumption 1: sup |d_dot|"),
    "u_max": ("m/s", "Assumption 4: largest surge speed; enters eq. 34"),
    "u_min": ("m/s", "Assumption 4: smallest surge speed (at most u_max); enters condition 1 of eq. 34"),
    "theta_max_deg": ("deg", "Assumption 3: largest |pitch|, in (0, 90)"),
}


def validate_bounds(values, where: str = "bounds") -> dict:
    """Check a bounds mapping and return it as a dict of floats in :data:`BOUND_NAMES` order.

    Parameters
    ----------
    values : mapping
        One value per name of :data:`BOUND_NAMES`.
    where : str
        Name for messages (file name).

    Returns
    -------
    dict

    Raises
    ------
    InputError
        Naming the key, for unknown or missing keys, non-numbers, negative
        values, ``u_min > u_max``, ``theta_max_deg`` outside (0, 90) or
        ``Delta_phi`` above 2 (|cos φ - 1| <= 2).
    """
    if not isinstance(values, dict):
        raise InputError(f"{where}: expected a table of bounds ({', '.join(BOUND_NAMES)})")
    unknown = [k for k in values if k not in BOUND_NAMES]
    if unknown:
        raise InputError(f"{where}: unknown key(s) {', '.join(map(repr, unknown))}; the keys are "
                         f"{', '.join(BOUND_NAMES)}")
    out = {}
    for k in (k for k in BOUND_NAMES if k in values):
        v = finite_number(values[k], f"{where}: '{k}'")
        if v < 0:
            raise InputError(f"{where}: '{k}' = {v:g} must be >= 0 (it bounds an absolute value)")
        out[k] = float(v)
    missing = [k for k in BOUND_NAMES if k not in values]
    if missing:
        raise InputError(f"{where}: missing key(s) {', '.join(missing)}")
    out = {k: out[k] for k in BOUND_NAMES}
    if out["u_min"] > out["u_max"]:
        raise InputError(f"{where}: 'u_min' = {out['u_min']:g} is above 'u_max' = {out['u_max']:g}")
    if not 0 < out["theta_max_deg"] < 90:
        raise InputError(f"{where}: 'theta_max_deg' = {out['theta_max_deg']:g} must be in (0, 90) deg")
    if out["Delta_phi"] > 2:
        raise InputError(f"{where}: 'Delta_phi' = {out['Delta_phi']:g} bounds |cos(phi) - 1| and cannot exceed 2")
    return out


def load_bounds(path) -> dict:
    """Read a bounds TOML file (flat ``key = number`` lines, keys :data:`BOUND_NAMES`).

    Parameters
    ----------
    path : str or pathlib.Path

    Returns
    -------
    dict
        Validated bounds (:func:`validate_bounds`).

    Raises
    ------
    InputError
        File missing, TOML syntax error, or invalid content (key named).
    """
    path = pathlib.Path(path)
    data = read_toml(path, "bounds file")
    return validate_bounds(data, str(path))


@functools.lru_cache(maxsize=1)
def _default_bounds_cached():
    text = resources.files(__package__).joinpath(DEFAULT_BOUNDS_FILE).read_text()
    return json.dumps(validate_bounds(tomllib.loads(text), DEFAULT_BOUNDS_FILE))


def default_bounds() -> dict:
    """The default bounds: the packaged ``bounds_default.toml`` (each value's source is commented there).

    Returns
    -------
    dict
        Keys :data:`BOUND_NAMES`.
    """
    return json.loads(_default_bounds_cached())


def default_bounds_path() -> pathlib.Path:
    """Path of the packaged default bounds file (a template for ``--bounds FILE``)."""
    return pathlib.Path(str(resources.files(__package__).joinpath(DEFAULT_BOUNDS_FILE)))
