"""Chunks on Dask workers (``--cluster local:N`` or ``tcp://HOST:PORT``); needs the ``cluster`` extra.

Only :func:`auvdepth.scripts.studies.robustness.cluster.open_cluster` imports this
module, and only when a Dask cluster is asked for.

How a study runs here:

- the job (:class:`~auvdepth.scripts.studies.robustness.chunks.StudyJob`, with the
  libraries as serialized CasADi functions and driver source) goes to the
  cluster once, as the result of a task, so the scheduler can recompute it if
  the worker holding it dies; each worker fetches it once;
- each chunk is one task ``fn(job, chunk)``, keyed by the chunk's index; Dask
  reruns the task of a worker that died (up to ``distributed.scheduler.
  allowed-failures`` times, default 3) and each chunk's result is taken once,
  so no run is lost or duplicated;
- results come back to this process as they complete (the caller writes each
  to disk at once).
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import threading
import uuid

from dask.distributed import Client, LocalCluster, as_completed

from ....codegen.library import default_threads
from ....errors import InputError
from ...phases import phase
from . import chunks

#: Seconds to wait for a scheduler or for the first worker.
CONNECT_TIMEOUT_S = 30


def _identity(x):
    return x


def _warm() -> str:
    """Run on each worker as soon as it is up: unpickling it imports this module, and with it what a chunk
    runs (:mod:`.chunks`: CasADi, numpy, the batch), while the client prepares the study."""
    return chunks.__name__


class DaskExecutor:
    """Runs chunks as Dask tasks; a context manager (closing it stops a LocalCluster it started).

    Parameters
    ----------
    choice : ClusterChoice
        ``local-dask`` (start a LocalCluster of ``choice.workers`` processes) or
        ``scheduler`` (connect to ``choice.address``).
    """

    def __init__(self, choice):
        self.choice = choice
        self.cluster = self._client = None
        self._futures, self._error = [], None
        if choice.kind == "local-dask":          # started beside the command's own start (issue 24): see below
            self._starting = threading.Thread(target=self._start_local, name="auvdepth-cluster-start", daemon=True)
            self._starting.start()
            return
        self._starting = None
        try:
            self._client = Client(choice.address, timeout=CONNECT_TIMEOUT_S)
            self._client.wait_for_workers(1, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError) as err:
            self.close()
            raise self._unreachable(err) from None

    def _unreachable(self, err) -> InputError:
        return InputError(f"--cluster {self.choice.label}: cannot start or reach the Dask cluster ({err}); "
                          f"check the address and that `dask scheduler` and a `dask worker` run")

    def _start_local(self) -> None:
        """Start the LocalCluster and warm its workers, in a thread of its own: the command meanwhile loads the
        vehicle, checks the build cache and draws the plants, so the start costs only what is left of it when
        the first chunk is sent (``bench``'s ``cluster_start_s``). The workers import the chunk runner (CasADi,
        numpy, the package) while this process works."""
        try:
            self.cluster = LocalCluster(n_workers=self.choice.workers, threads_per_worker=1, processes=True,
                                        dashboard_address=":0", silence_logs=logging.ERROR)  # a free port, never 8787
            self._client = Client(self.cluster, timeout=CONNECT_TIMEOUT_S)
            self._client.run(_warm)
        except Exception as err:                 # reported, as one line, where the cluster is first used
            self._error = err

    @property
    def client(self):
        """The Dask client, once the cluster is up (waits for a LocalCluster still starting)."""
        if self._starting is not None:
            with phase("cluster start"):         # what is left of the start when the cluster is first used
                self._starting.join()
            self._starting = None
            if self._error is not None:
                err, self._error = self._error, None
                self.close()
                raise self._unreachable(err)
        return self._client

    @property
    def n_threads(self):
        """Batch threads per chunk: the cores split between the workers of a LocalCluster; None on a scheduler's."""
        if self.choice.kind == "local-dask":
            return max(1, default_threads() // self.choice.workers)
        return None

    def chunk_runs(self, n_runs: int, default: int) -> int:
        """Runs per chunk: at most ``default``, small enough for about 4 chunks per worker (a multiple of 16)."""
        n_workers = max(1, len(self.client.scheduler_info().get("workers", {})))
        return int(min(default, 16 * max(1, math.ceil(n_runs / (4 * n_workers * 16)))))

    def workers(self) -> dict:
        """Worker address -> process id."""
        return self.client.run(os.getpid)

    def describe(self) -> str:
        """One line: where chunks run."""
        n = len(self.client.scheduler_info().get("workers", {}))
        return f"Dask {self.choice.label}: {n} workers, scheduler {self.client.scheduler.address}"

    def map(self, fn, job, chunks):
        """Yield ``(chunk, result)`` as chunks complete; on an exception (or Ctrl-C) cancel the rest.

        Parameters
        ----------
        fn : callable
            ``fn(job, chunk)``, importable by the workers (a module-level function of the package).
        job : object
            Picklable; sent once.
        chunks : sequence of Chunk

        Yields
        ------
        tuple
            ``(chunk, result)``, each chunk once.
        """
        token = uuid.uuid4().hex[:8]
        job_future = self.client.submit(_identity, job, key=f"auvdepth-job-{token}", pure=False)
        chunk_of = {}
        for c in chunks:
            f = self.client.submit(fn, job_future, c, key=f"auvdepth-chunk-{c.index}-{token}", pure=False)
            chunk_of[f] = c
        self._futures = [job_future, *chunk_of]
        try:
            for f in as_completed(list(chunk_of)):
                result = f.result()
                f.release()
                yield chunk_of[f], result
        finally:
            self.cancel()

    def cancel(self) -> None:
        """Cancel every task still queued or running."""
        with contextlib.suppress(Exception):
            self.client.cancel(self._futures, force=True)
        self._futures = []

    def close(self) -> None:
        """Close the client and the LocalCluster this executor started (after its start, if still starting)."""
        if self._starting is not None:
            self._starting.join()
            self._starting = None
        with contextlib.suppress(Exception):
            if self._client is not None:
                self._client.close()
        with contextlib.suppress(Exception):
            if self.cluster is not None:
                self.cluster.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


