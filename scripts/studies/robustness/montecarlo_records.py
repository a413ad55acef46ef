"""Per-run records of a Monte Carlo study: the table with its provenance, and one run rebuilt from it.

The table (:attr:`~.chunks.StudyJob.columns`: each run's index, its drawn
initial state and buoyancy residual, every perturbed plant parameter, its
metrics, its failure code, reason and time) is written with the study's
provenance at its head (base settings, reference, spread and seed, vehicle
file and hash).  ``auvdepth sim --from-montecarlo FILE --run K`` then draws
run K again from the seed (each run has its own generator,
:func:`~.plants.run_rng`), checks the draw against the table's row, and runs
it alone.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import json
import pathlib

from ....control.reference import Reference
from ....errors import InputError
from ....files import MAX_TABLE_BYTES, atomic_write_text, read_input
from ....model.parameters import parse_vehicle
from ....model.schema import PARAM_NAMES
from ...simulation.provenance import CSV_PREFIX, CSV_RECORD_KEY, RecordError, check_record, printable
from ...simulation.saved_run import settings_from_record
from .chunks import PLANT_COLUMNS, format_rows, parse_rows, plant_columns
from .plants import PERTURBED, MonteCarloSpec, draw_samples


def write_runs_csv(path, res: dict, record: dict) -> pathlib.Path:
    """Write the per-run table of a Monte Carlo result (atomically), the study's record at its head.

    Parameters
    ----------
    path : str or pathlib.Path
    res : dict
        From :func:`~.montecarlo.run_montecarlo` (the runs done, even if interrupted).
    record : dict
        The study's provenance (``settings``, ``reference``, ``vehicle``, ``spec``, ``status``).

    Returns
    -------
    pathlib.Path
    """
    head = (CSV_PREFIX + f"auvdepth Monte Carlo runs: {record['status']}; rerun one with "
            f"`auvdepth sim --from-montecarlo {pathlib.Path(path).name} --run K`\n"
            + CSV_PREFIX + f"{CSV_RECORD_KEY}: " + json.dumps(record, separators=(",", ":")) + "\n")
    atomic_write_text(path, head + format_rows(res["columns"], res["rows"]))
    return pathlib.Path(path)


def read_table(path, option: str = "--from-montecarlo") -> tuple[dict, list, list]:
    """A per-run table written by :func:`write_runs_csv`: the study's record (checked), its columns and rows.

    Parameters
    ----------
    path : str or pathlib.Path
    option : str
        The option or argument that named the file, for the messages.

    Raises
    ------
    InputError
        If the file is not such a table, or was edited (one line saying why).
    """
    path = pathlib.Path(path)
    where = f"{option} {path}"
    text = read_input(path, "Monte Carlo run table", InputError, MAX_TABLE_BYTES, hint=f" ({option})")
    lines = text.splitlines()
    head = [ln for ln in lines if ln.startswith(CSV_PREFIX + CSV_RECORD_KEY + ":")]
    if len(head) != 1:
        raise InputError(f"{where}: not a Monte Carlo run table written by `auvdepth montecarlo` "
                         f"(montecarlo_..._runs.csv, this version or later): "
                         f"{len(head)} '# {CSV_RECORD_KEY}:' lines, not one")
    try:
        record = check_study_record(json.loads(head[0].split(":", 1)[1]))
        columns, rows = parse_rows("\n".join(ln for ln in lines if not ln.startswith("#")))
    except (ValueError, RecursionError, StopIteration, csv.Error) as err:
        raise InputError(f"{where}: {printable(err, 200) or 'no column line'}") from None
    missing = [c for c in ("run", "controller", *PLANT_COLUMNS) if c not in columns]
    if missing or any(len(r) != len(columns) for r in rows):
        raise InputError(f"{where}: " + (f"no column {missing[0]!r}" if missing else "a row of the wrong width")
                         + "; the table was edited, or written by another version of auvdepth")
    return record, columns, rows


def read_run(path, k: int) -> tuple[dict, dict]:
    """Run ``k`` of a per-run table: the study's record (checked) and the run's row (column -> value).

    Raises
    ------
    InputError
        If the file is not such a table (one line saying why, :func:`read_table`) or has no run ``k``.
    """
    record, columns, rows = read_table(path)
    runs = [r[columns.index("run")] for r in rows]
    if not all(isinstance(r, int) and not isinstance(r, bool) for r in runs):
        raise InputError(f"--from-montecarlo {pathlib.Path(path)}: the 'run' column must hold run numbers")
    found = [r for r in rows if r[columns.index("run")] == k]
    if not found:
        raise InputError(f"--run {k}: the table has runs {min(runs)} to {max(runs)}" if runs
                         else f"--run {k}: the table has no runs")
    if len(found[0]) != len(columns):
        raise InputError(f"--run {k}: its row has {len(found[0])} values for the table's {len(columns)} columns; "
                         f"the table was edited or cut, re-run the study")
    return record, dict(zip(columns, found[0], strict=True))


def check_study_record(record) -> dict:
    """A Monte Carlo table's record: a run's record (:func:`~..simulation.provenance.check_record`) plus the
    study's ``spec`` (exactly the fields of :class:`~.plants.MonteCarloSpec`, validated) and ``status``."""
    record = check_record(record)
    spec = record.get("spec")
    fields = {f.name for f in dataclasses.fields(MonteCarloSpec)}
    if not isinstance(spec, dict) or set(spec) != fields:
        raise RecordError(f"the record's spec must hold exactly the Monte Carlo fields ({', '.join(sorted(fields))})")
    if not isinstance(record.get("status"), str):
        raise RecordError("the record has no status")
    try:
        MonteCarloSpec(**spec).validate()
    except (TypeError, ValueError, OverflowError) as err:
        raise RecordError(f"the record's spec is invalid ({printable(err, 200)})") from None
    except InputError as err:
        raise RecordError(f"the record's spec is invalid: {err}") from None
    return record


def study_vehicle(record: dict, given=None):
    """The study's vehicle, verified before use: its file's bytes (read once, through the regular-file
    opener) must have the SHA-256 the table records; only then are they parsed.

    Parameters
    ----------
    record : dict
        The table's checked record.
    given : str, optional
        ``--vehicle``: the file to use instead of the recorded path (it must have the same hash).
    """
    expected = record["vehicle"]["sha256"]
    path = given or record["vehicle"]["path"]
    if expected is None:
        raise InputError("--from-montecarlo: the table records no SHA-256 for its vehicle, so the file cannot be "
                         "verified; rerun the study from a vehicle file")
    text = read_input(path, "vehicle file", InputError)
    if hashlib.sha256(text.encode("utf-8")).hexdigest() != expected:
        raise InputError(f"--from-montecarlo: the vehicle file {printable(path, 300)} is not the study's (sha256 "
                         f"{expected[:12]}... recorded); give the study's file with --vehicle")
    return parse_vehicle(text, path)


def run_settings(record: dict, row: dict, vehicle):
    """The :class:`SimSettings` and :class:`Reference` that rerun one row alone.

    The plant is drawn again from the study's seed for run ``row["run"]``
    (the vehicle must be the study's file), and checked against the row: the
    table and its seed must agree.  The controller keeps the nominal model,
    as in the study.

    Raises
    ------
    InputError
        If the draw does not reproduce the row's plant parameters.
    """
    k = int(row["run"])
    if record["settings"].get("environment"):
        raise InputError(f"--run {k}: this study ran in an environment, where each run also draws its sensors; "
                         f"rerunning one such run alone is not supported (rerun the study, or a study without "
                         f"--environment)")
    spec = MonteCarloSpec(**record["spec"])
    P, dist, X0 = draw_samples(vehicle, spec, runs=[k])
    drawn = dict(zip(PLANT_COLUMNS, plant_columns(X0[0], dist[0], P[0]), strict=True))
    differ = [c for c in PLANT_COLUMNS if drawn[c] != row[c]]
    if differ:
        raise InputError(f"--run {k}: the plant drawn again from seed {spec.seed} differs from the table's row in "
                         f"{', '.join(differ[:4])}{', ...' if len(differ) > 4 else ''}; the table was edited, or "
                         f"written by another version of auvdepth")
    if row["controller"] != record["settings"].get("controller"):
        raise InputError(f"--run {k}: the row's controller {printable(row['controller'], 40)!r} is not the study's "
                         f"{record['settings'].get('controller')!r}; the table was edited")
    base = record["settings"]
    plant = {n: float(P[0, PARAM_NAMES.index(n)]) for n in (*PERTURBED, "x_p")}
    fields = dict(base, plant_params=plant, x0=[float(v) for v in X0[0]],
                  buoyancy_offset=float(base["buoyancy_offset"] + dist[0, 1]))
    ref = Reference(record["reference"]["name"], tuple(tuple(r) for r in record["reference"]["rows"]))
    return settings_from_record(fields), ref
