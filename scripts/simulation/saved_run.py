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

from ...control.closed_loop import FAIL_INDEX
from ...control.reference import Reference
from ...errors import InputError
from ...model.dynamics import STATE_NAMES
from .provenance import CSV_PREFIX, CSV_RECORD_KEY
from .result import CSV_COLUMNS, SimResult
from .settings import SimSettings


def settings_from_record(fields: dict) -> SimSettings:
    """:class:`SimSettings` from its recorded fields (lists back to tuples; unknown fields refused)."""
    known = {f.name for f in dataclasses.fields(SimSettings)}
    unknown = set(fields) - known
    if unknown:
        raise InputError(f"the recorded settings have field(s) {sorted(unknown)} this version of auvdepth does not "
                         f"know; re-plot or rerun it with the version that wrote it")
    return SimSettings(**{k: tuple(v) if isinstance(v, list) else v for k, v in fields.items()})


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
    if not lines or tuple(lines[0].split(",")) != CSV_COLUMNS:
        raise InputError(f"{path}: the column line is not that of `auvdepth sim` (written by another version?)")
    try:
        data = np.loadtxt(io.StringIO("\n".join(lines[1:])), delimiter=",", ndmin=2)
    except ValueError as err:
        raise InputError(f"{path}: cannot parse the time series ({err})") from None
    n_x = len(STATE_NAMES)
    if data.shape[0] == 0:
        raise InputError(f"{path}: the saved run has no samples")
    t, x, y = data[:, 0], data[:, 1:1 + n_x], data[:, 1 + n_x:]
    code = int(y[-1, FAIL_INDEX])
    ref = Reference(record["reference"]["name"], tuple(tuple(r) for r in record["reference"]["rows"]))
    settings = settings_from_record(record["settings"])
    return SimResult(t, x, y, code, float(t[-1]) if code else math.nan, settings, ref), record


def label(record: dict, others: list[dict] = ()) -> str:
    """Legend label of a saved run: its controller plus the settings that differ from the other runs'."""
    s = record["settings"]
    parts = [s["controller"]]
    differing = [k for k in s if k != "controller" and any(o["settings"].get(k) != s[k] for o in others)]
    for k in differing or [k for k in record.get("non_default", {}) if k != "controller"]:
        v = s[k]
        parts.append(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}")
    if any(o["reference"] != record["reference"] for o in others):
        parts.append(f"ref {record['reference']['name']}")
    return ", ".join(parts)
