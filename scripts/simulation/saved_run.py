"""A saved run read back: the CSV that ``auvdepth sim`` writes, with its provenance record.

``auvdepth plot`` re-plots one saved run or overlays several from these files,
labelled from the settings each recorded (:mod:`.provenance`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import math
import pathlib
import warnings

import numpy as np

from ...control.closed_loop import FAIL_CODES, OUTPUT_NAMES
from ...control.environment_loop import ENV_OUTPUT_NAMES
from ...control.reference import Reference
from ...errors import InputError
from ...files import MAX_TABLE_BYTES, NotRegularFile, open_regular
from ...model.dynamics import STATE_NAMES
from .environment import OPTIONAL_SECTIONS, parse_environment
from .environment import SCHEMA as ENV_SCHEMA
from .provenance import CSV_PREFIX, CSV_RECORD_KEY, RecordError, check_record, printable
from .result import SimResult, csv_columns
from .settings import SimSettings

#: Largest magnitude in a saved run's rows: a run stops at its envelope long before (and matplotlib's
#: tick arithmetic overflows near 1e308).
VALUE_MAX = 1e100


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
        needed = [sec for sec in ENV_SCHEMA if sec not in OPTIONAL_SECTIONS]      # a record without waves: calm sea
        if not all(isinstance(env.get(sec), dict) for sec in needed) or not isinstance(env.get("name"), str):
            raise InputError(f"the recorded environment needs a name and the sections {', '.join(needed)}")
        sections = {sec: {k: _number(v) for k, v in env[sec].items()} for sec in ENV_SCHEMA if sec in env}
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
    """The provenance record at the head of a saved run's CSV, checked against the writer's schema.

    Raises
    ------
    InputError
        If the file is missing, not a regular file, too large, has no record or two, or a record
        that does not follow :func:`.provenance.check_record`.
    """
    with _open_run(path) as lines:
        return _record_in(lines, path)


@contextlib.contextmanager
def _open_run(path):
    """The lines of a saved run (a regular file of at most MAX_TABLE_BYTES); every failure one line."""
    path = pathlib.Path(path)
    try:
        with open_regular(path, MAX_TABLE_BYTES) as raw:
            yield io.TextIOWrapper(raw, encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path}: saved run not found") from None
    except NotRegularFile as err:
        raise InputError(f"{path}: the saved run is {err.strerror}; give the path of a CSV file") from None
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as err:
        raise InputError(f"{path}: cannot read the saved run ({printable(err, 200)})") from None
    except OSError as err:
        raise InputError(f"{path}: cannot read the saved run ({err.strerror or err})") from None
    except ValueError as err:
        if "larger than" in str(err):
            raise InputError(f"{path}: the saved run is too large (over {MAX_TABLE_BYTES >> 20} MiB)") from None
        raise InputError(f"{path}: cannot read the saved run ({printable(err, 200)})") from None


def _record_in(lines, path) -> dict:
    """The one record in the ``#`` lines at the head of ``lines``; the lines are left at the column line."""
    found = []
    for line in lines:
        if not line.startswith("#"):
            lines.column_line = line
            break
        body = line[len(CSV_PREFIX):].strip()
        if body.startswith(CSV_RECORD_KEY + ":"):
            found.append(body[len(CSV_RECORD_KEY) + 1:])
    if not found:
        raise InputError(f"{path}: no '# {CSV_RECORD_KEY}:' line at its head; only CSV files written by "
                         f"`auvdepth sim` (this version or later) can be re-plotted")
    if len(found) > 1:
        raise InputError(f"{path}: {len(found)} '# {CSV_RECORD_KEY}:' lines at its head; a saved run has one "
                         f"record (the file was edited or forged)")
    try:
        return check_record(json.loads(found[0]))
    except RecordError as err:
        raise InputError(f"{path}: {err}") from None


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
    with _open_run(path) as lines:
        lines.column_line = ""
        record = _record_in(lines, path)
        names, data = _rows(lines, lines.column_line.rstrip("\n"), path)
    n_x = len(STATE_NAMES)
    t, x, y = data[:, 0], data[:, 1:1 + n_x], data[:, 1 + n_x:]
    code = _check_rows(t, y[:, names.index("fail")], data, path)
    ref = Reference(record["reference"]["name"], tuple(tuple(float(v) for v in r) for r in record["reference"]["rows"]))
    try:
        settings = settings_from_record(record["settings"])
    except (TypeError, ValueError, KeyError, AttributeError) as err:   # a shape SimSettings' checks did not expect
        raise InputError(f"{path}: the recorded settings are invalid ({printable(err, 200)})") from None
    except InputError as err:
        raise InputError(f"{path}: the recorded settings are invalid: {err}") from None
    return SimResult(t, x, y, code, float(t[-1]) if code else math.nan, settings, ref, names), record


def _rows(lines, column_line, path):
    """The column names and the rows (streamed from ``lines``: numpy reads them in chunks)."""
    names = tuple(c.split(" [")[0] for c in column_line.split(",")[1 + len(STATE_NAMES):]) if column_line else ()
    try:
        ok = (bool(column_line) and tuple(column_line.split(",")) == csv_columns(names)
              and names in (OUTPUT_NAMES, ENV_OUTPUT_NAMES))        # every column a plot reads
    except KeyError:                                # a diagnostic this version does not know
        ok = False
    if not ok:
        raise InputError(f"{path}: the column line is not that of `auvdepth sim` (written by another version?)")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")          # "input contained no data": refused below
            data = np.loadtxt(lines, delimiter=",", ndmin=2, comments="#")
    except ValueError as err:
        raise InputError(f"{path}: cannot parse the time series ({printable(err, 200)})") from None
    if data.shape[0] == 0:
        raise InputError(f"{path}: the saved run has no samples")
    if data.shape[1] != 1 + len(STATE_NAMES) + len(names):
        raise InputError(f"{path}: the rows have {data.shape[1]} values, the column line {1 + len(STATE_NAMES) + len(names)}")
    return names, data


def _check_rows(t, fail, data, path) -> int:
    """The run's failure code; refuse times that are not finite and increasing, unknown failure codes and
    values no run writes (|v| > VALUE_MAX: plotting them overflows)."""
    if not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)):
        raise InputError(f"{path}: the time column is not finite and increasing")
    codes = set(np.unique(fail[np.isfinite(fail)]).tolist())
    if not np.all(np.isfinite(fail)) or not codes <= set(FAIL_CODES) or np.any(fail[:-1] != 0):
        raise InputError(f"{path}: the 'fail' column holds values that are not failure codes "
                         f"({', '.join(map(str, sorted(FAIL_CODES)))}) or a failure before the last row")
    big = np.abs(data[np.isfinite(data)])
    if big.size and big.max() > VALUE_MAX:
        raise InputError(f"{path}: the time series holds values beyond +-{VALUE_MAX:g}, which no run of "
                         f"auvdepth writes (the envelope stops it first)")
    return int(fail[-1])


def label(record: dict, others: list[dict] = ()) -> str:
    """Legend label of a saved run: its controller plus the settings that differ from the other runs', or the
    record's own ``label`` alone (``auvdepth bound``'s replay: its settings are the replay's, not a choice)."""
    s = record["settings"]
    if record.get("label"):
        parts = [record["label"]]
    else:
        parts = [s["controller"]]
        sims = [o for o in others if not o.get("label")]        # a bound's replay settings are no difference
        differing = [k for k in s if k != "controller" and any(o["settings"].get(k) != s[k] for o in sims)]
        # in an overlay only what differs between the runs (issue 26); a run alone shows what it changed
        for k in differing if others else [k for k in record.get("non_default", {}) if k != "controller"]:
            v = s[k]
            parts.append(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}")
    if any(o["reference"] != record["reference"] for o in others):
        parts.append(f"ref {record['reference']['name']}")
    return ", ".join(parts)
