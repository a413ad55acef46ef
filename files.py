"""Files: the output-folder check, the one TOML reader, atomic writes and file hashes."""

from __future__ import annotations

import contextlib
import ctypes
import errno
import hashlib
import json
import math
import os
import pathlib
import random
import re
import shutil
import stat
import tempfile
import time
import tomllib

import numpy as np

from .errors import InputError, OutputError

#: Largest input file (vehicle, reference, bounds) read, bytes: real ones are a few KiB, and a cap
#: keeps ``--vehicle /dev/zero`` from filling the memory.
MAX_INPUT_BYTES = 1 << 20


#: Largest table read back (a saved run's CSV, a Monte Carlo table, a sweep chunk), bytes: a
#: 300 s run at dt = 0.01 s is ~20 MiB of CSV.
MAX_TABLE_BYTES = 256 << 20
#: Deepest nesting of arrays and inline tables in a TOML input: the files of this package nest 2
#: deep; the cap keeps a crafted file from exhausting the parser's recursion.
MAX_TOML_DEPTH = 32


class NotRegularFile(OSError):
    """The input is a FIFO, a device, a folder or a socket: refused before any byte is read."""


_KINDS = ((stat.S_ISFIFO, "FIFO (named pipe)"), (stat.S_ISCHR, "character device"), (stat.S_ISBLK, "block device"),
          (stat.S_ISDIR, "folder"), (stat.S_ISSOCK, "socket"))


def open_regular(path, limit: int | None = MAX_INPUT_BYTES):
    """Open a regular file for reading (binary), refusing anything else before reading a byte.

    The open does not block (``O_NONBLOCK``: a FIFO with no writer would otherwise wait forever);
    the file's kind and size come from ``fstat`` of the opened descriptor, so a file swapped in
    between a check and the open cannot slip through.

    Raises
    ------
    NotRegularFile
        For a FIFO, a device, a folder, a socket.
    ValueError
        If ``limit`` is given and the file is larger.
    OSError
        As :func:`os.open` does (FileNotFoundError, PermissionError, ...).
    """
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = next((k for test, k in _KINDS if test(st.st_mode)), "special file")
            raise NotRegularFile(errno.EINVAL, f"a {kind}, not a regular file", str(path))
        if limit is not None and st.st_size > limit:
            raise ValueError(f"{path}: larger than {limit} bytes")
        os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def read_capped(path, limit: int = MAX_INPUT_BYTES) -> str:
    """Read a regular UTF-8 text file of at most ``limit`` bytes (see :func:`open_regular`).

    Raises
    ------
    ValueError
        If the file holds more than ``limit`` bytes (only ``limit + 1`` are read).
    NotRegularFile, OSError, UnicodeDecodeError
        As :func:`open_regular` and decoding do.
    """
    with open_regular(path, limit) as handle:
        data = handle.read(limit + 1)          # the file may grow after fstat
    if len(data) > limit:
        raise ValueError(f"{path}: larger than {limit} bytes")
    return data.decode("utf-8")


def read_input(path, what: str, error=InputError, limit: int = MAX_INPUT_BYTES, hint: str = "") -> str:
    """The text of an input file; every way reading it can fail is one ``error`` line naming the file.

    Parameters
    ----------
    path : str or pathlib.Path
    what : str
        What the file is, for messages (e.g. ``"reference file"``).
    error : type
        Exception class to raise (an :class:`auvdepth.errors.AuvdepthError`).
    limit : int
        Largest size read, bytes.
    hint : str
        Appended to the "not found" message (e.g. which option names the file).
    """
    try:
        return read_capped(path, limit)
    except FileNotFoundError:
        raise error(f"{path}: {what} not found{hint}") from None
    except NotRegularFile as err:
        raise error(f"{path}: the {what} is {err.strerror}; give the path of a file") from None
    except (OSError, UnicodeDecodeError) as err:
        why = err.strerror if isinstance(err, OSError) and err.strerror else err
        raise error(f"{path}: cannot read the {what} ({why})") from None
    except ValueError:
        raise error(f"{path}: the {what} is too large (over {limit // 1024} KiB)") from None


#: Strings and comments of a TOML text (their brackets do not nest).
_TOML_OPAQUE = re.compile(r'"""(?:\\.|[^\\])*?"""' r"|'''.*?'''" r'|"(?:\\.|[^"\\\n])*"' r"|'[^'\n]*'" r"|#[^\n]*",
                          re.DOTALL)


def toml_depth(text: str) -> int:
    """Deepest nesting of ``[`` / ``{`` in a TOML text, outside strings and comments (an upper bound:
    a table header ``[[a]]`` counts 2)."""
    depth = deepest = 0
    for m in re.finditer(r"[\[\]{}]", _TOML_OPAQUE.sub("", text)):
        depth = depth + 1 if m.group() in "[{" else max(depth - 1, 0)
        deepest = max(deepest, depth)
    return deepest


def parse_toml(text: str, where, error=InputError) -> dict:
    """Parse TOML text: the one parser of every TOML input (syntax errors and deep nesting are one line)."""
    if toml_depth(text) > MAX_TOML_DEPTH:
        raise error(f"{where}: arrays or tables nested deeper than {MAX_TOML_DEPTH} levels; the files of "
                    f"auvdepth nest at most 2 deep")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise error(f"{where}: TOML syntax error: {err}") from None
    except RecursionError:                               # nesting the scan above missed: still one line
        raise error(f"{where}: arrays or tables nested too deep") from None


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
    return parse_toml(read_input(path, what, error), path, error)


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
        os.fchmod(fd, 0o666 & ~_umask())           # mkstemp's 0600 -> what open() would give (0644 at umask 022)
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
    backup = pathlib.Path(tempfile.mkdtemp(prefix=".replaced-", dir=stage))
    items = [item for item in sorted(stage.iterdir()) if item != backup]
    for item in items:                          # the old files kept (hard links) until the set is in
        if (out / item.name).is_file():
            os.link(out / item.name, backup / item.name)
    done = []
    try:
        for item in items:
            os.replace(item, out / item.name)
            done.append(item.name)
    except BaseException:                       # interrupted halfway: the old set back, never a mix
        for name in done:
            with contextlib.suppress(OSError):
                if (backup / name).exists():
                    os.replace(backup / name, out / name)
                else:
                    os.unlink(out / name)
        raise




def atomic_write_text(path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_writer`)."""
    with atomic_writer(path) as handle:
        handle.write(text)


def finite_json(obj):
    """``obj`` with every non-finite float (nan, inf) as None, so that it is valid JSON (RFC 8259 has no NaN).

    Dicts, lists and tuples are walked; numpy scalars become Python numbers.  A summary of a study whose
    metrics' window is empty holds nan where a reader expects a number or null: null it is.
    """
    if isinstance(obj, dict):
        return {k: finite_json(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [finite_json(v) for v in obj]
    if isinstance(obj, float | np.floating):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def atomic_write_json(path, obj, indent: int = 2, **dumps) -> None:
    """Write ``obj`` as JSON (``json.dumps(obj, indent=indent, **dumps)`` and a newline) to ``path`` atomically.

    The one writer of the package's JSON outputs (results, studies, records, summaries): each keeps its
    own indent and ``default``, so their bytes are what they were.
    """
    atomic_write_text(path, json.dumps(obj, indent=indent, **dumps) + "\n")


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
#: ``renameat2`` flag: swap two paths atomically (Linux 3.15+, most local file systems).
_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a, b) -> None:
    """Swap the paths ``a`` and ``b`` in one system call (``renameat2(RENAME_EXCHANGE)``).

    Raises
    ------
    OSError
        ENOSYS if the C library has no renameat2, EINVAL if the file system cannot exchange.
    """
    func = getattr(ctypes.CDLL(None, use_errno=True), "renameat2", None)
    if func is None:
        raise OSError(errno.ENOSYS, "renameat2 is not available")
    if func(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) != 0:
        err = ctypes.get_errno()
        raise OSError(err, os.strerror(err), str(a), None, str(b))


def _swap_in(tmp: pathlib.Path, path: pathlib.Path, parent: pathlib.Path) -> None:
    """Put the folder ``tmp`` at ``path`` so that ``path`` holds the old set or the new one at every instant.

    With an existing ``path``, one ``renameat2(RENAME_EXCHANGE)`` swaps them (``tmp`` then holds the old
    set and is removed by the caller).  Where the file system cannot exchange, the old folder is moved
    aside and the new one renamed in; an interrupt between the two puts the old one back.  A missing
    ``path`` is one :func:`os.rename`.
    """
    for attempt in range(PUBLISH_ATTEMPTS):    # another process may publish into the same folder meanwhile
        try:
            if path.is_dir():
                try:
                    _exchange(tmp, path)
                    return
                except OSError as err:
                    if err.errno not in (errno.ENOSYS, errno.EINVAL, errno.EPERM, errno.ENOTSUP):
                        raise
                _two_renames(tmp, path, parent)
            else:
                os.rename(tmp, path)
            return
        except OSError as err:
            if err.errno not in (errno.EEXIST, errno.ENOTEMPTY, errno.ENOENT):
                raise
        time.sleep(random.uniform(0, 0.001 * 2 ** min(attempt, 6)))     # back off, out of step
    raise InputError(f"--out {path}: other processes keep publishing into it; run one at a time")


def _two_renames(tmp: pathlib.Path, path: pathlib.Path, parent: pathlib.Path) -> None:
    """The fallback of :func:`_swap_in`: old aside, new in; on any exception in between, old back."""
    old = parent / f".{path.name}.old-{os.getpid()}-{random.randrange(1 << 30)}"
    os.rename(path, old)
    try:
        os.rename(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.rename(old, path)
        raise
    os.rename(old, tmp)                         # the caller removes tmp: now the old set


@contextlib.contextmanager
def publish_folder(path, owned=lambda name: True):
    """Write a set of files into a temporary folder beside ``path``; on success it replaces ``path`` whole.

    Parameters
    ----------
    path : str or pathlib.Path
        The folder the set is published as (``--out``).  A previous set there is replaced as a
        whole, never mixed with the new one, and at every instant ``path`` holds the old set or the
        new one (:func:`_swap_in`): an interrupted or failing run leaves the old set (or nothing).
        A symbolic link is followed: the set is published in the folder it points to, and the link
        stays (``figures --out LINK`` replaces the set the link shows).
    owned : callable
        ``owned(file_name)`` is True for the files a previous set may hold.  A folder holding
        anything else is refused (so that ``--out .`` never deletes unrelated files).

    Yields
    ------
    pathlib.Path
        The temporary folder to write into.

    Raises
    ------
    InputError
        Before any work: if ``path`` is a file, holds files that are not part of a set, or it or
        its parent is not writable.
    """
    path = pathlib.Path(os.path.realpath(path)) if pathlib.Path(path).is_symlink() else pathlib.Path(path)
    _check_publishable(path, owned)
    parent = output_folder(path.resolve().parent)
    try:
        tmp = pathlib.Path(tempfile.mkdtemp(prefix=f".{path.name}.tmp-", dir=parent))
    except OSError as err:                      # e.g. /proc: writable by the mode bits, but takes no folder
        raise InputError(f"--out {path}: cannot create a folder in {parent} ({err.strerror or err}); "
                         f"choose another --out") from None
    try:
        yield tmp
        os.chmod(tmp, 0o777 & ~_umask())
        _swap_in(tmp, path, parent)
    except OutputError as err:                  # name the file as the user will look for it
        raise OutputError(str(err).replace(str(tmp), str(path))) from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)  # the new set if not published, else the old one


def _check_publishable(path: pathlib.Path, owned) -> None:
    if path.exists() and not path.is_dir():
        raise InputError(f"--out {path} exists and is not a folder; choose a folder name (it is created if missing)")
    if path.is_dir() and not os.access(path, os.W_OK | os.X_OK):
        raise InputError(f"--out {path}: the folder is not writable; choose another with --out")
    try:
        foreign = sorted(p.name for p in path.iterdir() if not owned(p.name)) if path.is_dir() else []
    except FileNotFoundError:                   # another process is swapping its set in right now
        foreign = []
    if foreign:
        raise InputError(f"--out {path} holds files that are not part of a previous output set "
                         f"({', '.join(foreign[:3])}{', ...' if len(foreign) > 3 else ''}); the set replaces "
                         f"the folder whole, so choose a new or empty folder")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
