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

import json
import pathlib

from ....control.reference import Reference
from ....errors import InputError
from ....files import atomic_write_text
from ....model.schema import PARAM_NAMES
from ...simulation.provenance import CSV_PREFIX, CSV_RECORD_KEY
from ...simulation.saved_run import settings_from_record
from .chunks import format_rows, parse_rows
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


def read_run(path, k: int) -> tuple[dict, dict]:
    """Run ``k`` of a per-run table: the study's record and the run's row (column -> value).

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
    lines = text.splitlines()
    head = [ln for ln in lines if ln.startswith(CSV_PREFIX + CSV_RECORD_KEY + ":")]
    if not head:
        raise InputError(f"--from-montecarlo {path}: not a Monte Carlo run table written by `auvdepth montecarlo` "
                         f"(montecarlo_..._runs.csv, this version or later)")
    record = json.loads(head[0].split(":", 1)[1])
    columns, rows = parse_rows("\n".join(ln for ln in lines if not ln.startswith("#")))
    found = [r for r in rows if r[columns.index("run")] == k]
    if not found:
        runs = [r[columns.index("run")] for r in rows]
        raise InputError(f"--run {k}: the table has runs {min(runs)} to {max(runs)}" if runs
                         else f"--run {k}: the table has no runs")
    return record, dict(zip(columns, found[0]))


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
    drawn = {f"p_{n}": P[0, PARAM_NAMES.index(n)] for n in PERTURBED}
    if any(drawn[c] != row[c] for c in drawn) or dist[0, 1] != row["buoyancy_residual_n"]:
        raise InputError(f"--run {k}: the plant drawn again from seed {spec.seed} differs from the table's row; "
                         f"the table was edited, or written by another version of auvdepth")
    base = record["settings"]
    plant = {n: float(P[0, PARAM_NAMES.index(n)]) for n in PERTURBED + ("x_p",)}
    fields = dict(base, plant_params=plant, x0=[float(v) for v in X0[0]],
                  buoyancy_offset=float(base["buoyancy_offset"] + dist[0, 1]))
    ref = Reference(record["reference"]["name"], tuple(tuple(r) for r in record["reference"]["rows"]))
    return settings_from_record(fields), ref
