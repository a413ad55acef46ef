"""Chunks of a study: run indices plus the seed, executed through the local batch, results per run.

A study (a Monte Carlo, or a sweep) is a :class:`StudyJob`: cells of base
settings, ``plants`` perturbed plants per cell, sampled axes, and the
compiled libraries it needs as text (:class:`~auvdepth.codegen.shipping.ShippedStep`).
Run ``r = cell * plants + j`` is plant j in that cell. A :class:`Chunk` is a
range of plants of one cell; :func:`run_chunk` draws its plants from
per-run generators (:func:`~auvdepth.scripts.studies.robustness.montecarlo.run_rng`),
runs them through :func:`~auvdepth.scripts.simulation.batch.run_batch` and
returns one row per run. Nothing in a run's inputs depends on which chunk
holds it or where the chunk runs, and the batch computes each run alone, so
the per-run results are the same bit for bit on one process or many.

Where chunks execute is the business of :mod:`.cluster`; this module knows
nothing about it.
"""

from __future__ import annotations

import csv
import dataclasses
import io

import numpy as np

from ....codegen.shipping import ShippedStep, install_step, ship_step
from ....control.closed_loop import FAIL_CODES
from ....control.reference import Reference
from ....model.parameters import Vehicle
from ....model.schema import PARAM_NAMES
from ...phases import phase
from ...simulation.batch import run_batch
from ...simulation.metrics import CHATTER_NAMES, chatter_from_stats
from .plants import PERTURBED, MonteCarloSpec, draw_samples, draw_sensor_samples, run_rng
from .sweep_spec import METRICS, with_axes

#: Columns every run has after the axis and sampled values.
PLANT_COLUMNS = ("z0_m", "theta0_deg", "u0_ms", "buoyancy_residual_n", *(f"p_{k}" for k in PERTURBED))
RESULT_COLUMNS = (*METRICS, "fail_code", "fail_reason", "fail_time_s")


@dataclasses.dataclass(frozen=True)
class StudyJob:
    """Everything a worker needs to run any chunk of a study (picklable; no files).

    Attributes
    ----------
    vehicle : Vehicle
        Nominal vehicle (the controllers' model, and the plants' before perturbation).
    ref : Reference
    cells : tuple of dict
        Axis values of each cell (columns of the table; the controller at least).
    settings : tuple of SimSettings
        Base settings of each cell's runs (the sampled axes are applied on top).
    plants : MonteCarloSpec
        Spreads of the plants; ``plants.n`` plants per cell, ``plants.seed`` the study's seed.
    sample : dict
        Sampled axes: name -> (low, high), drawn uniformly per plant (stream 1 of :func:`run_rng`).
    transient_s : float
        Depth-error metrics from this time on.
    decimate : int
        Decimation of the stored series (max |pitch| and |roll| come from it).
    shipped : tuple of ShippedStep
        The libraries of the cells' controllers.
    keep_error : bool
        Return each run's decimated depth error too (the Monte Carlo envelope plot).
    n_threads : int or None
        Batch threads per chunk (None: the worker's cores).
    batch_options : dict
        Further keyword arguments of :func:`run_batch` (e.g. ``simd``).
    plant_draws : tuple or None
        ``(P, dist, X0)`` of every plant, drawn once by the study (:func:`.plants.draw_samples` over all
        ``plants.n``; each run from its own generator, so a chunk's slice equals its own draw); None: each
        chunk draws its plants.
    """

    vehicle: Vehicle
    ref: Reference
    cells: tuple
    settings: tuple
    plants: MonteCarloSpec
    sample: dict
    transient_s: float
    decimate: int
    shipped: tuple
    keep_error: bool = False
    n_threads: int | None = None
    batch_options: dict = dataclasses.field(default_factory=dict)
    plant_draws: tuple | None = None

    @property
    def n_runs(self) -> int:
        """Runs of the study."""
        return len(self.cells) * self.plants.n

    @property
    def axis_names(self) -> tuple:
        """Names of the cell columns of the table (in the first cell's order)."""
        return tuple(self.cells[0])

    @property
    def columns(self) -> tuple:
        """Columns of the tidy per-run table."""
        return ("run", "cell", "plant", *self.axis_names, *self.sample, *PLANT_COLUMNS, *RESULT_COLUMNS)


@dataclasses.dataclass(frozen=True)
class Chunk:
    """Plants ``lo`` to ``hi - 1`` of cell ``cell``: runs ``cell * plants + lo`` ... ``cell * plants + hi - 1``.

    Attributes
    ----------
    index : int
        Position of the chunk in the study (its file name on disk).
    cell, lo, hi : int
    """

    index: int
    cell: int
    lo: int
    hi: int

    @property
    def size(self) -> int:
        """Runs in the chunk."""
        return self.hi - self.lo


def make_chunks(n_cells: int, plants: int, size: int) -> list[Chunk]:
    """Chunks of at most ``size`` runs, never spanning two cells (one controller per batch)."""
    out = []
    for cell in range(n_cells):
        for lo in range(0, plants, size):
            out.append(Chunk(len(out), cell, lo, min(plants, lo + size)))
    return out


def ship(vehicle: Vehicle, controllers) -> tuple[ShippedStep, ...]:
    """The libraries of ``controllers`` as text, to send with the job (built here, so local workers only load them)."""
    out = tuple(ship_step(vehicle, c) for c in dict.fromkeys(controllers))
    for s in out:
        install_step(s)
    return out


def run_chunk(job: StudyJob, chunk: Chunk) -> dict:
    """Run one chunk through the local batch.

    Parameters
    ----------
    job : StudyJob
    chunk : Chunk

    Returns
    -------
    dict
        ``chunk`` (its index), ``rows`` (list of per-run tuples in :attr:`StudyJob.columns`
        order), ``steps`` (steps computed), and ``e`` ((n, n_samples) depth errors) and ``t``
        when ``job.keep_error``.
    """
    values, base = job.cells[chunk.cell], job.settings[chunk.cell]
    for s in job.shipped:                       # build if missing (no shared filesystem), else load
        if s.controller == base.controller:
            install_step(s)
    plants = np.arange(chunk.lo, chunk.hi)
    with phase("drawing"):
        if job.plant_draws is not None:         # drawn once for the whole study
            P, dist, X0 = (a[chunk.lo:chunk.hi] for a in job.plant_draws)
        else:
            P, dist, X0 = draw_samples(job.vehicle, job.plants, runs=plants)
        drawn = _sampled(job, plants)
        settings = [with_axes(base, row) for row in drawn] if job.sample else [base] * len(plants)
        d = np.array([[s.pitch_torque, s.buoyancy_offset + r] for s, r in zip(settings, dist[:, 1], strict=True)])
        sensors = None
        if base.environment is not None:        # run r: the noise streams (seed, r) and its own sensors
            runs = chunk.cell * job.plants.n + plants
            settings = [dataclasses.replace(s, seed=job.plants.seed, run_index=int(r))
                        for s, r in zip(settings, runs, strict=True)]
            sensors = draw_sensor_samples(base.environment, job.plants, plants)
    b = run_batch(job.vehicle, job.ref, settings, x0=X0, p=P, dist=d, decimate=job.decimate,
                  stats_from=job.transient_s, n_threads=job.n_threads, sensors=sensors, **job.batch_options)
    with phase("per-run results"):
        return _chunk_rows(job, chunk, b, values, plants, (P, dist, X0, drawn))


def _chunk_rows(job: StudyJob, chunk: Chunk, b, values: dict, plants, draws) -> dict:
    """A chunk's result from its batch ``b``: one row per run (:func:`run_chunk`)."""
    P, dist, X0, drawn = draws
    base = job.settings[chunk.cell]
    ok = b.fail_code == 0
    nan = np.where(ok, 1.0, np.nan)
    metrics = [b.stat("e", "rms") * nan, b.stat("e", "absmax") * nan,
               np.degrees(np.nanmax(np.abs(b.col("theta")), axis=1)) * nan,
               np.degrees(np.nanmax(np.abs(b.col("phi")), axis=1)) * nan]
    chatter = chatter_from_stats(b, base.dt, job.transient_s)
    metrics += [chatter[k] * nan for k in CHATTER_NAMES]
    rows = []
    for i, j in enumerate(plants):
        run = chunk.cell * job.plants.n + int(j)
        code = int(b.fail_code[i])
        plant = plant_columns(X0[i], dist[i], P[i])
        rows.append((run, chunk.cell, int(j), *values.values(), *(drawn[i].values() if job.sample else ()),
                     *plant, *(float(m[i]) for m in metrics), code, FAIL_CODES[code] if code else "",
                     float(b.fail_time[i])))
    out = {"chunk": chunk.index, "rows": rows, "steps": b.total_steps}
    if job.keep_error:
        out["e"], out["t"] = b.col("e").copy(), b.t
    return out


def plant_columns(x0, dist, p) -> list:
    """The drawn values of one run, as the table's :data:`PLANT_COLUMNS` hold them: the one definition the
    writer (:func:`run_chunk`) and the rerun's check against the row (``sim --from-montecarlo``) share."""
    return [float(v) for v in (x0[2], np.degrees(x0[4]), x0[6], dist[1], *(p[PARAM_NAMES.index(k)] for k in PERTURBED))]


def _sampled(job: StudyJob, plants) -> list[dict]:
    """The sampled axes' values of each plant (stream 1 of the plant's generator)."""
    out = []
    for j in plants:
        u = run_rng(job.plants.seed, int(j), stream=1).uniform(0.0, 1.0, len(job.sample))
        out.append({k: lo + (hi - lo) * float(x) for (k, (lo, hi)), x in zip(job.sample.items(), u, strict=True)})
    return out


def format_rows(columns, rows) -> str:
    """CSV text of per-run rows (floats as ``repr``, so reading them back gives the same bits)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([repr(v) if isinstance(v, float) else v for v in r])
    return buf.getvalue()


def parse_rows(text: str) -> tuple[list, list]:
    """Inverse of :func:`format_rows`: ``(columns, rows)`` with numbers as int or float."""
    reader = csv.reader(io.StringIO(text))
    columns = next(reader)
    rows = [tuple(_value(v) for v in r) for r in reader]
    return columns, rows


def _value(v: str):
    for kind in (int, float):
        try:
            return kind(v)
        except ValueError:
            pass
    return v
