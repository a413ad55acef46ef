"""Files: the output-folder check, the one TOML reader, atomic writes and file hashes."""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import pathlib
import shutil
import tempfile
import tomllib

import numpy as np

from .errors import InputError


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
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise error(f"{path}: {what} not found") from None
    except (OSError, UnicodeDecodeError) as err:
        raise error(f"{path}: cannot read the {what} ({err})") from None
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
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def atomic_write_text(path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_writer`)."""
    with atomic_writer(path) as handle:
        handle.write(text)


def atomic_savetxt(path, data, header: str, comments: str = "") -> None:
    """``numpy.savetxt`` as CSV (``%.10g``), written atomically (see :func:`atomic_writer`).

    Parameters
    ----------
    path : str or pathlib.Path
    data : array_like
    header : str
        The column line.
    comments : str
        Prefix of the header lines.
    """
    with atomic_writer(path) as handle:
        np.savetxt(handle, data, delimiter=",", header=header, comments=comments, fmt="%.10g")


def sha256_file(path) -> str:
    """SHA-256 hex digest of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for chunk in iter(lambda: handle.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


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
            for _ in range(3):              # another process may publish its set between the two renames
                with contextlib.suppress(FileNotFoundError):       # gone already: another one moved it
                    os.replace(path, old / f"{path.name}.{len(os.listdir(old))}")
                try:
                    os.replace(tmp, path)
                    break
                except OSError as err:
                    if err.errno not in (errno.EEXIST, errno.ENOTEMPTY):
                        raise
            else:
                raise InputError(f"--out {path}: other processes keep publishing into it; run one at a time")
        finally:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
