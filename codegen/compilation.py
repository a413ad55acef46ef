"""Generate, build and load compiled CasADi functions, with a content-addressed cache.

Three explicit phases, in the style of acados' code templates and PyBaMM's
ahead-of-time compilation:

1. :func:`generate` writes one C file (plus header) for a :class:`BuildSpec`'s
   CasADi functions and any hand-written extra C sources into a folder;
2. :func:`build` compiles them into ``lib<name>.so`` inside
   ``build_root()/<name>-<key[:16]>/``, where the key is a sha256 over
   everything that changes the binary (:func:`cache_key`);
3. :func:`auvdepth.codegen.loading.load` opens the library with :mod:`ctypes` (once per process).

Each published folder holds the sources, the library, ``build.log`` (compiler
output) and ``manifest.json``. A folder is only trusted if it *validates*
(:func:`validate`): manifest readable, key matches, the library's sha256
equals the manifest's. Builds happen in a temporary sibling folder that is
published with one atomic :func:`os.rename`, so neither an interrupted nor a
concurrent build can leave a broken library under the final name.

The file that is hashed is the file that is loaded (``lib<name>.so``, opened
once); a manifest naming any other file is refused.  Valid libraries in a
read-only root are used; a building folder is locked (``flock`` on ``.lock``),
and unlocked leftovers older than :data:`STALE_SECONDS` are removed at the
next build.
"""

from __future__ import annotations

import dataclasses
import datetime
import errno
import fcntl
import functools
import hashlib
import json
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile

import casadi

from ..errors import BuildError
from ..files import sha256_file
from .compiler import compiler

__all__ = [
    "BuildResult",
    "BuildSpec",
    "build",
    "build_root",
    "cache_key",
    "generate",
    "validate",
]

#: The repository's own build folder (first choice when writable).
_REPO_BUILD_DIR = pathlib.Path(__file__).resolve().parents[1] / "build"
#: Run from a source checkout (editable install or the repository itself): only then is its build/ used.
#: An installed copy (``pip install .``) would otherwise write into site-packages, where
#: ``pip uninstall`` leaves the libraries behind; it uses the user cache folder instead.
_SOURCE_CHECKOUT = (_REPO_BUILD_DIR.parent / "pyproject.toml").is_file()
_MANIFEST = "manifest.json"
_LOG = "build.log"
_LOCK = ".lock"
_PUBLISH_ATTEMPTS = 5
#: Age after which an unlocked ``.tmp-*``, ``.failed-*`` or ``.trash-*`` folder is removed at the next
#: build, s: far longer than any build takes (the largest, nmpc's lanes, in minutes: docs/simd.md).
STALE_SECONDS = 3600
#: How CasADi ends every generated .c and .h file: a file that does not end so was cut short (a full
#: disk or a file size limit: CasADi's writer does not report a failed write).
GENERATED_TRAILER = '} /* extern "C" */\n#endif\n'



@dataclasses.dataclass(frozen=True)
class BuildSpec:
    """What goes into one compiled library.

    Attributes
    ----------
    name : str
        Library and file family name, a C identifier, e.g. ``"closedloop"``.
        Produces ``<name>.c``, ``<name>.h`` and ``lib<name>.so``.
    functions : tuple of casadi.Function
        Functions generated together into the single C file ``<name>.c``
        (``casadi.CodeGenerator`` with ``with_header=True``).
    extra_sources : tuple of (str, str)
        ``(filename, C source text)`` pairs compiled into the same library,
        e.g. a hand-written driver that ``#include "<name>.h"`` and calls the
        generated functions. Filenames must be plain names (no directories).
    extra_key : str
        Any further text that changes the binary (e.g. JSON of baked-in
        vehicle parameters); it only enters the cache key.
    cflags : tuple of str
        Compiler flags; must produce a shared library.
    libs : tuple of str
        Linker arguments placed after the sources.
    generated_cflags : tuple of str
        Flags appended to ``cflags`` for the generated ``<name>.c`` alone, compiled then on its own
        (e.g. :func:`auvdepth.codegen.optimisation.large_function_cflags`' ``-O0`` for a step too large to optimise); empty (the
        default): one compiler call for every source.
    """

    name: str
    functions: tuple
    extra_sources: tuple = ()
    extra_key: str = ""
    cflags: tuple = ("-O3", "-fPIC", "-shared", "-pthread")
    libs: tuple = ("-lm",)
    generated_cflags: tuple = ()

    def __post_init__(self):
        if not self.name.isidentifier():
            raise ValueError(f"BuildSpec.name must be a C identifier, got {self.name!r}")
        for field in ("functions", "extra_sources", "cflags", "libs", "generated_cflags"):
            object.__setattr__(self, field, tuple(getattr(self, field)))
        object.__setattr__(
            self, "extra_sources", tuple((str(n), str(t)) for n, t in self.extra_sources)
        )
        reserved = {f"{self.name}.c", f"{self.name}.h", _MANIFEST, _LOG}
        for fname, _ in self.extra_sources:
            if pathlib.PurePath(fname).name != fname or fname in reserved:
                raise ValueError(f"invalid extra source filename {fname!r}")


@dataclasses.dataclass(frozen=True)
class BuildResult:
    """Outcome of :func:`build`.

    Attributes
    ----------
    path : pathlib.Path
        The shared library ``lib<name>.so``.
    folder : pathlib.Path
        Its published folder ``<build root>/<name>-<key[:16]>/``.
    key : str
        Full sha256 hex digest of the spec (:func:`cache_key`).
    rebuilt : bool
        True if this call ran the compiler.
    reason : str
        Human-readable explanation, e.g. ``"cache hit"`` or
        ``"not built before"``.
    """

    path: pathlib.Path
    folder: pathlib.Path
    key: str
    rebuilt: bool
    reason: str


# --------------------------------------------------------------------------- locations


def _is_writable(path: pathlib.Path) -> bool:
    """Return True if a file can actually be created in ``path``.

    Permission bits are not consulted (root ignores them); we try it.
    """
    try:
        with tempfile.TemporaryFile(dir=path):
            return True
    except OSError:
        return False


def _usable(path: pathlib.Path) -> bool:
    """Create ``path`` if needed and report whether it is writable."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return _is_writable(path)


def _candidate_roots() -> tuple[list[pathlib.Path], bool]:
    """Build roots to look in, in order, and whether the first is the explicit ``AUVDEPTH_BUILD_DIR``."""
    explicit = os.environ.get("AUVDEPTH_BUILD_DIR")
    if explicit:
        return [pathlib.Path(explicit).expanduser()], True
    cache_home = os.environ.get("XDG_CACHE_HOME") or pathlib.Path.home() / ".cache"
    repo = [_REPO_BUILD_DIR] if _SOURCE_CHECKOUT else []          # an installed copy never uses site-packages
    return [*repo, pathlib.Path(cache_home).expanduser() / "auvdepth"], False


def build_root() -> pathlib.Path:
    """Return the folder that holds all build folders.

    Returns
    -------
    pathlib.Path
        ``$AUVDEPTH_BUILD_DIR`` if set; otherwise, in a source checkout, the
        repository's ``build/`` folder if it is (or can be made) writable;
        otherwise (an installed copy, or a read-only checkout) the user cache
        folder ``$XDG_CACHE_HOME/auvdepth`` (default ``~/.cache/auvdepth``).

    Raises
    ------
    BuildError
        If ``$AUVDEPTH_BUILD_DIR`` is set but not writable, or no candidate is.

    Notes
    -----
    The fallback from a read-only repository to the cache folder is silent;
    the returned path (and :attr:`BuildResult.folder`) shows which was used.
    """
    (path, *_), explicit = _candidate_roots()
    if explicit:
        if not _usable(path):
            raise BuildError(
                f"build directory {str(path)!r} (from AUVDEPTH_BUILD_DIR) is not writable. "
                "Point AUVDEPTH_BUILD_DIR at a writable folder, or unset it to use "
                "the default (the repository's build/ or ~/.cache/auvdepth)."
            )
        return path
    if _SOURCE_CHECKOUT and _usable(_REPO_BUILD_DIR):
        return _REPO_BUILD_DIR
    cache_home = os.environ.get("XDG_CACHE_HOME") or pathlib.Path.home() / ".cache"
    path = pathlib.Path(cache_home).expanduser() / "auvdepth"
    if not _usable(path):
        raise BuildError(
            f"no writable build directory: neither {str(_REPO_BUILD_DIR)!r} nor "
            f"{str(path)!r} is writable. Set AUVDEPTH_BUILD_DIR to a writable folder."
        )
    return path


# --------------------------------------------------------------------------- phases


def cache_key(spec: BuildSpec) -> str:
    """Hash everything that changes the compiled library.

    Parameters
    ----------
    spec : BuildSpec
        The library to describe.

    Returns
    -------
    str
        sha256 hex digest over the name, each function's ``serialize()``
        string, every extra source's name and text, ``extra_key``, the CasADi
        version, the compiler's resolved path and ``--version`` line, cflags
        and libs.

    Raises
    ------
    BuildError
        If the C compiler cannot be found.
    """
    cc_path, cc_version = compiler()
    h = hashlib.sha256()

    def part(text: str) -> None:
        data = text.encode()
        h.update(len(data).to_bytes(8, "little"))  # length-prefix: no ambiguous joins
        h.update(data)

    part(spec.name)
    for f in spec.functions:
        part(f.serialize())
    for fname, text in spec.extra_sources:
        part(fname)
        part(text)
    for text in (spec.extra_key, casadi.__version__, cc_path, cc_version):
        part(text)
    part("\0".join(spec.cflags))
    part("\0".join(spec.libs))
    if spec.generated_cflags:                    # only when set: every other library keeps its key
        part("generated_cflags\0" + "\0".join(spec.generated_cflags))
    return h.hexdigest()


def generate(spec: BuildSpec, folder) -> list[pathlib.Path]:
    """Write the C sources of ``spec`` into ``folder``.

    Parameters
    ----------
    spec : BuildSpec
        Functions and extra sources to write.
    folder : path-like
        Existing destination folder.

    Returns
    -------
    list of pathlib.Path
        ``<name>.c``, ``<name>.h``, then the extra sources, in order.
    """
    folder = pathlib.Path(folder)
    cg = casadi.CodeGenerator(f"{spec.name}.c", {"with_header": True})
    for f in spec.functions:
        cg.add(f)
    paths = _write_generated(cg, folder, spec)
    for path in paths:
        if not _ends_as_generated(path):
            raise BuildError(f"could not write the generated C in full ({path.name} was cut short: disk full or "
                             f"a file size limit?); free some space in {folder.parent}, or point "
                             f"AUVDEPTH_BUILD_DIR elsewhere")
    for fname, text in spec.extra_sources:
        (folder / fname).write_text(text)
        paths.append(folder / fname)
    return paths


def _write_generated(cg, folder: pathlib.Path, spec: BuildSpec) -> list[pathlib.Path]:
    """CasADi writes ``<name>.c`` and ``<name>.h`` (a C++ stream: a failed write goes unreported)."""
    cg.generate(str(folder) + os.sep)
    return [folder / f"{spec.name}.c", folder / f"{spec.name}.h"]


def _ends_as_generated(path: pathlib.Path) -> bool:
    """True if ``path`` ends with CasADi's closing lines (see :data:`GENERATED_TRAILER`)."""
    trailer = GENERATED_TRAILER.encode()
    try:
        with open(path, "rb") as handle:
            handle.seek(0, os.SEEK_END)
            size = handle.tell()
            handle.seek(max(0, size - len(trailer)))
            return handle.read() == trailer
    except OSError:
        return False


def validate(folder, key: str | None = None) -> str | None:
    """Check that a build folder holds an intact library.

    Parameters
    ----------
    folder : path-like
        A ``<name>-<key16>`` build folder.
    key : str, optional
        Expected full cache key; if given, the manifest's must equal it.

    Returns
    -------
    str or None
        None if the folder validates, else what is wrong (e.g. ``"not built
        before"``, ``"library failed its manifest hash (truncated or foreign
        file)"``).
    """
    folder = pathlib.Path(folder)
    if folder.is_symlink() or (folder.exists() and not folder.is_dir()):
        return "the folder's name is taken by a file or a symbolic link"
    if not folder.is_dir():
        return "not built before"
    try:
        manifest, so = read_manifest(folder)
    except FileNotFoundError:
        return "manifest missing (interrupted or foreign folder)"
    except (OSError, ValueError, KeyError, TypeError) as err:
        return f"manifest unreadable ({type(err).__name__}: {err})"
    if key is not None and manifest["key"] != key:
        return "manifest key does not match the folder's spec"
    if so.is_symlink() or not so.is_file():
        return "library missing"
    if sha256_file(so) != manifest["library_sha256"]:
        return "library failed its manifest hash (truncated or foreign file)"
    return None


def read_manifest(folder: pathlib.Path) -> tuple[dict, pathlib.Path]:
    """The manifest and the one library path it may name: ``folder/lib<name>.so``, the file :func:`load` opens.

    Raises
    ------
    ValueError
        If the manifest names any other file (``../x.so``, a sub-folder, another name).
    """
    manifest = json.loads((folder / _MANIFEST).read_text())
    expected = f"lib{manifest['name']}.so"
    if manifest["library"] != expected or not str(manifest["name"]).isidentifier():
        raise ValueError(f"the manifest names the library {manifest['library']!r}, not {expected!r}")
    str(manifest["library_sha256"]), str(manifest["key"])                  # present (KeyError otherwise)
    return manifest, folder / expected


def _compile(spec: BuildSpec, folder: pathlib.Path, sources, cc_path: str) -> pathlib.Path:
    """Compile ``sources`` in ``folder`` into ``lib<name>.so``; log to ``build.log``."""
    so = folder / f"lib{spec.name}.so"
    c_files = [p.name for p in sources if p.suffix == ".c"]
    commands = []
    if spec.generated_cflags:                          # the generated file alone, with its own flags
        generated, obj = f"{spec.name}.c", f"{spec.name}.o"
        object_flags = [f for f in spec.cflags if f != "-shared"]
        commands.append([cc_path, *object_flags, *spec.generated_cflags, "-I", ".", "-c", "-o", obj, generated])
        c_files = [obj if name == generated else name for name in c_files]
    commands.append([cc_path, *spec.cflags, "-I", ".", "-o", so.name, *c_files, *spec.libs])
    log_text = ""
    for cmd in commands:
        try:
            proc = subprocess.run(cmd, cwd=folder, capture_output=True, text=True, check=False)
            output, ok = proc.stdout + proc.stderr, proc.returncode == 0
            status = f"exit code {proc.returncode}"
        except OSError as err:
            output, ok, status = str(err), False, "could not start"
        log_text += "$ " + " ".join(cmd) + "\n" + output + f"\n[{status}]\n"
        if not ok:
            break
    ok = ok and so.is_file()
    log = folder / _LOG
    log.write_text(log_text)
    if not ok:
        failed = folder.with_name(folder.name.replace(".tmp-", ".failed-", 1))
        os.rename(folder, failed)
        if any(m in output for m in ("No space left on device", "File size limit exceeded", "Disk quota")):
            raise BuildError(f"compiling {spec.name!r} failed: the compiler could not write its output (disk "
                             f"full or a file size limit); free some space in {str(folder.parent)!r} "
                             f"(log: {failed / _LOG})")
        raise BuildError(f"compiling {spec.name!r} failed ({status}); the compiler's messages are in "
                         f"{failed / _LOG}")
    return so


def _write_manifest(spec, folder, key, so, sources, cc: tuple[str, str]) -> None:
    cc_path, cc_version = cc
    manifest = {
        "name": spec.name,
        "key": key,
        "casadi_version": casadi.__version__,
        "compiler": {"path": cc_path, "version": cc_version},
        "cflags": list(spec.cflags),
        "generated_cflags": list(spec.generated_cflags),
        "libs": list(spec.libs),
        "functions": [f.name() for f in spec.functions],
        "sources": [p.name for p in sources],
        "library": so.name,
        "library_sha256": sha256_file(so),
        "created": datetime.datetime.now(datetime.UTC).isoformat(),
        "extra_key": spec.extra_key,
    }
    with open(folder / _MANIFEST, "w") as handle:            # a short write raises (never a partial manifest)
        handle.write(json.dumps(manifest, indent=2) + "\n")
        handle.flush()
        os.fsync(handle.fileno())


def _discard(folder: pathlib.Path) -> None:
    """Move ``folder`` aside atomically, then delete it (no-op if it vanished)."""
    trash = folder.with_name(f".trash-{folder.name}-{os.getpid()}-{os.urandom(4).hex()}")
    try:
        os.rename(folder, trash)
    except FileNotFoundError:
        return
    if trash.is_symlink() or not trash.is_dir():          # a file or a link squatting the name
        trash.unlink(missing_ok=True)
    else:
        shutil.rmtree(trash, ignore_errors=True)


def _lock_folder(folder: pathlib.Path):
    """Hold an exclusive lock on ``folder/.lock`` while building in it (see :func:`_clean_stale`)."""
    handle = open(folder / _LOCK, "w")          # noqa: SIM115 -- the caller holds the lock past this function
    fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    return handle


def _clean_stale(root: pathlib.Path) -> None:
    """Remove ``.tmp-*``, ``.failed-*`` and ``.trash-*`` folders older than :data:`STALE_SECONDS` and unlocked.

    A killed build (SIGKILL, a power cut) leaves its ``.tmp-*`` folder; a failed compile keeps its
    ``.failed-*`` folder for the log.  A folder whose lock is held belongs to a build still running.
    """
    now = datetime.datetime.now().timestamp()
    try:
        entries = list(os.scandir(root))
    except OSError:
        return
    for entry in entries:
        if not entry.name.startswith((".tmp-", ".failed-", ".trash-")):
            continue
        try:
            if entry.is_symlink() or not entry.is_dir() or now - entry.stat().st_mtime < STALE_SECONDS:
                continue
            with open(os.path.join(entry.path, _LOCK), "a") as handle:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)      # raises if a live build holds it
        except OSError:
            continue
        shutil.rmtree(entry.path, ignore_errors=True)


def build(spec: BuildSpec, root=None, force: bool = False, label: str | None = None) -> BuildResult:
    """Return a valid compiled library for ``spec``, compiling only if needed.

    Parameters
    ----------
    spec : BuildSpec
        What to build.
    root, force : path-like, optional; bool
        Build root (default :func:`build_root`); rebuild and replace even if a valid cached library exists.
    label : str, optional
        What is built (``"cl_backstepping_ndo for AUV2000"``), for the line on stderr while it compiles.

    Returns
    -------
    BuildResult
        Path of the library and why it was (not) rebuilt.

    Raises
    ------
    BuildError
        If the compiler is missing, the build root is not writable, or the
        compile fails (the message names the log; the failed folder is kept
        as ``.failed-<name>-<key16>-...`` and never published).

    Notes
    -----
    The folder is compiled as ``.tmp-<name>-<key16>-<pid>-<random>`` and
    published with :func:`os.rename`. If another process published first and
    its folder validates, that one is used and ours deleted; a folder that
    does not validate is moved aside (``.trash-...``) and replaced. The
    published library is never written in place, so processes that already
    loaded it are unaffected.
    """
    key = cache_key(spec)
    tag = f"{spec.name}-{key[:16]}"
    if root is None and not force:                 # a valid library in any root will do, writable or not
        for candidate in _candidate_roots()[0]:
            if validate(candidate / tag, key) is None:
                return BuildResult(candidate / tag / f"lib{spec.name}.so", candidate / tag, key, False, "cache hit")
    root = pathlib.Path(root) if root is not None else build_root()
    final = root / tag
    result = functools.partial(BuildResult, final / f"lib{spec.name}.so", final, key)
    problem = validate(final, key)
    if problem is None and not force:
        return result(False, "cache hit")
    reason = "forced rebuild (force=True)" if force else problem
    if problem not in (None, "not built before"):
        reason += ": rebuilt"
    cc = compiler()
    # every compile takes seconds: say why the command pauses (issue 26: the lane library too)
    print(f"auvdepth: compiling {label or spec.name} "
          f"({'not built before with these settings' if problem == 'not built before' else reason})...",
          file=sys.stderr, flush=True)
    try:
        return _build_in(spec, root, _Target(final=final, key=key, tag=tag, reason=reason, result=result),
                         force, cc)
    except OSError as err:                         # a full disk, a file size limit, a vanished folder
        raise BuildError(f"cannot write the build of {spec.name!r} in {str(root)!r}: "
                         f"{err.strerror or err}; free some space there, or point AUVDEPTH_BUILD_DIR "
                         f"at another folder") from None


@dataclasses.dataclass(frozen=True)
class _Target:
    """Where one build is published and what it reports (see :func:`build`)."""

    final: pathlib.Path
    """The published folder, ``root/<name>-<key16>``."""
    key: str
    """The cache key."""
    tag: str
    """``<name>-<key16>``, the folder's name."""
    reason: str
    """Why it is (re)built."""
    result: functools.partial
    """``result(rebuilt, reason)``: the :class:`BuildResult` of this library."""


def _build_in(spec, root, target: _Target, force: bool, cc: tuple[str, str]) -> BuildResult:
    """Generate, compile and publish in a locked ``.tmp-*`` folder of ``root`` (see :func:`build`)."""
    final, key, tag, reason, result = target.final, target.key, target.tag, target.reason, target.result
    try:
        root.mkdir(parents=True, exist_ok=True)
        tmp = pathlib.Path(tempfile.mkdtemp(prefix=f".tmp-{tag}-{os.getpid()}-", dir=root))
    except OSError as err:
        raise BuildError(f"cannot create a build folder in {str(root)!r}: {err}") from err
    lock = None
    try:
        lock = _lock_folder(tmp)
        _clean_stale(root)
        sources = generate(spec, tmp)
        so = _compile(spec, tmp, sources, cc[0])  # renames tmp to .failed-* on error
        _write_manifest(spec, tmp, key, so, sources, cc)
        for _ in range(_PUBLISH_ATTEMPTS):
            try:
                os.rename(tmp, final)
                return result(True, reason)
            except OSError as err:
                if err.errno not in (errno.EEXIST, errno.ENOTEMPTY, errno.ENOTDIR, errno.EISDIR):
                    raise
            if not force and validate(final, key) is None:
                shutil.rmtree(tmp, ignore_errors=True)
                return result(True, reason + "; another process published the same "
                              "library first, using its copy")
            _discard(final)  # invalid, a squatting file or link (or force): move it aside, then retry
            force = False  # replace at most once; afterwards defer to a valid copy
        raise BuildError(f"could not publish {final} (concurrent builds kept replacing it)")
    except BaseException:
        if tmp.exists():  # interrupted or failed before publishing: never leave .tmp-*
            shutil.rmtree(tmp, ignore_errors=True)
        raise
    finally:
        if lock is not None:
            lock.close()
