"""The hand-written C of this package (drivers and headers), read where a build spec needs it."""

from __future__ import annotations

from importlib import resources

#: The header every batch driver includes (its thread pool), shipped beside the driver.
THREADS_HEADER = "auv_threads.h"
#: The header declaring the run and batch structs of every driver (mirrored by :mod:`.run_structs`).
RUN_HEADER = "auv_run.h"
#: How both drivers read a step's failure code (the checks are symbolic: control.closed_loop.failure_code).
FAILURE_HEADER = "auv_failure.h"
#: How both environment drivers draw a run's sea at its start.
SEA_HEADER = "auv_sea.h"


def package_source(name: str) -> str:
    """The text of a hand-written C file of ``auvdepth.codegen`` (e.g. ``driver.c``, ``auv_threads.h``)."""
    return (resources.files("auvdepth.codegen") / name).read_text()
