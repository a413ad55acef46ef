"""The counter-based generator: its C and Python twins agree to the bit, and its deviates are normal."""

import math

import numpy as np
import pytest
from auvdepth.codegen import noise
from auvdepth.codegen.env_library import compiled_env

pytestmark = pytest.mark.compiles          # compiles the environment library


@pytest.fixture(scope="module")
def env_lib(vehicle):
    return compiled_env(vehicle, "backstepping-ndo")


def test_c_and_python_draw_the_same_bits(env_lib):
    cases = [(0, 0, 0), (1, 0, 3), (2**40 + 7, 999, 13), (12345, 2**31, 10)]
    for seed, run, stream in cases:
        key = noise.stream_key(seed, run, stream)
        for counter in [*list(range(300)), 2 ** 33 + 5]:
            assert env_lib.normal(seed, run, stream, counter) == noise.normal(key, counter)
            assert env_lib.uniform(seed, run, stream, counter) == noise.uniform(key, counter)


def test_log_unit_is_the_logarithm():
    for s in np.concatenate([np.geomspace(1e-300, 1.0, 500, endpoint=False), [0.5, 0.7071067811865476, 0.999999]]):
        assert abs(noise.log_unit(float(s)) - math.log(s)) <= 4e-16 * max(1.0, abs(math.log(s)))


def test_normal_deviates_have_mean_zero_and_unit_variance():
    n = 20000
    key = noise.stream_key(7, 3, 1)
    z = np.array([noise.normal(key, i) for i in range(n)])
    assert abs(z.mean()) < 4 / math.sqrt(n)                            # 4 sigma of the sample mean
    # sample variance of n normals: sd sqrt(2 / (n - 1)); 4 sigma bounds
    assert abs(z.var(ddof=1) - 1) < 4 * math.sqrt(2 / (n - 1))
    inside = np.mean(np.abs(z) < 1)                                    # P(|Z| < 1) = 0.6827
    assert abs(inside - 0.682689) < 4 * math.sqrt(0.6827 * 0.3173 / n)
    assert abs(np.mean(z**4) - 3) < 0.15                               # normal kurtosis, not a uniform's 1.8


def test_streams_are_independent():
    a = np.array([noise.normal(noise.stream_key(1, 0, 0), i) for i in range(5000)])
    b = np.array([noise.normal(noise.stream_key(1, 0, 1), i) for i in range(5000)])
    c = np.array([noise.normal(noise.stream_key(1, 1, 0), i) for i in range(5000)])
    for u, v in ((a, b), (a, c), (a[1:], a[:-1])):
        assert abs(np.corrcoef(u, v)[0, 1]) < 4 / math.sqrt(5000)
