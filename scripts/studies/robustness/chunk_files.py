"""A sweep's chunk files on disk: written with what they are, checked before they are trusted (issue 25).

Each file is one chunk's rows (:func:`.chunks.format_rows`) under one head line::

    # auvdepth-chunk: {"fingerprint": ..., "chunk": 3, "runs": [6, 8], "rows_sha256": ...}

naming the sweep (:meth:`.sweep_spec.SweepSpec.fingerprint`), the chunk's index, its runs (first, one
past the last) and the SHA-256 of the rows' text.  :func:`check_chunk` refuses a file that is not a
regular file, has no such head, belongs to another sweep or chunk, does not match its checksum, or holds
rows of the wrong columns, number, run indices or values (a negative RMS, an unknown failure code: an
edit that recomputed the checksum still fails these).
"""

from __future__ import annotations

import hashlib
import json
import math
import pathlib

from ....control.closed_loop import FAIL_CODES
from ....errors import InputError
from ....files import MAX_TABLE_BYTES, read_input
from .chunks import Chunk, format_rows, parse_rows
from .sweep_spec import METRICS

#: Key of a chunk file's head line.
CHUNK_KEY = "auvdepth-chunk"


def chunk_path(out: pathlib.Path, index: int) -> pathlib.Path:
    """Where chunk ``index`` of the sweep in ``out`` lives."""
    return pathlib.Path(out) / "chunks" / f"chunk-{index:06d}.csv"


def chunk_runs(chunk: Chunk, plants_per_cell: int) -> list[int]:
    """The run indices of a chunk, in order."""
    first = chunk.cell * plants_per_cell + chunk.lo
    return list(range(first, first + chunk.size))


def chunk_text(fingerprint: str, chunk: Chunk, plants_per_cell: int, columns, rows) -> str:
    """The text of a chunk file: the head line (fingerprint, index, runs, checksum), then the rows."""
    body = format_rows(columns, rows)
    runs = chunk_runs(chunk, plants_per_cell)
    head = {"fingerprint": fingerprint, "chunk": chunk.index, "runs": [runs[0], runs[-1] + 1],
            "rows_sha256": hashlib.sha256(body.encode()).hexdigest()}
    return f"# {CHUNK_KEY}: {json.dumps(head, separators=(',', ':'))}\n{body}"


def check_chunk(path, fingerprint: str, chunk: Chunk, plants_per_cell: int, columns) -> tuple[list | None, str]:
    """The rows of a chunk file if every check passes, else ``(None, why)`` (one short phrase)."""
    try:
        text = read_input(path, "chunk file", InputError, MAX_TABLE_BYTES)
    except InputError as err:
        return None, str(err).split(": ", 1)[-1]
    first, _, body = text.partition("\n")
    prefix = f"# {CHUNK_KEY}: "
    try:
        head = json.loads(first[len(prefix):]) if first.startswith(prefix) else None
    except (ValueError, RecursionError):
        head = None
    if not isinstance(head, dict):
        return None, f"no '{prefix.strip()}' head line (empty, truncated, or written by an older version)"
    if head.get("fingerprint") != fingerprint:
        return None, "it belongs to another sweep (its fingerprint differs)"
    runs = chunk_runs(chunk, plants_per_cell)
    if head.get("chunk") != chunk.index or head.get("runs") != [runs[0], runs[-1] + 1]:
        return None, f"it is not chunk {chunk.index} (runs {runs[0]} to {runs[-1]})"
    if head.get("rows_sha256") != hashlib.sha256(body.encode()).hexdigest():
        return None, "its rows do not match their checksum (edited or cut short)"
    return _check_rows(body, chunk, runs, columns)


def _check_rows(body: str, chunk: Chunk, runs, columns):
    try:
        cols, rows = parse_rows(body)
    except (ValueError, StopIteration):
        return None, "its rows cannot be parsed"
    if list(cols) != list(columns) or len(rows) != chunk.size or any(len(r) != len(cols) for r in rows):
        return None, f"it does not hold the {chunk.size} rows of this sweep's columns"
    if [r[cols.index("run")] for r in rows] != runs:
        return None, "its run indices are not the chunk's"
    for r in rows:
        code = r[cols.index("fail_code")]
        metrics = [r[cols.index(m)] for m in METRICS]
        if code not in FAIL_CODES or not all(isinstance(v, float) and (math.isnan(v) or 0 <= v < 1e300)
                                             for v in metrics):
            return None, f"run {r[0]} holds values no run gives (a failure code or a metric out of range)"
    return rows, ""
