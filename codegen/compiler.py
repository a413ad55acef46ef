"""The C compiler the build phase uses: ``$CC`` resolved on PATH, and its identity for the cache key.

Split from :mod:`.compilation` (which owns generate and build) because the compiler's identity is
an input of the cache key, not a phase: a change of ``cc --version`` must rebuild every library.
"""

from __future__ import annotations

import functools
import os
import shutil
import subprocess

from ..errors import BuildError

__all__ = ["compiler"]


def compiler() -> tuple[str, str]:
    """Resolve ``$CC`` (default ``cc``); return ``(path, first line of --version)``."""
    name = os.environ.get("CC") or "cc"            # CC= (empty) means the default, as for make
    path = shutil.which(name)
    if path is None:
        raise BuildError(
            f"C compiler {name!r} not found on PATH. Install one (e.g. apt-get install gcc) "
            f"or point CC at it: CC=/usr/bin/gcc auvdepth ..."
        )
    path = os.path.realpath(path)
    return path, compiler_version(path)


@functools.cache
def compiler_version(path: str) -> str:
    try:
        proc = subprocess.run(
            [path, "--version"], capture_output=True, text=True, timeout=30, check=False
        )
    except (OSError, subprocess.SubprocessError) as err:
        raise BuildError(f"C compiler {path!r} could not be run: {err}") from err
    lines = (proc.stdout or proc.stderr).splitlines()
    return lines[0].strip() if lines else ""
