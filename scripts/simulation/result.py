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

    def col(self, name: str) -> np.ndarray:
        """A state or diagnostic column by name."""
        if name in STATE_NAMES:
            return self.x[:, STATE_NAMES.index(name)]
        return self.y[:, self.output_names.index(name)]

    def write_csv(self, path, head: str = "") -> None:
        """Write the time series as CSV; the header names each column and its unit.

        Parameters
        ----------
        path : str or pathlib.Path
        head : str
            Comment lines (each starting with ``#``) written before the column
            line, e.g. the run's provenance (:func:`.provenance.csv_head`).
        """
        data = np.column_stack([self.t, self.x, self.y])
        header = ",".join(csv_columns(self.output_names))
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

