"""Issue 25 class 12: the cache's check is no longer self-attested.

A library swapped for another controller's, with its manifest re-hashed to match, passes every check of
the cache folder; at load the library itself reports its step function's name and the SHA-256 of the
serialized CasADi function (compiled in as constants), and a mismatch is refused.
"""

import hashlib
import json
import shutil

import pytest
from auvdepth.codegen import env_library, library, loading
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
