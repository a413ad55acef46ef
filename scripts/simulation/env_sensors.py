"""The sensors of an environment run in Python: the twin of ``sense`` in ``codegen/env_driver.c``.

A reading at plant step k of a sensor group (sample period N steps, delay D
steps) is sample i = max(k - D, 0) // N -- for the DVL the last ping at or
before i that was not lost -- and sample i is the true channel at step i N
plus the bias, plus sigma times normal deviate number i of the channel's
stream, rounded to the resolution.  Samples are computed when first read.
"""

from __future__ import annotations

import math

from ...codegen import noise
from ...codegen.env_library import CHANNEL_GROUP, GROUPS, SENV
from ...control.environment_loop import CHANNELS
from ...model.dynamics import IX

_DVL = GROUPS.index("dvl")


class Sensors:
    """The measured channels as the controller reads them (the twin of env_driver.c: sense).

    ``S`` is the run's ``senv`` vector (layout :data:`~auvdepth.codegen.env_library.SENV_FIELDS`).
    """

    def __init__(self, S):
        sv = SENV.view(S)
        seed, run = int(sv.seed), int(sv.run)
        self.keys = [noise.stream_key(seed, run, c) for c in range(len(CHANNELS))]
        self.key_drop = noise.stream_key(seed, run, noise.STREAM_DROPOUT)
        self.every = [int(v) for v in sv.n_sample]
        self.delay = [int(v) for v in sv.n_delay]
        self.sigma, self.bias = [float(v) for v in sv.sigma], [float(v) for v in sv.bias]
        self.res = [float(v) for v in sv.resolution]
        self.dropout = float(sv.dropout)
        self.last_j, self.last_checked = [-1] * 3, [-1] * 3
        self.history = []                              # true channel values of every step (the C ring buffer)
        self.meas = [0.0] * len(CHANNELS)

    def record(self, x):
        """Keep the true channel values of this plant step."""
        self.history.append([x[IX[c]] for c in CHANNELS])

    def read(self, k):
        """The channels a controller running at step k reads (samples computed when first read)."""
        for g in range(3):
            j = max(k - self.delay[g], 0) // self.every[g]
            i = j
            if j == self.last_j[g]:
                continue
            self.last_j[g] = j
            if g == _DVL and self.dropout > 0.0:
                prev = self.last_checked[g]
                while i > prev and i > 0 and noise.uniform(self.key_drop, i) < self.dropout:
                    i -= 1
                self.last_checked[g] = j
                if i <= prev:
                    continue
            x = self.history[i * self.every[g]]
            for c in range(len(CHANNELS)):
                if CHANNEL_GROUP[c] != g:
                    continue
                v = x[c] + self.bias[c]
                if self.sigma[c] != 0.0:
                    v = v + self.sigma[c] * noise.normal(self.keys[c], i)
                if self.res[c] > 0.0:
                    v = self.res[c] * math.floor(v / self.res[c] + 0.5)
                self.meas[c] = v
        return self.meas


def first_reading(S, x0) -> list:
    """The channels a controller reads at step 0 from the initial state ``x0`` (it initialises its NDO on them)."""
    sensors = Sensors(S)
    sensors.record([float(v) for v in x0])
    return list(sensors.read(0))
