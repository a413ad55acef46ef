"""The load phase of generate -> build -> load: open a built library, checked against its manifest, and bind.

What is loaded is the very file whose bytes were hashed (:func:`_open_checked`), at most once per
process and path.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import os
import pathlib

from ..errors import BuildError
from .compilation import BuildResult, read_manifest

#: Libraries already opened, by resolved path (a shared object is never unloaded).
_LOADED: dict[str, ctypes.CDLL] = {}


def load(result: BuildResult) -> ctypes.CDLL:
    """Open a built library, at most once per process and path.

    Parameters
    ----------
    result : BuildResult
        As returned by :func:`build`.

    Returns
    -------
    ctypes.CDLL
        The library; no argtypes are set (use :func:`bind`).
    """
    path = pathlib.Path(result.path).resolve()
    key = str(path)
    if key not in _LOADED:
        _LOADED[key] = _open_checked(path)
    return _LOADED[key]


def _open_checked(path: pathlib.Path) -> ctypes.CDLL:
    """dlopen the very file whose bytes match the manifest's hash (no swap between check and load).

    The file is opened once; its descriptor is hashed and, where ``/proc/self/fd`` exists, handed
    to dlopen, so what is loaded is what was hashed.  The descriptor stays open (a library is never
    unloaded): glibc recognises an already loaded library by its name, so a name such as
    ``/proc/self/fd/7`` must never come back for another file in this process.
    """
    try:
        manifest, expected = read_manifest(path.parent)
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise BuildError(f"{path.parent}: the build manifest cannot be read ({err}); run `auvdepth regen`") from None
    if expected.resolve() != path:
        raise BuildError(f"{path}: not the library its manifest names; run `auvdepth regen`")
    fd = os.open(path, os.O_RDONLY)
    try:
        digest = hashlib.sha256()
        with os.fdopen(os.dup(fd), "rb") as handle:
            for block in iter(lambda: handle.read(1 << 20), b""):
                digest.update(block)
        if digest.hexdigest() != manifest["library_sha256"]:
            raise BuildError(f"{path}: the library failed its manifest hash when loaded (replaced after the "
                             f"check?); run the command again or `auvdepth regen`")
        by_fd = f"/proc/self/fd/{fd}"
        if not os.path.exists(by_fd):
            os.close(fd)
            return ctypes.CDLL(str(path))
        return ctypes.CDLL(by_fd)
    except BaseException:
        with contextlib.suppress(OSError):
            os.close(fd)
        raise


def bind(lib: ctypes.CDLL, name: str, restype, argtypes):
    """Look up a C function and set its signature (once).

    Parameters
    ----------
    lib : ctypes.CDLL
        Library from :func:`load`.
    name : str
        Exported symbol name.
    restype : ctypes type or None
        Return type.
    argtypes : sequence of ctypes types
        Argument types.

    Returns
    -------
    ctypes function pointer
        ``getattr(lib, name)`` with ``restype`` and ``argtypes`` set.

    Notes
    -----
    ctypes caches the attribute, so every caller shares one function object;
    the signature is set only if it differs from the current one.
    """
    fn = getattr(lib, name)
    argtypes = list(argtypes)
    if fn.restype is not restype or list(fn.argtypes or ()) != argtypes:
        fn.restype, fn.argtypes = restype, argtypes
    return fn


def identity(name: str, functions) -> str:
    """What a library must report it is: its step function's name and the SHA-256 of the serialized
    CasADi functions it was generated from (compiled in as the constant ``AUV_IDENTITY``)."""
    digest = hashlib.sha256()
    for f in functions:
        digest.update(f.serialize().encode())
    return f"{name} sha256:{digest.hexdigest()}"


def check_identity(lib: ctypes.CDLL, expected: str, path) -> None:
    """Refuse a loaded library whose compiled-in identity is not ``expected`` (a library swapped in
    with a re-hashed manifest passes the cache's own checks, not this one).

    Raises
    ------
    BuildError
        One line naming what the library reports and what was asked for.
    """
    try:
        fn = bind(lib, "auv_identity", ctypes.c_char_p, [])
        got = (fn() or b"").decode("ascii", "replace")
    except AttributeError:
        got = "nothing (no auv_identity)"
    if got != expected:
        raise BuildError(f"{path}: the library reports it is {got[:80]}, not {expected[:80]}: the build cache "
                         f"was tampered with or is stale; delete its folder or run `auvdepth regen`")
