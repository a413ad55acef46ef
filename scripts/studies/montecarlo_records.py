"""Per-run records of a Monte Carlo study: one CSV row per run, and one run rebuilt from its row.

The table holds each run's index, every sampled parameter
(:data:`~.montecarlo.SAMPLED_PARAMS`, the buoyancy offset and the sampled
initial state), its metrics, and its failure reason and time.  Its head holds
the study's provenance (base settings, reference, vehicle file and hash), so
``auvdepth sim --from-montecarlo FILE --run K`` reruns run K alone, exactly:
values are written with 17 significant digits (they round-trip).
"""

from __future__ import annotations

import csv
import io
import json
import math
import pathlib

from ...control.closed_loop import FAIL_CODES
from ...control.reference import Reference
from ...errors import InputError
from ...files import atomic_write_text
from ...model.dynamics import STATE_NAMES
from ...model.schema import PARAM_NAMES
from ..simulation.provenance import CSV_PREFIX, CSV_RECORD_KEY
from ..simulation.saved_run import settings_from_record
from .montecarlo import SAMPLED_PARAMS, SAMPLED_X0

#: Metric columns of the table (keys of :func:`run_montecarlo`'s result).
METRIC_COLUMNS = ("rms_error", "max_abs_error", "max_abs_pitch_deg", "max_abs_roll_deg")
#: Every column, in order.
COLUMNS = (("run",) + SAMPLED_PARAMS + ("buoyancy_offset",) + tuple(f"x0_{n}" for n in SAMPLED_X0)
           + METRIC_COLUMNS + ("failure", "fail_time_s"))


def _num(v: float) -> str:
    return "" if not math.isfinite(v) else repr(float(v))


def write_runs_csv(path, res: dict, record: dict) -> pathlib.Path:
    """Write the per-run table of a Monte Carlo result (atomically).

    Parameters
    ----------
    path : str or pathlib.Path
    res : dict
        From :func:`~.montecarlo.run_montecarlo` (the runs done, even if interrupted).
    record : dict
        The study's provenance (``settings``, ``reference``, ``vehicle``, ``spec``, ...), written at the head.

    Returns
    -------
    pathlib.Path
    """
    buf = io.StringIO()
    buf.write(CSV_PREFIX + f"auvdepth Monte Carlo runs: {record['status']}; rerun one with "
              f"`auvdepth sim --from-montecarlo {pathlib.Path(path).name} --run K`\n")
    buf.write(CSV_PREFIX + f"{CSV_RECORD_KEY}: " + json.dumps(record, separators=(",", ":")) + "\n")
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    col = {n: PARAM_NAMES.index(n) for n in SAMPLED_PARAMS}
    for i in range(len(res["fail_code"])):
        code = int(res["fail_code"][i])
        w.writerow([i] + [_num(res["P"][i, col[n]]) for n in SAMPLED_PARAMS] + [_num(res["dist"][i, 1])]
                   + [_num(res["X0"][i, STATE_NAMES.index(n)]) for n in SAMPLED_X0]
                   + [_num(res[k][i]) for k in METRIC_COLUMNS]
                   + [FAIL_CODES[code] if code else "", _num(res["fail_time"][i])])
    atomic_write_text(path, buf.getvalue())
    return pathlib.Path(path)


def read_run(path, k: int) -> tuple[dict, dict]:
    """Run ``k`` of a per-run table: the study's record and the run's row.

    Raises
    ------
    InputError
        If the file is not such a table or has no run ``k``.
    """
    path = pathlib.Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise InputError(f"--from-montecarlo {path}: file not found") from None
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"--from-montecarlo {path}: cannot read it ({err})") from None
    head = [ln for ln in text.splitlines() if ln.startswith(CSV_PREFIX + CSV_RECORD_KEY + ":")]
    if not head:
        raise InputError(f"--from-montecarlo {path}: not a Monte Carlo run table (written by `auvdepth montecarlo` "
                         f"as montecarlo_..._runs.csv)")
    record = json.loads(head[0].split(":", 1)[1])
    rows = list(csv.DictReader(ln for ln in text.splitlines() if not ln.startswith("#")))
    if not 0 <= k < len(rows):
        raise InputError(f"--run {k}: the table has runs 0 to {len(rows) - 1}")
    return record, rows[k]


def run_settings(record: dict, row: dict):
    """The :class:`SimSettings` and :class:`Reference` that rerun one row alone.

    The plant takes the row's sampled parameters (the others are the vehicle
    file's, which must be the file the study used), its buoyancy offset and
    its initial state; the controller keeps the nominal model, as in the study.
    """
    x0 = [0.0] * len(STATE_NAMES)
    for n in SAMPLED_X0:
        x0[STATE_NAMES.index(n)] = float(row[f"x0_{n}"])
    fields = dict(record["settings"], plant_params={n: float(row[n]) for n in SAMPLED_PARAMS},
                  buoyancy_offset=float(row["buoyancy_offset"]), x0=x0)
    ref = Reference(record["reference"]["name"], tuple(tuple(r) for r in record["reference"]["rows"]))
    return settings_from_record(fields), ref
