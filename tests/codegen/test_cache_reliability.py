"""Issue 14: the build cache loads exactly what it checked, survives squatters, stale folders,
read-only roots and full disks."""

import ctypes
import importlib.util
import json
import os
import pathlib
import shutil
import time

import pytest
from auvdepth.codegen import compilation as B
from auvdepth.codegen import loading
from auvdepth.errors import BuildError

pytestmark = pytest.mark.compiles          # compiles C (generated code or the C driver)

_spec = importlib.util.spec_from_file_location("_auvdepth_toy2", pathlib.Path(__file__).with_name("_toy.py"))
toy = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(toy)


@pytest.fixture
def root(tmp_path, monkeypatch):
    monkeypatch.setenv("AUVDEPTH_BUILD_DIR", str(tmp_path))
    return tmp_path


def _foreign_library(tmp_path):
    """A different, valid shared library (another toy) to plant in the cache."""
    other = tmp_path / "other.c"
    other.write_text("double toy_sum(double a) { return 12345.0 + 0.0 * a; }\n")
    so = tmp_path / "other.so"
    assert os.system(f"cc -shared -fPIC -o {so} {other}") == 0
    return so


def test_manifest_pointing_elsewhere_is_refused_and_rebuilt(root, tmp_path):
    """A doctored manifest naming ../x.so (hashed: a match) and a foreign lib<name>.so (loaded) must not
    be a cache hit."""
    first = B.build(toy.toy_spec())
    folder = first.folder
    foreign = _foreign_library(tmp_path)
    shutil.copy(first.path, root / "x.so")                              # the file the manifest will vouch for
    shutil.copy(foreign, first.path)                                    # the file that would be loaded
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["library"] = "../x.so"
    (folder / "manifest.json").write_text(json.dumps(manifest))
    assert B.validate(folder, first.key) is not None
    again = B.build(toy.toy_spec())
    assert again.rebuilt
    fn = loading.bind(loading.load(again), "toy_sum", ctypes.c_double, [ctypes.c_double])
    assert fn(0.5) != 12345.0


def test_load_checks_the_hash_of_the_file_it_opens(root, tmp_path):
    first = B.build(toy.toy_spec())
    loading._LOADED.clear()
    shutil.copy(_foreign_library(tmp_path), first.path)                 # swapped after validation
    with pytest.raises(BuildError, match="hash"):
        loading.load(first)


@pytest.mark.parametrize("kind", ["file", "symlink-to-file", "symlink-to-dir"])
def test_cache_folder_name_taken_is_rebuilt(root, tmp_path, kind):
    key = B.cache_key(toy.toy_spec())
    final = root / f"{toy.NAME}-{key[:16]}"
    target = tmp_path / "elsewhere"
    if kind == "file":
        final.write_text("squatter")
    elif kind == "symlink-to-file":
        target.write_text("x")
        final.symlink_to(target)
    else:
        target.mkdir()
        final.symlink_to(target)
    result = B.build(toy.toy_spec())
    assert result.rebuilt and final.is_dir() and not final.is_symlink()
    assert B.validate(final, key) is None


def test_stale_build_folders_are_cleaned(root):
    old = time.time() - 2 * B.STALE_SECONDS
    stale_tmp = root / ".tmp-toylib-0000-1-abc"
    stale_failed = root / ".failed-toylib-0000-1-abc"
    fresh_tmp = root / ".tmp-toylib-0000-2-def"
    for d in (stale_tmp, stale_failed, fresh_tmp):
        d.mkdir()
        (d / "x.c").write_text("int x;")
    for d in (stale_tmp, stale_failed):
        os.utime(d, (old, old))
    locked = root / ".tmp-toylib-0000-3-ghi"                             # old but its builder still runs
    locked.mkdir()
    lock = B._lock_folder(locked)
    os.utime(locked, (old, old))
    try:
        B.build(toy.toy_spec())
        assert not stale_tmp.exists() and not stale_failed.exists()
        assert fresh_tmp.exists() and locked.exists()
    finally:
        lock.close()


def test_read_only_cache_with_valid_libraries_is_used(root, monkeypatch):
    first = B.build(toy.toy_spec())
    monkeypatch.setattr(B, "_is_writable", lambda path: False)
    hit = B.build(toy.toy_spec())
    assert (hit.rebuilt, hit.path) == (False, first.path)


def test_read_only_repo_build_with_valid_libraries_is_used(tmp_path, monkeypatch):
    repo_build = tmp_path / "repo" / "build"
    monkeypatch.delenv("AUVDEPTH_BUILD_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.setattr(B, "_REPO_BUILD_DIR", repo_build)
    first = B.build(toy.toy_spec())
    assert first.folder.parent == repo_build
    monkeypatch.setattr(B, "_is_writable", lambda p: p != repo_build)
    hit = B.build(toy.toy_spec())
    assert (hit.rebuilt, hit.folder) == (False, first.folder)


def test_compile_failure_is_one_line_with_the_log(root):
    spec = B.BuildSpec(name=toy.NAME, functions=(toy.toy_function(),),
                       extra_sources=(("driver.c", "this is not C;\n"),))
    with pytest.raises(BuildError) as info:
        B.build(spec)
    msg = str(info.value)
    assert "\n" not in msg and "build.log" in msg


def test_empty_cc_is_the_default_compiler(root, monkeypatch):
    monkeypatch.setenv("CC", "")
    assert B.build(toy.toy_spec()).path.is_file()


def test_truncated_generated_source_is_a_write_error(root, monkeypatch):
    real = B._write_generated

    def truncating(cg, folder, spec):
        paths = real(cg, folder, spec)
        c = paths[0]
        c.write_bytes(c.read_bytes()[: c.stat().st_size // 2])      # what a full disk does to CasADi's writer
        return paths
    monkeypatch.setattr(B, "_write_generated", truncating)
    with pytest.raises(BuildError) as info:
        B.build(toy.toy_spec())
    assert "cut short" in str(info.value) and "\n" not in str(info.value)
