"""The exported C99 controller replays the *measurements* of an environment run (noisy, delayed, held)."""

import os
import re
import shutil
import subprocess

import numpy as np
import pytest
from auvdepth.codegen import embed, embed_vectors
from auvdepth.model import STATE_NAMES
from auvdepth.scripts.simulation.environment import load_environment
from auvdepth.scripts.studies.design import embed_vectors as recorder

pytestmark = pytest.mark.compiles

CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2")


def test_c_controller_replays_recorded_measurements(vehicle, tmp_path):
    env = load_environment("realistic")
    vec = recorder.record_test_vectors(vehicle, "backstepping-ndo", t_final=20.0, environment=env, seed=3)
    period = env.control["period_s"]
    assert vec.config["dt"] == period and len(vec.t) == round(20.0 / period)
    assert np.allclose(np.diff(vec.t), period)
    q = STATE_NAMES.index("q")
    assert len(np.unique(vec.x[:, q])) > len(vec.t) // 2          # noisy rates, not a smooth state
    files = embed.export_controller(vehicle, tmp_path, "backstepping-ndo", test_vectors=vec)
    assert files
    cc = os.environ.get("CC", "cc")
    assert shutil.which(cc), "no C compiler"
    exe = tmp_path / "auvdepth_controller_test"
    proc = subprocess.run([cc, *CFLAGS, "-o", str(exe), "auvdepth_controller.c", "auvdepth_controller_test.c", "-lm"],
                          cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    run = subprocess.run([str(exe), str(tmp_path / "auvdepth_test_vectors.txt")], capture_output=True, text=True,
                         timeout=60)
    assert run.returncode == 0, run.stdout + run.stderr
    max_rel = float(re.search(r"^max_rel_diff (\S+)$", run.stdout, re.M).group(1))
    assert max_rel < 1e-12
    back = embed_vectors.read_test_vectors(tmp_path / "auvdepth_test_vectors.txt")
    assert np.array_equal(back.x, vec.x)
