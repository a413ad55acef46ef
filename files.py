"""Output folders: one check for every command that writes files."""

from __future__ import annotations

import os
import pathlib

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
    import tomllib
    path = pathlib.Path(path)
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise error(f"{path}: {what} not found") from None
    except (OSError, UnicodeDecodeError) as err:
        raise error(f"{path}: cannot read the {what} ({err})") from None
    except tomllib.TOMLDecodeError as err:
        raise error(f"{path}: TOML syntax error: {err}") from None
