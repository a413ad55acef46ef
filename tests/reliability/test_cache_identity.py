"""Issue 25 class 12: the cache's check is no longer self-attested.

A library swapped for another controller's, with its manifest re-hashed to match, passes every check of
the cache folder; at load the library itself reports its step function's name and the SHA-256 of the
serialized CasADi function (compiled in as constants), and a mismatch is refused.
"""

import ctypes
import hashlib
import json
import shutil
import subprocess

import pytest
from auvdepth.codegen import embed, env_library, library, loading, simd
from auvdepth.control.closed_loop import closed_loop_step
from auvdepth.errors import BuildError

pytestmark = pytest.mark.compiles


def _fresh(monkeypatch, tmp_path):
    monkeypatch.setenv("AUVDEPTH_BUILD_DIR", str(tmp_path))
    for module, name in ((library, "_COMPILED"), (library, "_LIBRARIES"), (loading, "_LOADED"), (env_library, "_LOADED")):
        monkeypatch.setattr(module, name, {})               # this test's libraries only; restored afterwards


def _swap(victim, donor):
    victim.path.unlink()                                    # a new file: the loaded one stays mapped intact
    shutil.copy(donor.path, victim.path)
    manifest_path = victim.folder / "manifest.json"
    manifest = json.loads(manifest_path.read_text())
    manifest["library_sha256"] = hashlib.sha256(victim.path.read_bytes()).hexdigest()   # re-hashed: self-attested
    manifest_path.write_text(json.dumps(manifest))


def test_a_swapped_closed_loop_library_is_refused(vehicle, tmp_path, monkeypatch):
    _fresh(monkeypatch, tmp_path)
    pid = library.compiled_step(vehicle, "pid")
    ndo = library.compiled_step(vehicle, "backstepping-ndo")
    assert pid.identity.startswith("cl_pid sha256:") and ndo.identity != pid.identity
    _swap(pid.build_result, ndo.build_result)
    library._COMPILED.clear(), library._LIBRARIES.clear(), loading._LOADED.clear()
    with pytest.raises(BuildError, match="reports"):
        library.compiled_step(vehicle, "pid")


def test_both_drivers_report_their_identity(vehicle):
    env = env_library.compiled_env(vehicle, "pid")
    fn = loading.bind(loading.load(env.build_result), "auv_identity", __import__("ctypes").c_char_p, [])
    assert fn().decode().startswith("env_pid sha256:")


def test_the_lane_library_reports_its_identity_and_a_mismatch_is_refused(vehicle, monkeypatch):
    """The fast half of the test below, on the cached library: it reports its step's identity, and a
    library that reports anything else than what was asked for is refused before binding."""
    f = closed_loop_step(vehicle, "pid")
    lanes = library.compiled_step(vehicle, "pid").lanes()
    fn = loading.bind(loading.load(lanes.build_result), "auv_identity", ctypes.c_char_p, [])
    assert fn().decode() == loading.identity("cl_pid_lanes", [f])
    monkeypatch.setattr(simd, "_LANE_LIBRARIES", {})
    monkeypatch.setattr(simd, "identity", lambda name, fns: f"{name} sha256:{'0' * 64}")
    with pytest.raises(BuildError, match="reports"):
        library.compiled_step(vehicle, "pid").lanes()


def test_a_swapped_lane_library_is_refused(vehicle, tmp_path, monkeypatch):
    """The SIMD lane library reports its identity too (issue 25 class 12, left by the last session); a
    library swapped in with a re-hashed manifest is refused (slow: two lane libraries built afresh)."""
    _fresh(monkeypatch, tmp_path)
    monkeypatch.setattr(simd, "_LANE_LIBRARIES", {})
    monkeypatch.setattr(simd, "_SPECS", {})
    pid_f, ndo_f = closed_loop_step(vehicle, "pid"), closed_loop_step(vehicle, "backstepping-ndo")
    pid, ndo = simd.lane_library(pid_f, "k"), simd.lane_library(ndo_f, "k")
    fn = loading.bind(loading.load(pid.build_result), "auv_identity", ctypes.c_char_p, [])
    assert fn().decode() == loading.identity("cl_pid_lanes", [pid_f]) != loading.identity("cl_pid_lanes", [ndo_f])
    _swap(pid.build_result, ndo.build_result)
    simd._LANE_LIBRARIES.clear(), loading._LOADED.clear()
    with pytest.raises(BuildError, match="reports"):
        simd.lane_library(pid_f, "k")


def _compile_export(folder, tmp_path):
    lib = tmp_path / f"{folder.name}.so"
    return subprocess.run(["cc", "-std=c99", "-O1", "-shared", "-fPIC", "-o", str(lib), "auvdepth_controller.c", "-lm"],
                          cwd=folder, capture_output=True, text=True), lib


def test_the_exported_controller_reports_its_identity_and_refuses_a_mixed_set(vehicle, tmp_path):
    """The exported C99 controller reports what it was generated from (auvdepth_identity()), and a header or
    generated .inc of another export beside its .c does not compile (a one-line #error)."""
    a, b = tmp_path / "a", tmp_path / "b"
    embed.export_controller(vehicle, a, "backstepping-ndo")
    embed.export_controller(vehicle, b, "backstepping")
    built, lib = _compile_export(a, tmp_path)
    assert built.returncode == 0, built.stderr
    fn = loading.bind(ctypes.CDLL(str(lib)), "auvdepth_identity", ctypes.c_char_p, [])
    expected = loading.identity("backstepping-ndo", [embed.controller_function(vehicle, "backstepping-ndo"),
                                                     embed.init_function()])
    assert fn().decode() == expected
    for name in ("auvdepth_controller.h", "auvdepth_ctrl.inc"):
        mixed = tmp_path / f"mixed-{name}"
        shutil.copytree(a, mixed)
        shutil.copy(b / name, mixed / name)
        built, _ = _compile_export(mixed, tmp_path)
        assert built.returncode != 0 and "another export" in built.stderr, (name, built.stderr[-500:])
