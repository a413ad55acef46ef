"""Build cache of auvdepth.codegen.compilation: hits, invalidation, corruption, races, errors."""

import ctypes
import dataclasses
import importlib.util
import json
import os
import pathlib
import subprocess
import sys
import time

import casadi
import pytest
from auvdepth.codegen import compilation as B
from auvdepth.codegen import loading
from auvdepth.codegen import optimisation as O
from auvdepth.errors import BuildError
from numpy.testing import assert_allclose

pytestmark = pytest.mark.compiles          # compiles C (generated code or the C driver)

TOY_PATH = pathlib.Path(__file__).with_name("_toy.py")


def _load_toy():
    spec = importlib.util.spec_from_file_location("_auvdepth_toy", TOY_PATH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


toy = _load_toy()


@pytest.fixture
def root(tmp_path, monkeypatch):
    monkeypatch.setenv("AUVDEPTH_BUILD_DIR", str(tmp_path))
    return tmp_path


def toy_sum(result, a):
    fn = loading.bind(loading.load(result), "toy_sum", ctypes.c_double, [ctypes.c_double])
    return fn(a)


def entries(root, prefix):
    return sorted(p.name for p in root.iterdir() if p.name.startswith(prefix))


def test_second_build_is_a_cache_hit_and_computes(root):
    first = B.build(toy.toy_spec())
    assert first.rebuilt and first.reason == "not built before"
    assert first.folder == root / f"{toy.NAME}-{first.key[:16]}"
    mtime = first.path.stat().st_mtime_ns

    second = B.build(toy.toy_spec())
    assert (second.rebuilt, second.reason) == (False, "cache hit")
    assert second.path == first.path
    assert second.path.stat().st_mtime_ns == mtime
    for name in ("toylib.c", "toylib.h", "driver.c", "build.log", "manifest.json"):
        assert (second.folder / name).is_file(), name
    assert_allclose(toy_sum(second, 0.7), toy.expected_sum(0.7), rtol=1e-12)
    assert loading.load(second) is loading.load(first)  # loaded once per process


def test_changed_extra_key_builds_a_new_folder(root):
    base = B.build(toy.toy_spec(extra_key='{"mass": 1.0}'))
    changed = B.build(toy.toy_spec(extra_key='{"mass": 1.5}'))
    assert changed.rebuilt
    assert changed.key != base.key and changed.folder != base.folder
    assert B.validate(base.folder, base.key) is None  # old one untouched
    forced = B.build(toy.toy_spec(extra_key='{"mass": 1.5}'), force=True)
    assert forced.rebuilt and forced.folder == changed.folder
    assert B.validate(forced.folder, forced.key) is None


@pytest.mark.parametrize(
    "damage, why",
    [("truncated", "manifest hash"), ("foreign", "manifest hash"), ("no-manifest", "manifest missing")],
)
def test_corrupt_library_is_detected_and_rebuilt(root, damage, why):
    first = B.build(toy.toy_spec())  # not loaded: never write a mapped library
    data = first.path.read_bytes()
    if damage == "no-manifest":  # as if a build was interrupted before its manifest
        (first.folder / "manifest.json").unlink()
    else:
        bad = data[: len(data) // 2] if damage == "truncated" else os.urandom(len(data))
        first.path.write_bytes(bad)
        assert B.validate(first.folder, first.key) is not None

    again = B.build(toy.toy_spec())
    assert again.rebuilt
    assert why in again.reason and again.reason.endswith("rebuilt")
    assert B.validate(again.folder, again.key) is None
    assert not entries(root, ".trash-") and not entries(root, ".tmp-")
    assert_allclose(toy_sum(again, -1.3), toy.expected_sum(-1.3), rtol=1e-12)


CHILD = """
import importlib.util, os, pathlib, sys, time
spec = importlib.util.spec_from_file_location("_toy", sys.argv[1])
toy = importlib.util.module_from_spec(spec); spec.loader.exec_module(toy)
from auvdepth.codegen.compilation import build
go = pathlib.Path(sys.argv[2])
while not go.exists():
    time.sleep(0.005)
r = build(toy.toy_spec())
print(r.rebuilt, r.path, r.reason)
"""


def test_two_processes_building_at_once_both_succeed(root):
    go = root.parent / f"go-{root.name}"
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", CHILD, str(TOY_PATH), str(go)],
            env=dict(os.environ), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )
        for _ in range(2)
    ]
    time.sleep(1.0)  # let both import casadi, then release them together
    go.touch()
    outs = [p.communicate(timeout=120) for p in procs]
    for p, (_out, err) in zip(procs, outs, strict=True):
        assert p.returncode == 0, err
    paths = {out.split()[1] for out, _ in outs}
    assert len(paths) == 1
    assert entries(root, toy.NAME) == [pathlib.Path(paths.pop()).parent.name]
    assert not entries(root, ".tmp-") and not entries(root, ".trash-")
    key = B.cache_key(toy.toy_spec())
    assert B.validate(root / f"{toy.NAME}-{key[:16]}", key) is None


def test_missing_compiler(root, monkeypatch):
    monkeypatch.setenv("CC", "no-such-cc-1234")
    with pytest.raises(BuildError) as info:
        B.build(toy.toy_spec())
    assert "no-such-cc-1234" in str(info.value) and "CC" in str(info.value)


def test_compile_error_names_the_log_and_publishes_nothing(root):
    spec = toy.toy_spec(driver="int broken( { return 0; }\n")
    with pytest.raises(BuildError) as info:
        B.build(spec)
    failed = [root / n for n in entries(root, ".failed-")]
    assert len(failed) == 1
    log = failed[0] / "build.log"
    assert log.is_file() and str(log) in str(info.value)
    assert "driver.c" in log.read_text()
    assert not (root / f"{toy.NAME}-{B.cache_key(spec)[:16]}").exists()
    assert not entries(root, toy.NAME) and not entries(root, ".tmp-")


def test_readonly_build_dir_real_permissions(tmp_path, monkeypatch):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        if os.geteuid() == 0 and B._is_writable(ro):
            pytest.skip("running as root: permission bits are not enforced")
        monkeypatch.setenv("AUVDEPTH_BUILD_DIR", str(ro))
        with pytest.raises(BuildError, match="not writable"):
            B.build_root()
    finally:
        ro.chmod(0o755)


def test_readonly_build_dir_simulated(tmp_path, monkeypatch):
    monkeypatch.setenv("AUVDEPTH_BUILD_DIR", str(tmp_path / "ro"))
    monkeypatch.setattr(B, "_is_writable", lambda path: False)
    with pytest.raises(BuildError) as info:
        B.build(toy.toy_spec())
    message = str(info.value)
    assert "not writable" in message and str(tmp_path / "ro") in message
    assert "AUVDEPTH_BUILD_DIR" in message


def test_build_root_falls_back_to_user_cache(tmp_path, monkeypatch):
    repo_build = tmp_path / "repo" / "build"
    monkeypatch.delenv("AUVDEPTH_BUILD_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.setattr(B, "_REPO_BUILD_DIR", repo_build)
    assert B.build_root() == repo_build  # writable repo build/ comes first

    real = B._is_writable
    monkeypatch.setattr(B, "_is_writable", lambda p: p != repo_build and real(p))
    assert B.build_root() == tmp_path / "xdg" / "auvdepth"
    assert (tmp_path / "xdg" / "auvdepth").is_dir()


def test_installed_copy_builds_in_the_user_cache(tmp_path, monkeypatch):
    """``pip install .`` (no pyproject.toml beside the package): the cache goes to $XDG_CACHE_HOME/auvdepth,
    never into site-packages (issue 13); a source checkout keeps its build/."""
    monkeypatch.delenv("AUVDEPTH_BUILD_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert B.build_root() == B._REPO_BUILD_DIR
    monkeypatch.setattr(B, "_SOURCE_CHECKOUT", False)
    assert B.build_root() == tmp_path / "xdg" / "auvdepth"


def test_every_compile_prints_a_notice_and_a_cache_hit_none(tmp_path, capsys):
    """Issue 26: a compile without a label (e.g. the SIMD lane library) still says why the command pauses."""
    spec = toy.toy_spec(extra_key="notice")
    B.build(spec, root=tmp_path)
    err = capsys.readouterr().err
    assert err == f"auvdepth: compiling {spec.name} (not built before with these settings)...\n"
    B.build(spec, root=tmp_path)
    assert capsys.readouterr().err == ""


def test_generated_cflags_compile_the_generated_file_alone_with_the_same_results(root):
    """A step too large to optimise (nmpc's) is compiled at -O0 on its own; the driver keeps -O3."""
    plain = B.build(toy.toy_spec())
    spec = dataclasses.replace(toy.toy_spec(), generated_cflags=("-O0",))
    separate = B.build(spec)
    assert separate.key != plain.key and separate.folder != plain.folder
    log = (separate.folder / "build.log").read_text().splitlines()
    commands = [line for line in log if line.startswith("$ ")]
    assert len(commands) == 2
    assert commands[0].endswith("-O0 -I . -c -o toylib.o toylib.c") and "-O3" in commands[0]
    assert "toylib.o driver.c" in commands[1] and " -O0" not in commands[1]
    assert "-O0" in json.loads((separate.folder / "manifest.json").read_text())["generated_cflags"]
    for a in (0.3, -1.7, 12.25):            # the same IEEE operations: the same doubles
        assert toy_sum(separate, a) == toy_sum(plain, a)


def test_large_function_cflags_choose_O0_above_the_threshold_only():
    x = casadi.SX.sym("x")
    small = casadi.Function("small", [x], [casadi.sin(x) * x])
    assert O.large_function_cflags((small,)) == ()
    y = x
    for k in range(O.LARGE_FUNCTION_INSTRUCTIONS // 2 + 10):    # two instructions a round
        y = y * 1.0000001 + float(k)
    large = casadi.Function("large", [x], [y])
    assert large.n_instructions() > O.LARGE_FUNCTION_INSTRUCTIONS
    assert O.large_function_cflags((small, large)) == ("-O0",)
    assert O.large_function_cflags((casadi.Function("mx", [casadi.MX.sym("m")], [casadi.MX(1)]),)) == ()
