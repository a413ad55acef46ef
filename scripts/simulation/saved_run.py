"""A saved run read back: the CSV that ``auvdepth sim`` writes, with its provenance record.

``auvdepth plot`` re-plots one saved run or overlays several from these files,
labelled from the settings each recorded (:mod:`.provenance`).
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import pathlib

import numpy as np

from ...control.reference import Reference
from ...errors import InputError
from ...model.dynamics import STATE_NAMES
from .environment import SCHEMA as ENV_SCHEMA
from .environment import parse_environment
from .provenance import CSV_PREFIX, CSV_RECORD_KEY
from .result import SimResult, csv_columns
from .settings import SimSettings


def settings_from_record(fields: dict) -> SimSettings:
    """:class:`SimSettings` from its recorded fields (lists back to tuples, the environment rebuilt and
    validated; unknown fields refused)."""
    known = {f.name for f in dataclasses.fields(SimSettings)}
    unknown = set(fields) - known
    if unknown:
        raise InputError(f"the recorded settings have field(s) {sorted(unknown)} this version of auvdepth does not "
                         f"know; re-plot or rerun it with the version that wrote it")
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in fields.items()}
    env = values.get("environment")
    if isinstance(env, dict):
        sections = {sec: {k: _number(v) for k, v in env[sec].items()} for sec in ENV_SCHEMA}
        values["environment"] = parse_environment(sections, env.get("source") or env["name"], env["name"])
    return SimSettings(**values)


def _number(v):
    """A recorded value: the strings "inf", "-inf", "nan" of :func:`.provenance.jsonable` back to floats."""
    if isinstance(v, str) and v in ("inf", "-inf", "nan"):
        return float(v)
    if isinstance(v, list):
        return [_number(x) for x in v]
    return v


def read_record(path) -> dict:
    """The provenance record at the head of a saved run's CSV.

    Raises
    ------
    InputError
        If the file is missing or has no record (not written by ``auvdepth sim``).
    """
    path = pathlib.Path(path)
    try:
        with open(path) as handle:
            for line in handle:
                if not line.startswith("#"):
                    break
                body = line[len(CSV_PREFIX):].strip()
                if body.startswith(CSV_RECORD_KEY + ":"):
                    return json.loads(body[len(CSV_RECORD_KEY) + 1:])
    except FileNotFoundError:
        raise InputError(f"{path}: saved run not found") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise InputError(f"{path}: cannot read the saved run ({err})") from None
    raise InputError(f"{path}: no '# {CSV_RECORD_KEY}:' line at its head; only CSV files written by "
                     f"`auvdepth sim` (this version or later) can be re-plotted")


def read_run(path) -> tuple[SimResult, dict]:
    """A saved run: its :class:`SimResult` (settings and reference as recorded) and its record.

    Parameters
    ----------
    path : str or pathlib.Path
        A CSV written by ``auvdepth sim``.

    Returns
    -------
    tuple
        ``(SimResult, record)``; the failure code and time come from the last row's ``fail`` column.
    """
    path = pathlib.Path(path)
    record = read_record(path)
    text = path.read_text()
    lines = [ln for ln in text.splitlines() if not ln.startswith("#")]
    names = tuple(c.split(" [")[0] for c in lines[0].split(",")[1 + len(STATE_NAMES):]) if lines else ()
    try:
        ok = bool(lines) and tuple(lines[0].split(",")) == csv_columns(names)
    except KeyError:                                # a diagnostic this version does not know
        ok = False
    if not ok:
        raise InputError(f"{path}: the column line is not that of `auvdepth sim` (written by another version?)")
    try:
        data = np.loadtxt(io.StringIO("\n".join(lines[1:])), delimiter=",", ndmin=2)
    except ValueError as err:
        raise InputError(f"{path}: cannot parse the time series ({err})") from None
    n_x = len(STATE_NAMES)
    if data.shape[0] == 0:
        raise InputError(f"{path}: the saved run has no samples")
    t, x, y = data[:, 0], data[:, 1:1 + n_x], data[:, 1 + n_x:]
    code = int(y[-1, names.index("fail")])
    ref = Reference(record["reference"]["name"], tuple(tuple(r) for r in record["reference"]["rows"]))
    settings = settings_from_record(record["settings"])
    return SimResult(t, x, y, code, float(t[-1]) if code else math.nan, settings, ref, names), record


def label(record: dict, others: list[dict] = ()) -> str:
    """Legend label of a saved run: its controller (or the record's own ``label``, e.g. ``auvdepth bound``'s) plus
    the settings that differ from the other runs'."""
    s = record["settings"]
    parts = [record.get("label") or s["controller"]]
    differing = [k for k in s if k != "controller" and any(o["settings"].get(k) != s[k] for o in others)]
    # in an overlay only what differs between the runs (issue 26); a run alone shows what it changed
    for k in differing if others else [k for k in record.get("non_default", {}) if k != "controller"]:
        v = s[k]
        parts.append(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}")
    if any(o["reference"] != record["reference"] for o in others):
        parts.append(f"ref {record['reference']['name']}")
    return ", ".join(parts)
