"""The run and batch structs of ``auv_run.h`` as ctypes Structures, and the arrays a batch writes.

``auv_run.h`` declares the layout once for the three drivers (``driver.c``, ``env_driver.c``,
``lanes.c``); each class here mirrors one of its structs field by field, and
``tests/codegen/test_run_structs.py`` checks names, types and order against the header (and the
sizes against the compiler's ``sizeof``).  A batch's outputs are allocated, handed to C and turned
into a :class:`~.batch_output.BatchOutput` in one place (:class:`BatchArrays`) for every driver.
"""

from __future__ import annotations

import ctypes
import dataclasses

import numpy as np

from ..control.closed_loop import OUTPUT_NAMES
from .batch_output import BatchOutput

_DBL, _I64, _I32, _PTR = ctypes.c_double, ctypes.c_int64, ctypes.c_int32, ctypes.c_void_p


class Grid(ctypes.Structure):
    """``auv_grid``: a run's time grid (step k at ``t0 + (k0 + k) dt``) and statistics window."""

    _fields_ = [("t0", _DBL), ("n_steps", _I64), ("decimate", _I64), ("capacity", _I64), ("stats_from", _DBL),
                ("k0", _I64)]


class RunOut(ctypes.Structure):
    """``auv_run_out``: where one run writes (NULL = not wanted)."""

    _fields_ = [(name, _PTR) for name in ("t_out", "x_out", "xc_out", "y_out", "x_final", "xc_final", "absmax",
                                          "sumsq", "n_stat")]


class Outcome(ctypes.Structure):
    """``auv_outcome``: rows written, steps taken, failure code and time."""

    _fields_ = [("n_written", _I64), ("n_done", _I64), ("fail_code", _I32), ("fail_time", _DBL)]


class Job(ctypes.Structure):
    """``auv_job``: one run's inputs (an array of pointers in the driver's order), grid, outputs, outcome."""

    _fields_ = [("in", _PTR), ("grid", Grid), ("out", RunOut), ("outcome", Outcome)]


class BatchOut(ctypes.Structure):
    """``auv_batch_out``: a batch's per-run outputs, run after run."""

    _fields_ = [(name, _PTR) for name in ("x_out", "y_out", "x_final", "absmax", "sumsq", "n_stat", "n_written",
                                          "n_done", "fail_code", "fail_time")]


class BatchArgs(ctypes.Structure):
    """``auv_batch_args``: run i reads ``in[m] + i * stride[m]``; its outputs go to ``out``."""

    _fields_ = [("n_runs", _I64), ("in", _PTR), ("stride", _PTR), ("grid", Grid), ("out", BatchOut), ("next", _I64)]


#: The mirrors by the name of their C struct (what the layout test walks).
STRUCTS = {"auv_grid": Grid, "auv_run_out": RunOut, "auv_outcome": Outcome, "auv_job": Job,
           "auv_batch_out": BatchOut, "auv_batch_args": BatchArgs}


def _ptr(a) -> int | None:
    return None if a is None else a.ctypes.data


def pointer_array(arrays) -> ctypes.Array:
    """A C array of the arrays' data pointers (keep it alive while C reads it)."""
    return (_PTR * len(arrays))(*(a.ctypes.data for a in arrays))


def job(inputs: list, grid: Grid, **out) -> Job:
    """A :class:`Job` over the input arrays ``inputs`` (driver order), writing into the arrays ``out``."""
    ptrs = pointer_array(inputs)
    j = Job(grid=grid, out=RunOut(**{k: _ptr(a) for k, a in out.items()}))
    setattr(j, "in", ctypes.addressof(ptrs))
    j._keep = (ptrs, inputs, out)                 # the pointers stay valid while the job lives
    return j


@dataclasses.dataclass
class BatchArrays:
    """The arrays a batch of ``n_runs`` writes (``x``, ``y`` None without time series)."""

    x: np.ndarray | None
    """(N, capacity, NX) states."""
    y: np.ndarray | None
    """(N, capacity, NY) diagnostics."""
    x_final: np.ndarray
    """(N, NX) state after the last step taken."""
    absmax: np.ndarray
    """(N, NX + NY) max |value| over the statistics window."""
    sumsq: np.ndarray
    """(N, NX + NY) sums of squares over the statistics window."""
    n_stat: np.ndarray
    """(N,) steps in the statistics."""
    n_written: np.ndarray
    """(N,) rows written."""
    n_done: np.ndarray
    """(N,) steps taken."""
    fail_code: np.ndarray
    """(N,) int32 failure codes (0: completed)."""
    fail_time: np.ndarray
    """(N,) failure times (NaN: completed)."""

    @classmethod
    def allocate(cls, n_runs: int, capacity: int, nx: int, ny: int, series: bool) -> BatchArrays:
        """Empty arrays (the drivers write rows 0..n_written-1; :meth:`output` sets the tail to NaN)."""
        ns = nx + ny
        return cls(x=np.empty((n_runs, capacity, nx)) if series else None,
                   y=np.empty((n_runs, capacity, ny)) if series else None,
                   x_final=np.empty((n_runs, nx)), absmax=np.empty((n_runs, ns)), sumsq=np.empty((n_runs, ns)),
                   n_stat=np.empty(n_runs, np.int64), n_written=np.empty(n_runs, np.int64),
                   n_done=np.empty(n_runs, np.int64), fail_code=np.empty(n_runs, np.int32), fail_time=np.empty(n_runs))

    def args(self, inputs: list, strides, grid: Grid) -> BatchArgs:
        """The :class:`BatchArgs` of a batch over ``inputs`` (driver order) with per-run ``strides``."""
        ptrs = pointer_array(inputs)
        stride = np.asarray(strides, dtype=np.int64)
        out = BatchOut(x_out=_ptr(self.x), y_out=_ptr(self.y), **{f: _ptr(getattr(self, f)) for f in (
            "x_final", "absmax", "sumsq", "n_stat", "n_written", "n_done", "fail_code", "fail_time")})
        b = BatchArgs(n_runs=len(self.n_done), stride=stride.ctypes.data, grid=grid, out=out)
        setattr(b, "in", ctypes.addressof(ptrs))
        b._keep = (ptrs, stride, inputs, self)
        return b

    def output(self, t: np.ndarray, grid: Grid, threads: int, simd: bool = False,
               output_names: tuple = OUTPUT_NAMES) -> BatchOutput:
        """The batch's :class:`BatchOutput` on the sample grid ``t``: rows past ``n_written`` NaN, the RMS."""
        if self.x is not None:
            unwritten = np.arange(grid.capacity)[None, :] >= self.n_written[:, None]
            self.x[unwritten], self.y[unwritten] = np.nan, np.nan
        with np.errstate(invalid="ignore", divide="ignore"):
            rms = np.sqrt(self.sumsq / self.n_stat[:, None])
        return BatchOutput(t=t, x=self.x, y=self.y, fail_code=self.fail_code.astype(int), fail_time=self.fail_time,
                           n_written=self.n_written, n_done=self.n_done, x_final=self.x_final, absmax=self.absmax,
                           rms=rms, n_stat=self.n_stat, decimate=int(grid.decimate), n_steps=int(grid.n_steps),
                           threads=int(threads), simd=simd, output_names=output_names)
