"""The sensors of an environment run in Python: the twin of ``sense`` in ``codegen/env_driver.c``.

A reading at plant step k of a sensor group (sample period N steps, delay D
steps) is sample i = max(k - D, 0) // N -- for the DVL the last ping at or
before i that was not lost -- and sample i is the true channel at step i N
plus the bias, plus sigma times normal deviate number i of the channel's
stream, rounded to the resolution.  Samples are computed when first read.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ...codegen import noise
from ...codegen.env_library import CHANNEL_GROUP, GROUPS, SENV_OFFSET
from ...control.environment_loop import CHANNELS
from ...control.estimators import N_EPAR, N_XE, estimator_function
from ...model.dynamics import IX

_DVL, _IMU = GROUPS.index("dvl"), GROUPS.index("imu")


def senv_field(S, name, n=None):
    """Field ``name`` of a ``senv`` vector (one value, or ``n``)."""
    o = SENV_OFFSET[name]
    return S[o] if n is None else S[o:o + n]


class Sensors:
    """The measured channels as the controller reads them (the twin of env_driver.c: sense).

    ``S`` is the run's ``senv`` vector (layout :data:`~auvdepth.codegen.env_library.SENV_FIELDS`).
    """

    def __init__(self, S):
        seed, run = int(senv_field(S, "seed")), int(senv_field(S, "run"))
        self.keys = [noise.stream_key(seed, run, c) for c in range(len(CHANNELS))]
        self.key_drop = noise.stream_key(seed, run, noise.STREAM_DROPOUT)
        self.every = [int(v) for v in senv_field(S, "n_sample", 3)]
        self.delay = [int(v) for v in senv_field(S, "n_delay", 3)]
        self.sigma, self.bias = [float(v) for v in senv_field(S, "sigma", 10)], [float(v) for v in senv_field(S, "bias", 10)]
        self.res = [float(v) for v in senv_field(S, "resolution", 10)]
        self.dropout = float(senv_field(S, "dropout"))
        self.last_j, self.last_checked = [-1] * 3, [-1] * 3
        self.history = []                              # true channel values of every step (the C ring buffer)
        self.meas = [0.0] * len(CHANNELS)
        self.mean = [0.0] * len(CHANNELS)
        self.fresh = [0.0] * 3
        self.imu_average = int(senv_field(S, "imu_average"))

    def record(self, x):
        """Keep the true channel values of this plant step."""
        self.history.append([x[IX[c]] for c in CHANNELS])

    def _sample(self, c, i, every):
        v = self.history[i * every][c] + self.bias[c]
        if self.sigma[c] != 0.0:
            v = v + self.sigma[c] * noise.normal(self.keys[c], i)
        if self.res[c] > 0.0:
            v = self.res[c] * math.floor(v / self.res[c] + 0.5)
        return v

    def read(self, k):
        """The channels a controller running at step k reads (samples computed when first read).

        Also sets :attr:`mean` (the IMU channels averaged over their ``imu_average`` newest samples,
        oldest first) and :attr:`fresh` (per group, 1.0 if a new sample arrived, else 0.0).
        """
        for g in range(3):
            j = max(k - self.delay[g], 0) // self.every[g]
            i = j
            self.fresh[g] = 0.0
            if j == self.last_j[g] or (g == _DVL and self.dropout >= 1.0):
                continue
            self.last_j[g] = j
            if g == _DVL and self.dropout > 0.0:
                prev = self.last_checked[g]
                while i > prev and i > 0 and noise.uniform(self.key_drop, i) < self.dropout:
                    i -= 1
                self.last_checked[g] = j
                if i <= prev:
                    continue
            self.fresh[g] = 1.0
            n_avg = self.imu_average if g == _IMU else 1
            i0 = max(i - n_avg + 1, 0)
            for c in range(len(CHANNELS)):
                if CHANNEL_GROUP[c] != g:
                    continue
                self.meas[c] = self._sample(c, i, self.every[g])
                if n_avg <= 1:
                    self.mean[c] = self.meas[c]
                    continue
                total = 0.0
                for ll in range(i0, i + 1):
                    total += self.meas[c] if ll == i else self._sample(c, ll, self.every[g])
                self.mean[c] = total / float(i - i0 + 1)
        return self.meas


def estimate(est: ca.Function, sensors: Sensors, xe, k: int, S) -> tuple:
    """The estimator's call at step k on what ``sensors`` last read: ``(m_hat, xe_next)`` as lists."""
    o = SENV_OFFSET["est"]
    m_hat, xe_next = est.call([ca.DM(sensors.meas), ca.DM(sensors.mean), ca.DM(sensors.fresh), ca.DM(xe),
                               ca.DM(1.0 if k == 0 else 0.0), ca.DM(list(S[o:o + N_EPAR]))])
    return [float(v) for v in np.array(m_hat).ravel()], [float(v) for v in np.array(xe_next).ravel()]


def first_reading(S, x0, estimator: str = "none") -> list:
    """The channels the law reads at step 0 from the initial state ``x0`` (it initialises its NDO on them):
    the readings through the run's estimator."""
    sensors = Sensors(S)
    sensors.record([float(v) for v in x0])
    sensors.read(0)
    return estimate(estimator_function(estimator), sensors, [0.0] * N_XE, 0, S)[0]
