"""Files: the output-folder check, the one TOML reader, atomic writes and file hashes."""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import pathlib
import random
import shutil
import tempfile
import time
import tomllib

import numpy as np

from .errors import InputError, OutputError

#: Largest input file (vehicle, reference, bounds) read, bytes: real ones are a few KiB, and a cap
#: keeps ``--vehicle /dev/zero`` from filling the memory.
MAX_INPUT_BYTES = 1 << 20


def read_capped(path, limit: int = MAX_INPUT_BYTES) -> str:
    """Read a UTF-8 text file of at most ``limit`` bytes.

    Raises
    ------
    ValueError
        If the file holds more than ``limit`` bytes (only ``limit + 1`` are read).
    OSError, UnicodeDecodeError
        As :func:`open` and decoding do.
    """
    with open(path, "rb") as handle:
        data = handle.read(limit + 1)
    if len(data) > limit:
        raise ValueError(f"{path}: larger than {limit} bytes")
    return data.decode("utf-8")


def output_folder(path) -> pathlib.Path:
    """Create (if needed) and return a writable output folder.

    Parameters
    ----------
    path : str or pathlib.Path
        The folder given with ``--out``.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    InputError
        If ``path`` exists and is not a folder, cannot be created, or is not writable.
    """
    if not str(path).strip():
        raise InputError("--out is empty; give a folder name (it is created if missing), e.g. --out out")
    out = pathlib.Path(path)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a folder; choose a folder name (it is created if missing)")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise InputError(f"--out {out}: cannot create the folder ({err.strerror or err})") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise InputError(f"--out {out}: the folder is not writable; choose another with --out")
    return out


def read_toml(path, what: str, error=InputError) -> dict:
    """Read a TOML file; every way it can fail is one ``error`` naming the file.

    Parameters
    ----------
    path : str or pathlib.Path
    what : str
        What the file is, for messages (e.g. ``"reference file"``).
    error : type
        Exception class to raise (an :class:`auvdepth.errors.AuvdepthError`).

    Returns
    -------
    dict
        The parsed document.
    """
    path = pathlib.Path(path)
    try:
        text = read_capped(path)
    except FileNotFoundError:
        raise error(f"{path}: {what} not found") from None
    except (OSError, UnicodeDecodeError) as err:
        raise error(f"{path}: cannot read the {what} ({err})") from None
    except ValueError:
        raise error(f"{path}: the {what} is too large (over {MAX_INPUT_BYTES // 1024} KiB)") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise error(f"{path}: TOML syntax error: {err}") from None


@contextlib.contextmanager
def atomic_writer(path, mode: str = "w"):
    """Open a temporary file beside ``path``; on success it replaces ``path`` atomically.

    Parameters
    ----------
    path : str or pathlib.Path
        The final name.  Until the ``with`` block ends without an exception,
        nothing exists under it (an interrupted or failing write leaves the old
        file, or none, never a truncated one).
    mode : {"w", "wb"}

    Yields
    ------
    file object
    """
    path = pathlib.Path(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as err:
        raise _output_error(path, err) from None
    try:
        with os.fdopen(fd, mode) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException as err:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(err, OSError):
            raise _output_error(path, err) from None
        raise


def _output_error(path, err: OSError) -> OutputError:
    """One line for a failed write: what, why, and what to do."""
    why = err.strerror or str(err)
    if isinstance(err, IsADirectoryError) or (pathlib.Path(path).is_dir() and not pathlib.Path(path).is_symlink()):
        why = "a folder of that name is in the way; remove it or choose another --out"
    elif err.errno in (27, 28, 122):                        # EFBIG, ENOSPC, EDQUOT
        why += "; free some space or choose another --out"
    return OutputError(f"cannot write {path}: {why}")


@contextlib.contextmanager
def staged_outputs(out):
    """Write a set of outputs into a temporary folder beside ``out``, then publish them together.

    Parameters
    ----------
    out : str or pathlib.Path
        The output folder (it may exist and hold other files).

    Yields
    ------
    pathlib.Path
        The staging folder: write every file of the set there, under its final name.

    Notes
    -----
    Nothing is published unless the whole set was written: a failing or interrupted write leaves
    the old files (or none).  If ``out`` is missing or empty, the staging folder replaces it in one
    :func:`os.rename` (the set appears at once); otherwise each staged file replaces its namesake
    with :func:`os.replace` (each file atomic, all of them already complete).  Other files in
    ``out`` are kept.
    """
    out = pathlib.Path(out)
    parent = out.resolve().parent
    try:
        stage = pathlib.Path(tempfile.mkdtemp(prefix=f".{out.resolve().name}.staging-", dir=parent))
    except OSError:                                     # the parent is read-only: stage inside out
        try:
            stage = pathlib.Path(tempfile.mkdtemp(prefix=".staging-", dir=out))
        except OSError as err:
            raise _output_error(out, err) from None
    try:
        yield stage
        _publish(stage, out)
    except OutputError as err:                          # name the file as the user will look for it
        raise OutputError(str(err).replace(str(stage), str(out))) from None
    except OSError as err:
        raise _output_error(out, err) from None
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _publish(stage: pathlib.Path, out: pathlib.Path) -> None:
    if stage.parent != out and (not out.exists() or (out.is_dir() and not any(out.iterdir()))):
        os.chmod(stage, 0o777 & ~_umask())               # mkdtemp made it 0700; a folder as mkdir makes it
        os.rename(stage, out)
        return
    for item in sorted(stage.iterdir()):
        os.replace(item, out / item.name)




def atomic_write_text(path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_writer`)."""
    with atomic_writer(path) as handle:
        handle.write(text)


#: Rows formatted at once by :func:`atomic_savetxt` (a few MB of text per chunk).
CSV_CHUNK_ROWS = 4096


def atomic_savetxt(path, data, header: str, comments: str = "") -> None:
    """CSV of ``data`` (``%.10g``, as ``numpy.savetxt`` writes it), written atomically (see :func:`atomic_writer`).

    A chunk of rows is formatted by one ``%`` operation on a repeated row format, so the time goes to
    formatting the numbers, not to a Python call per row (``numpy.savetxt``: about 10 % slower).

    Parameters
    ----------
    path : str or pathlib.Path
    data : array_like
        Rows to write, 2-D.
    header : str
        The column line.
    comments : str
        Prefix of the header lines.
    """
    data = np.asarray(data, dtype=float)
    data = data.reshape(len(data), -1) if data.ndim != 2 else data
    row = ",".join(["%.10g"] * data.shape[1]) + "\n"
    with atomic_writer(path) as handle:
        if header:
            handle.write("".join(f"{comments}{line}\n" for line in header.split("\n")))
        for start in range(0, len(data), CSV_CHUNK_ROWS):
            chunk = data[start:start + CSV_CHUNK_ROWS]
            handle.write((row * len(chunk)) % tuple(chunk.ravel().tolist()))


def sha256_file(path) -> str:
    """SHA-256 hex digest of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for chunk in iter(lambda: handle.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


#: Tries of the swap in :func:`publish_folder` while other processes publish into the same folder.
PUBLISH_ATTEMPTS = 30


@contextlib.contextmanager
def publish_folder(path, owned=lambda name: True):
    """Write a set of files into a temporary folder beside ``path``; on success it replaces ``path`` whole.

    Parameters
    ----------
    path : str or pathlib.Path
        The folder the set is published as (``--out``).  A previous set
        there is replaced as a whole, never mixed with the new one: an
        interrupted or failing run leaves the old set (or nothing) in place,
        and at worst a hidden ``.<name>.old-*`` or ``.<name>.tmp-*`` folder
        beside it.
    owned : callable
        ``owned(file_name)`` is True for the files a previous set may hold.
        A folder holding anything else is refused (so that ``--out .`` never
        deletes unrelated files).

    Yields
    ------
    pathlib.Path
        The temporary folder to write into.

    Raises
    ------
    InputError
        If ``path`` is a file, holds files that are not part of a set, or its parent is not writable.
    """
    path = pathlib.Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(f"--out {path} exists and is not a folder; choose a folder name (it is created if missing)")
    try:
        foreign = sorted(p.name for p in path.iterdir() if not owned(p.name)) if path.is_dir() else []
    except FileNotFoundError:                   # another process is swapping its set in right now
        foreign = []
    if foreign:
        raise InputError(f"--out {path} holds files that are not part of a previous output set "
                         f"({', '.join(foreign[:3])}{', ...' if len(foreign) > 3 else ''}); the set replaces "
                         f"the folder whole, so choose a new or empty folder")
    parent = output_folder(path.resolve().parent)
    tmp = pathlib.Path(tempfile.mkdtemp(prefix=f".{path.name}.tmp-", dir=parent))
    try:
        yield tmp
        os.chmod(tmp, 0o777 & ~_umask())
        old = pathlib.Path(tempfile.mkdtemp(prefix=f".{path.name}.old-", dir=parent))
        try:
            for attempt in range(PUBLISH_ATTEMPTS):  # another process may publish between the two renames
                with contextlib.suppress(FileNotFoundError):       # gone already: another one moved it
                    os.replace(path, old / f"{path.name}.{len(os.listdir(old))}")
                try:
                    os.replace(tmp, path)
                    break
                except OSError as err:
                    if err.errno not in (errno.EEXIST, errno.ENOTEMPTY):
                        raise
                time.sleep(random.uniform(0, 0.001 * 2 ** min(attempt, 6)))   # back off, out of step
            else:
                raise InputError(f"--out {path}: other processes keep publishing into it; run one at a time")
        finally:
            shutil.rmtree(old, ignore_errors=True)
    except OutputError as err:                  # name the file as the user will look for it
        shutil.rmtree(tmp, ignore_errors=True)
        raise OutputError(str(err).replace(str(tmp), str(path))) from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
