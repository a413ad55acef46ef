"""What writing a long run's CSV costs (issue 26): a 10,000 s ``sim`` by default, with ``--decimate 100``
and with ``--full-output``, timed side by side (fresh interpreters, interleaved, best of ``repeats``).

The target: the default run within 1.5x of the same run with ``--decimate 100``, which stores and
writes 100 times fewer rows. ``--full-output`` (every one of the 10^6 rows, about 420 MB of text) is
reported beside them: formatting the numbers bounds it, whatever the writer.
"""

from __future__ import annotations

import pathlib
import subprocess
import sys
import tempfile
import time

#: The run timed: the 20 m dive for 10,000 s (10^6 steps at dt 0.01 s).
LONG_RUN = ("sim", "constant", "--t-final", "10000", "--no-plot")
#: Largest ratio of the default run to the ``--decimate 100`` one.
WRITE_RATIO_TARGET = 1.5


def measure_write_cost(repeats: int = 1, full_output: bool = True) -> dict:
    """Wall times (s) and CSV sizes (bytes) of :data:`LONG_RUN` as ``default``, ``decimate_100`` and
    ``full_output``, and the ratio of the default to ``decimate_100``."""
    variants = {"default": (), "decimate_100": ("--decimate", "100")}
    if full_output:
        variants["full_output"] = ("--full-output",)
    best, size = dict.fromkeys(variants, float("inf")), {}
    with tempfile.TemporaryDirectory(prefix="auvdepth-write-") as out:
        for _ in range(repeats):
            for name, extra in variants.items():
                argv = [sys.executable, "-m", "auvdepth", *LONG_RUN, *extra, "--out", out, "--name", name]
                start = time.perf_counter()
                subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                best[name] = min(best[name], time.perf_counter() - start)
                size[name] = (pathlib.Path(out) / f"{name}.csv").stat().st_size
    ratio = best["default"] / best["decimate_100"]
    return {"seconds": best, "csv_bytes": size, "ratio": ratio, "limit": WRITE_RATIO_TARGET,
            "met": ratio <= WRITE_RATIO_TARGET}
