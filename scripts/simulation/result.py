"""The time series of one closed-loop run, its CSV and its failure line."""

from __future__ import annotations

import dataclasses

import numpy as np

from ...control.closed_loop import FAIL_CODES, OUTPUT_NAMES, OUTPUT_UNITS
from ...control.environment_loop import ENV_OUTPUT_UNITS
from ...control.reference import Reference
from ...files import atomic_savetxt
from ...model.dynamics import STATE_NAMES, STATE_UNITS
from .settings import SimSettings


def csv_columns(output_names=OUTPUT_NAMES) -> tuple:
    """Column names of a run's CSV (name and unit), in order: t, the states, the diagnostics."""
    return ("t [s]", *(f"{n} [{u}]" for n, u in zip(STATE_NAMES, STATE_UNITS, strict=True)),
            *(f"{n} [{OUTPUT_UNITS.get(n) or ENV_OUTPUT_UNITS[n]}]" for n in output_names))


#: Bytes of numbers a sim CSV holds at most by default (issue 26: a 300 s run's file <= 2 MB, the head aside):
#: a longer run's file keeps every k-th row, the smallest k that fits; ``--full-output`` keeps them all.
DEFAULT_CSV_BYTES = 1_800_000
#: Widest number ``%.10g`` writes, with its comma: "-1.234567891e-05,".
CSV_VALUE_BYTES = 17


def output_every(n_rows: int, n_columns: int, full_output: bool = False, max_bytes: int = DEFAULT_CSV_BYTES) -> int:
    """The row stride of a CSV of ``n_rows`` x ``n_columns``: 1 if it fits in ``max_bytes`` (or full output)."""
    max_rows = max(1, max_bytes // (CSV_VALUE_BYTES * n_columns))
    return 1 if full_output or n_rows <= max_rows else -(-n_rows // max_rows)


def output_rows(n_rows: int, every: int) -> np.ndarray:
    """Indices of the rows written with stride ``every``: 0, every, 2 every, ... and always the last."""
    rows = np.arange(0, n_rows, every)
    return rows if not n_rows or rows[-1] == n_rows - 1 else np.append(rows, n_rows - 1)


@dataclasses.dataclass
class SimResult:
    """Time series of one run.

    Attributes
    ----------
    t : numpy.ndarray
        Sample times, s: ``t[k] = k decimate dt``, the state at ``t[k]`` and the
        diagnostics of the step from ``t[k]`` (so the last row of a completed
        run is at t_final - dt).  A failed run has one more row: the failing
        state at ``fail_time`` with the diagnostics of the step that led to it.
    x : numpy.ndarray
        States, shape (n, 12), columns :data:`auvdepth.model.STATE_NAMES`.
    y : numpy.ndarray
        Diagnostics, shape (n, N_Y), columns :data:`auvdepth.control.closed_loop.OUTPUT_NAMES`.
    fail_code : int
        0 if the run completed; else the code of :data:`FAIL_CODES`.
    fail_time : float
        Time at which the failing state is reached (end of the failing step; NaN if none).
    settings : SimSettings
    reference : Reference
    output_names : tuple
        Names of the columns of ``y`` (an environment run has more, see
        :data:`auvdepth.control.environment_loop.ENV_OUTPUT_NAMES`).
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    fail_code: int
    fail_time: float
    settings: SimSettings
    reference: Reference
    output_names: tuple = OUTPUT_NAMES
    full: object = None
    """For a decimated run: its metric columns at every step (:class:`.metrics.FullColumns`), else None."""
    interrupted: bool = False
    """True if a signal (Ctrl-C, SIGTERM) stopped the run: the rows are those computed so far."""
    last_kept: bool = False
    """A decimated run that also kept its last step's row (``simulate(keep_last=True)``): stored at its
    CSV's stride, so its CSV head counts the rows against every step of the run."""

    def col(self, name: str) -> np.ndarray:
        """A state or diagnostic column by name."""
        if name in STATE_NAMES:
            return self.x[:, STATE_NAMES.index(name)]
        return self.y[:, self.output_names.index(name)]

    def write_csv(self, path, head: str = "", every: int = 1) -> None:
        """Write the time series as CSV; the header names each column and its unit.

        Parameters
        ----------
        path : str or pathlib.Path
        head : str
            Comment lines (each starting with ``#``) written before the column
            line, e.g. the run's provenance (:func:`.provenance.csv_head`).
        every : int
            Write every ``every``-th stored row and the last one (the end, or the failing state); a
            comment line says so. The metrics are not affected: they are computed from the run itself.
        """
        rows = output_rows(len(self.t), every)
        data = np.column_stack([self.t[rows], self.x[rows], self.y[rows]])
        header = ",".join(csv_columns(self.output_names))
        stride, of = (every * self.settings.decimate, len(self.full.t)) if self.last_kept else (every, len(self.t))
        if stride > 1:
            head = (f"# rows: 1 in {stride} of the run's {of}, and the last; the metrics were computed "
                    f"over every step; `auvdepth sim --full-output` writes every row" + (f"\n{head}" if head else ""))
        if self.interrupted:                 # the rows so far: say so on the first line
            end = self.t[-1] if len(self.t) else 0.0
            head = (f"# interrupted at t = {end:.6g} s of {self.settings.t_final:g} s: the rows computed so far"
                    + (f"\n{head}" if head else ""))
        atomic_savetxt(path, data, header=f"{head}\n{header}" if head else header)

    def failure_message(self) -> str | None:
        """One line describing the failure, or None."""
        if not self.fail_code:
            return None
        last = self.x[-1]
        state = ", ".join(f"{n}={v:.4g}" for n, v in zip(STATE_NAMES, last, strict=True))
        return (f"simulation stopped at t = {self.fail_time:.2f} s: {FAIL_CODES.get(self.fail_code, '?')} "
                f"(state after the step: {state})")


class RunInterrupted(KeyboardInterrupt):
    """A signal stopped :func:`~auvdepth.scripts.simulation.simulate.simulate`; ``result`` holds the rows so far.

    A KeyboardInterrupt, so code that does not look for it stops as on any Ctrl-C.
    """

    def __init__(self, result: SimResult, signum: int = 2):
        super().__init__("interrupted")
        self.result, self.signum = result, signum



def stored_every(settings: SimSettings, full_output: bool = False) -> int:
    """The stride ``sim`` stores a run with: its default CSV's (:func:`output_every` of every step), so that a
    long run keeps only the rows it writes (issue 26; its metrics still see every step through
    ``SimResult.full``).  1 with ``--full-output``, an explicit ``--decimate`` or an environment (whose driver
    keeps no metric columns of its own)."""
    if full_output or settings.decimate != 1 or settings.environment is not None:
        return 1
    return output_every(settings.n_steps, 1 + len(STATE_NAMES) + len(OUTPUT_NAMES))


def csv_every(result: SimResult, full_output: bool = False) -> int:
    """The row stride of ``result``'s CSV by default (see :func:`output_every`)."""
    return output_every(len(result.t), 1 + result.x.shape[1] + result.y.shape[1], full_output)
