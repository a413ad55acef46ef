"""The raw outcome of a batch of runs of the compiled closed-loop library (scalar, lanes or environment)."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..control.closed_loop import OUTPUT_NAMES
from ..errors import InputError
from ..model.dynamics import STATE_NAMES

#: Statistics columns of a batch: the states, then the diagnostics.
STAT_NAMES = STATE_NAMES + OUTPUT_NAMES


@dataclasses.dataclass
class BatchOutput:
    """Raw outcome of a batch of runs (:meth:`CompiledStep.batch`).

    Attributes
    ----------
    t : numpy.ndarray
        Sample grid, shape (n_samples,): ``t[j] = t0 + j decimate dt``. Row
        ``j < n_written[i]`` of run i is at ``t[j]``, except the last written
        row of a failed run, which is its failing state at ``fail_time[i]``
        (``t[j-1] < fail_time[i] <= t[j]``).
    x : numpy.ndarray or None
        States, shape (N, n_samples, 12); rows past ``n_written`` are NaN.
        None when run with ``series=False``.
    y : numpy.ndarray or None
        Diagnostics (:data:`~auvdepth.control.closed_loop.OUTPUT_NAMES`),
        shape (N, n_samples, N_Y), NaN past ``n_written``.
    fail_code : numpy.ndarray
        (N,) int: 0 if run i completed, else its
        :data:`~auvdepth.control.closed_loop.FAIL_CODES` code.
    fail_time : numpy.ndarray
        (N,) time at which the failing state is reached (end of the failing step), NaN for completed runs.
    n_written : numpy.ndarray
        (N,) rows written per run.
    n_done : numpy.ndarray
        (N,) steps taken per run (n_steps, or up to and including the failing one).
    x_final : numpy.ndarray
        (N, 12) state after the last step taken (the failing state if failed).
    absmax, rms : numpy.ndarray
        (N, 12 + N_Y) max |value| and root mean square of every state and
        diagnostic (columns :data:`STAT_NAMES`) over every step from
        ``stats_from`` on, at full resolution (the rows ``decimate = 1``
        would give: for a failed run, the failing state counts as one more sample).
    n_stat : numpy.ndarray
        (N,) steps in the statistics.
    decimate, n_steps : int
    threads : int
        Threads the batch ran on.
    simd : bool
        True if the lane-batched SIMD driver ran it (:mod:`auvdepth.codegen.simd`).
    output_names : tuple
        Names of the columns of ``y`` (an environment batch has more).
    """

    t: np.ndarray
    x: np.ndarray | None
    y: np.ndarray | None
    fail_code: np.ndarray
    fail_time: np.ndarray
    n_written: np.ndarray
    n_done: np.ndarray
    x_final: np.ndarray
    absmax: np.ndarray
    rms: np.ndarray
    n_stat: np.ndarray
    decimate: int
    n_steps: int
    threads: int = 1
    simd: bool = False
    output_names: tuple = OUTPUT_NAMES

    @property
    def n_runs(self) -> int:
        """Number of runs."""
        return len(self.fail_code)

    @property
    def total_steps(self) -> int:
        """Steps computed over all runs."""
        return int(np.sum(self.n_done))

    def col(self, name: str) -> np.ndarray:
        """Time series of a state or diagnostic by name.

        Parameters
        ----------
        name : str
            A state (:data:`~auvdepth.model.STATE_NAMES`) or diagnostic
            (:data:`~auvdepth.control.closed_loop.OUTPUT_NAMES`) name.

        Returns
        -------
        numpy.ndarray
            Shape (N, n_samples), NaN past each run's ``n_written``.
        """
        if self.x is None:
            raise InputError("this batch was run without time series (series=False)")
        if name in STATE_NAMES:
            return self.x[:, :, STATE_NAMES.index(name)]
        return self.y[:, :, self.output_names.index(name)]

    def stat(self, name: str, kind: str = "absmax") -> np.ndarray:
        """Per-run statistic of a state or diagnostic.

        Parameters
        ----------
        name : str
            One of :data:`STAT_NAMES`.
        kind : {"absmax", "rms"}

        Returns
        -------
        numpy.ndarray
            Shape (N,).
        """
        if kind not in ("absmax", "rms"):
            raise InputError(f"statistic must be absmax or rms, got {kind!r}")
        names = STATE_NAMES + self.output_names
        if name not in names:
            raise InputError(f"unknown statistic column {name!r}")
        values = getattr(self, kind)[:, names.index(name)]
        # A run with no step in the statistics (t_final within stats_from) has none: NaN, not absmax's 0.
        return np.where(np.asarray(self.n_stat).reshape(-1) > 0, values, np.nan)
