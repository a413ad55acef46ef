"""Where the chunks of a study execute: in this process (default), or on Dask workers.

``--cluster`` takes:

- ``local`` (default): chunk after chunk in this process, each one a C batch
  over all cores (:class:`LocalExecutor`); needs nothing beyond the package;
- ``local:N``: a ``dask.distributed.LocalCluster`` of N worker processes,
  each running its chunks' batches on cores / N threads;
- ``tcp://HOST:PORT``: an existing Dask scheduler (``dask scheduler``) and
  its workers (``dask worker tcp://HOST:PORT --nthreads 1``; each chunk's
  batch uses the worker machine's cores).

An executor's :meth:`map` takes a picklable function ``fn(job, chunk)`` and
yields ``(chunk, result)`` as chunks complete, in any order; a chunk whose
worker dies is run again elsewhere by Dask, and each chunk is yielded once.
Dask is imported only when a Dask cluster is asked for
(:mod:`.dask_cluster`), so the package and ``--cluster local`` work without it.
"""

from __future__ import annotations

import dataclasses
import re
import sys
import time

from ....codegen.library import default_threads
from ....errors import InputError, printable

#: Most worker processes of ``local:N``.
MAX_LOCAL_WORKERS = 256
_INSTALL_HINT = "pip install 'auvdepth[cluster]'"


@dataclasses.dataclass(frozen=True)
class ClusterChoice:
    """A parsed ``--cluster`` value.

    Attributes
    ----------
    kind : str
        ``local``, ``local-dask`` (``local:N``) or ``scheduler`` (``tcp://...``).
    workers : int
        Worker processes of ``local:N`` (1 for ``local``; 0 = unknown, a scheduler's).
    address : str
        The scheduler's address (``scheduler`` only).
    """

    kind: str
    workers: int = 1
    address: str = ""

    @property
    def label(self) -> str:
        """The value as the user wrote it."""
        return {"local": "local", "local-dask": f"local:{self.workers}"}.get(self.kind, self.address)


def parse_cluster(text: str) -> ClusterChoice:
    """Parse ``local``, ``local:N`` or ``tcp://HOST:PORT``; anything else is one :class:`InputError`."""
    text = (text or "local").strip()
    if text == "local":
        return ClusterChoice("local")
    m = re.fullmatch(r"local:(\d+)", text)
    if m:
        n = int(m.group(1))
        if not 1 <= n <= MAX_LOCAL_WORKERS:
            raise InputError(f"--cluster {text}: the number of workers must be from 1 to {MAX_LOCAL_WORKERS}")
        return ClusterChoice("local-dask", n)
    m = re.fullmatch(r"tcp://([A-Za-z0-9_.\-]+|\[[0-9A-Fa-f:.]+\]):(\d{1,5})", text)
    if m and 1 <= int(m.group(2)) <= 65535:
        return ClusterChoice("scheduler", 0, text)
    if text.startswith("tls://"):                # Dask's TLS needs certificates this CLI does not take
        raise InputError(f"--cluster {printable(text, 100)}: tls:// needs a TLS configuration this command does "
                         f"not take; reach the scheduler over tcp:// (e.g. through an SSH tunnel)")
    raise InputError(f"--cluster {printable(text, 100)!r} must be local, local:N (N worker processes) or "
                     f"tcp://HOST:PORT with a port from 1 to 65535 (a running Dask scheduler; an IPv6 host in [])")


class LocalExecutor:
    """Chunks one after another in this process, each a batch over all cores (``--cluster local``)."""

    choice = ClusterChoice("local")

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    @property
    def n_threads(self):
        """Batch threads per chunk: None (all the cores of this process)."""
        return None

    def describe(self) -> str:
        """One line: where chunks run."""
        return f"in this process, {default_threads()} batch threads"

    def chunk_runs(self, n_runs: int, default: int) -> int:
        """Runs per chunk for a study of ``n_runs``: ``default`` (one process needs no splitting)."""
        return default

    def map(self, fn, job, chunks):
        """Yield ``(chunk, fn(job, chunk))`` for each chunk, in order."""
        for c in chunks:
            yield c, fn(job, c)


def open_cluster(text: str):
    """The executor of a ``--cluster`` value (a context manager; closing it stops a LocalCluster).

    Parameters
    ----------
    text : str
        ``local``, ``local:N`` or ``tcp://HOST:PORT``.

    Returns
    -------
    LocalExecutor or DaskExecutor

    Raises
    ------
    InputError
        For a malformed value, a Dask cluster without dask installed, or a scheduler that
        cannot be reached.
    """
    choice = parse_cluster(text)
    if choice.kind == "local":
        return LocalExecutor()
    try:
        from . import dask_cluster  # optional dependency: dask[distributed] (the `cluster` extra)
    except ImportError as err:
        raise InputError(f"--cluster {choice.label} needs dask.distributed ({err}); install it with {_INSTALL_HINT}, "
                         f"or use --cluster local") from None
    return dask_cluster.DaskExecutor(choice)


def dask_available() -> bool:
    """True if ``dask.distributed`` can be imported."""
    try:
        from . import dask_cluster  # noqa: F401  optional dependency: dask[distributed]
    except ImportError:
        return False
    return True


class Progress:
    """A one-line progress bar on stderr: runs done, runs per second and the ETA.

    Parameters
    ----------
    total : int
        Runs of the study.
    done : int
        Runs already done before this start (``--resume``); they count toward the bar, not the rate.
    stream : file, optional
        Default ``sys.stderr``.
    """

    def __init__(self, total: int, done: int = 0, stream=None):
        self.total, self.done, self.start_done = total, done, done
        self.stream = stream or sys.stderr
        self.start = time.perf_counter()

    @property
    def rate(self) -> float:
        """Runs per second since the start."""
        dt = time.perf_counter() - self.start
        return (self.done - self.start_done) / dt if dt > 0 else 0.0

    def line(self) -> str:
        """The bar as text."""
        width = 30
        k = int(width * self.done / self.total) if self.total else width
        rate = self.rate
        eta = (self.total - self.done) / rate if rate > 0 else float("nan")
        eta_s = f"{eta:.0f} s" if eta == eta else "?"
        return f"[{'#' * k}{'.' * (width - k)}] {self.done}/{self.total} runs  {rate:.1f} runs/s  ETA {eta_s}"

    def update(self, runs: int) -> None:
        """Count ``runs`` more runs done and redraw (a terminal), or write one line per tenth done (a log)."""
        before, self.done = self.done, self.done + runs
        if not self.interactive:            # no \r in a log file: one line at each tenth of the study
            tenth = max(1, self.total // 10)
            if self.done >= self.total or before // tenth != self.done // tenth:
                self.stream.write(self.line() + "\n")
                self.stream.flush()
            return
        self.stream.write("\r" + self.line())
        if self.done >= self.total:
            self.stream.write("\n")
        self.stream.flush()

    @property
    def interactive(self) -> bool:
        """True on a terminal (one updating line), False in a log or a pipe."""
        isatty = getattr(self.stream, "isatty", None)
        return bool(isatty and isatty())

    def close(self) -> None:
        """End the line if the bar did not reach the end (an interrupted study)."""
        if self.done < self.total and self.interactive:
            self.stream.write("\n")
            self.stream.flush()
