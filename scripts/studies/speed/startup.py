"""Start-up time of the command line, as ratios to ``import numpy`` and ``import casadi`` (issue 26).

Each command is a fresh interpreter (``sys.executable``), timed from start to exit; the commands are run
interleaved, ``repeats`` rounds, and each keeps its best round (noise on a shared machine only adds), so
the ratios compare like with like. The interpreters run with bytecode caching on, whatever
``PYTHONDONTWRITEBYTECODE`` says here: numpy and casadi were byte-compiled when pip installed them, and an
editable checkout under that variable would otherwise recompile every auvdepth module at every start
(about 0.1 s, measured), which no installed copy does. The targets: ``auvdepth --version`` and ``--help`` within 1.5x of
``python -c "import numpy"``, a cached ``sim constant --no-plot --t-final 10`` within 3x of
``python -c "import casadi"``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

#: Targets: (command, baseline, largest ratio).
STARTUP_TARGETS = (("version", "numpy", 1.5), ("help", "numpy", 1.5), ("sim", "casadi", 3.0))


def startup_commands(out_dir: str) -> dict:
    """The timed command lines by name (the sim writes into ``out_dir``)."""
    py = sys.executable
    return {"numpy": [py, "-c", "import numpy"], "casadi": [py, "-c", "import casadi"],
            "version": [py, "-m", "auvdepth", "--version"], "help": [py, "-m", "auvdepth", "--help"],
            "sim": [py, "-m", "auvdepth", "sim", "constant", "--no-plot", "--t-final", "10", "--out", out_dir]}


#: The timed interpreters' environment: this one with bytecode caching on (see the module docstring).
_ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def _seconds(argv) -> float:
    start = time.perf_counter()
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=_ENV)
    return time.perf_counter() - start


def measure_startup(repeats: int = 5) -> dict:
    """Best-of-``repeats`` wall times (s) of the start-up commands and the ratios of the targets.

    Returns
    -------
    dict
        ``seconds`` by command name; ``targets``: per target, its ``ratio``, the ``limit`` and ``met``.
    """
    with tempfile.TemporaryDirectory(prefix="auvdepth-startup-") as out:
        commands = startup_commands(out)
        _seconds(commands["sim"])                 # the first run may compile (C and bytecode): timed cached
        best = {name: float("inf") for name in commands}
        for _ in range(repeats):
            for name, argv in commands.items():
                best[name] = min(best[name], _seconds(argv))
    targets = {}
    for name, base, limit in STARTUP_TARGETS:
        ratio = best[name] / best[base]
        targets[f"{name}_vs_{base}"] = {"ratio": ratio, "limit": limit, "met": ratio <= limit}
    return {"seconds": best, "repeats": repeats, "targets": targets}
