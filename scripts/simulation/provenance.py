"""What a result was run with: the full resolved settings, the vehicle file's hash, the package version.

Every output of ``sim``, ``figures`` and ``montecarlo`` carries a record
built here, so a result can be traced (and rerun) afterwards.  The record is
derived from :class:`~.settings.SimSettings` by :func:`dataclasses.fields`,
so a field added to the settings is recorded without touching this module.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import pathlib
import textwrap

from ... import __version__
from ...control.gains import run_gains
from ...control.registry import LAWS
from ...files import sha256_file
from .settings import IDEAL_RATE, SimSettings, initial_counterweight

#: Hex digits of the settings hash in output names (32 bits: a clash needs ~65k different runs in one folder).
HASH_DIGITS = 8
#: Prefix of the provenance lines at the head of a run's CSV.
CSV_PREFIX = "# "
#: Key of the settings line in the CSV head (its value is the JSON of :func:`run_record`).
CSV_RECORD_KEY = "auvdepth-run"


def jsonable(value):
    """``value`` as plain JSON types.

    Tuples become lists, dict keys str, a dataclass (e.g. an environment) the
    dict of its fields, and a non-finite float the string ``"inf"``, ``"-inf"``
    or ``"nan"`` (strict JSON has no such numbers; :func:`.saved_run.settings_from_record`
    turns them back).
    """
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):      # numpy scalars
        return jsonable(value.item())
    return value


def _default(field: dataclasses.Field):
    if field.default is not dataclasses.MISSING:
        return field.default
    if field.default_factory is not dataclasses.MISSING:
        return field.default_factory()
    return dataclasses.MISSING


def settings_record(settings) -> dict:
    """Every field of a settings dataclass, defaults included, as JSON types (field order)."""
    return {f.name: jsonable(getattr(settings, f.name)) for f in dataclasses.fields(settings)}


def non_default(settings) -> dict:
    """The fields of a settings dataclass whose value differs from the field's default."""
    out = {}
    for f in dataclasses.fields(settings):
        value = getattr(settings, f.name)
        if jsonable(value) != jsonable(_default(f)):
            out[f.name] = jsonable(value)
    return out


def vehicle_record(vehicle) -> dict:
    """The vehicle's name, file path and SHA-256 of the file's bytes."""
    path = vehicle.source
    try:
        digest = sha256_file(path)
    except OSError:                             # a vehicle built in memory (parse_vehicle of a string)
        digest = None
    return {"name": vehicle.name, "path": str(path), "sha256": digest}


def resolved(vehicle, settings: SimSettings) -> dict:
    """What the settings' ``None`` and shorthand values became for this vehicle.

    Returns
    -------
    dict
        ``gains`` (every gain of the controller's family, by name, defaults and
        the vehicle's U0 included), ``shifter_speed_m_s`` (``inf`` recorded as
        None for the ideal actuator), ``x_m0_m``, ``x_m_travel_m``, and with an
        environment the ``estimator`` the run used.
    """
    names = LAWS.get(settings.controller).gain_names
    gains = run_gains(vehicle, settings.controller, settings.gains)
    rate = settings.x_m_rate_max if settings.x_m_rate_max is not None else vehicle["x_m_rate_max"]
    return {"gains": {n: float(g) for n, g in zip(names, gains)},
            "shifter_speed_m_s": None if settings.ideal_actuator else float(rate),
            "ideal_actuator_rate_m_s": IDEAL_RATE if settings.ideal_actuator else None,
            "x_m0_m": initial_counterweight(vehicle, settings.x_m0),
            "x_m_travel_m": [vehicle["x_m_min"], vehicle["x_m_max"]],
            **({"estimator": settings.estimator_used} if settings.environment is not None else {})}


def run_record(vehicle, ref, settings: SimSettings, backend: str = "generated", scenario: str | None = None) -> dict:
    """The provenance of one run: everything needed to rerun it.

    Parameters
    ----------
    vehicle : Vehicle
    ref : Reference
    settings : SimSettings
    backend : str
    scenario : str, optional
        What the user named (preset or file path); default ``ref.name``.

    Returns
    -------
    dict
        ``auvdepth_version``, ``scenario``, ``reference`` (name and rows),
        ``vehicle`` (:func:`vehicle_record`), ``backend``, ``settings`` (every
        field of :class:`SimSettings`), ``non_default`` and ``resolved``.
    """
    return {"auvdepth_version": __version__, "scenario": scenario or ref.name,
            "reference": {"name": ref.name, "rows": jsonable(ref.rows)},
            "vehicle": vehicle_record(vehicle), "backend": backend,
            "settings": settings_record(settings), "non_default": non_default(settings),
            "resolved": resolved(vehicle, settings)}


def settings_hash(record: dict) -> str:
    """Short hash of what changes a run's result: settings, reference, vehicle file (not the version)."""
    key = {k: record[k] for k in ("reference", "settings") if k in record}
    key["vehicle_sha256"] = record.get("vehicle", {}).get("sha256")
    text = json.dumps(key, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:HASH_DIGITS]


def subtitle(record: dict, width: int = 110) -> str:
    """Lines of at most ``width`` characters naming the options that differ from the defaults (for a plot).

    Long values (a plant-parameter dict, an initial state) are summarised; the
    CSV head and the JSON keep them whole.
    """
    nd = record.get("non_default", {})
    parts = [f"{k}={_short(v)}" for k, v in nd.items() if k != "controller"]
    text = "settings: " + (", ".join(parts) if parts else "defaults")
    # the title names the vehicle; here its file, with a hash that cannot be taken for the run's (issue 26)
    text += f"; vehicle file {pathlib.PurePath(record['vehicle']['path']).name}"
    if record["vehicle"].get("sha256"):
        text += f" (sha256 {record['vehicle']['sha256'][:12]}...)"
    return "\n".join(textwrap.wrap(text, width)) if width < len(text) else text


def _short(v):
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, (dict, list)) and len(v) > 4 and not all(isinstance(x, (int, float)) for x in v):
        return f"({len(v)} values)"
    if isinstance(v, list) and len(v) > 4:
        return "[" + ",".join(f"{x:.3g}" for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ",".join(f"{k}={_short(x)}" for k, x in v.items()) + "}"
    if isinstance(v, list):
        return "[" + ",".join(_short(x) for x in v) + "]"
    return str(v)


def csv_head(record: dict) -> str:
    """Comment lines for the head of a run's CSV: a readable summary and the whole record as one JSON line."""
    lines = [f"auvdepth {record['auvdepth_version']} run of {record['scenario']} "
             f"with {record['settings']['controller']} ({record['backend']})",
             f"vehicle: {record['vehicle']['path']} sha256 {record['vehicle']['sha256']}",
             subtitle(record, width=10_000),
             f"{CSV_RECORD_KEY}: " + json.dumps(record, separators=(",", ":"))]
    return "\n".join(CSV_PREFIX + line for line in lines)
