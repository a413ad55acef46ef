"""The exported C99 controller replays the *measurements* of an environment run (noisy, delayed, held)."""

import os
import re
import shutil
import subprocess

import numpy as np
import pytest
from auvdepth.codegen import embed, embed_vectors
from auvdepth.control.gains import EMBEDDABLE
from auvdepth.model import STATE_NAMES
from auvdepth.scripts.simulation.environment import load_environment
from auvdepth.scripts.studies.design import embed_vectors as recorder

pytestmark = pytest.mark.compiles

CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2")


def _compile_and_run(tmp_path):
    cc = os.environ.get("CC", "cc")
    assert shutil.which(cc), "no C compiler"
    exe = tmp_path / "auvdepth_controller_test"
    proc = subprocess.run([cc, *CFLAGS, "-o", str(exe), "auvdepth_controller.c", "auvdepth_controller_test.c", "-lm"],
                          cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    run = subprocess.run([str(exe), str(tmp_path / "auvdepth_test_vectors.txt")], capture_output=True, text=True,
                         timeout=60)
    return run


@pytest.mark.parametrize("controller", EMBEDDABLE)
@pytest.mark.parametrize("env_name,estimator", [("realistic", None), ("realistic", "none"),
                                                ("realistic-no-dvl", None)])
def test_c_estimator_and_law_replay_the_recorded_sensor_stream(vehicle, tmp_path, controller, env_name, estimator):
    """Every exportable law x {realistic, realistic-no-dvl} (with the default estimator, and raw): the C
    estimator + law + NDO fed the recorded readings give the Python run's outputs within 1e-12."""
    env = load_environment(env_name)
    vec = recorder.record_test_vectors(vehicle, controller, t_final=20.0, environment=env, seed=1,
                                       estimator=estimator)
    est = recorder.embedded_estimator(vehicle, env, estimator)
    assert (vec.readings is not None) == (est is not None) == (estimator is None)
    period = env.control["period_s"]
    assert vec.config["dt"] == period and len(vec.t) == round(20.0 / period)
    assert np.allclose(np.diff(vec.t), period)
    if est is not None:
        fresh_dvl, fresh_imu = vec.readings[:, -1], vec.readings[:, -2]
        assert (fresh_dvl.sum() == 0) == (env_name == "realistic-no-dvl")   # no DVL: never a ping
        assert fresh_dvl.sum() < len(vec.t) / 4 - 1 or env_name == "realistic-no-dvl"   # 5 Hz, some lost
        assert np.all(fresh_imu == 1.0)                                      # 100 Hz: every period
    q = STATE_NAMES.index("q")
    assert len(np.unique(vec.x[:, q])) > len(vec.t) // 2          # noisy rates, not a smooth state
    files = embed.export_controller(vehicle, tmp_path, controller, test_vectors=vec, estimator=est)
    assert files
    run = _compile_and_run(tmp_path)
    assert run.returncode == 0, run.stdout + run.stderr
    max_rel = float(re.search(r"^max_rel_diff (\S+)$", run.stdout, re.M).group(1))
    assert max_rel < 1e-12
    assert ("q_hat" in run.stdout) == (est is not None)
    back = embed_vectors.read_test_vectors(tmp_path / "auvdepth_test_vectors.txt")
    assert np.array_equal(back.x, vec.x)
    assert back.readings is None if vec.readings is None else np.array_equal(back.readings, vec.readings)
