"""Environment runs: the generated C loop, and its interpreted twin in Python.

:func:`simulate_environment` is called by :func:`.simulate.simulate` when the
settings carry an environment.  The interpreted path below is the twin of
``codegen/env_driver.c``: the same sensor sampling, delays, dropouts,
control timing and Gauss-Markov current, the same random numbers
(:mod:`auvdepth.codegen.noise`), the same IEEE operations in the same order,
around the same two CasADi functions; so the two paths agree to the bit
(the tests assert it).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ...codegen import noise
from ...codegen.env_library import CHANNEL_GROUP, ENV_INPUT_KEYS, GROUPS, SENV_OFFSET, compiled_env
from ...control.environment_loop import CHANNELS, ENV_OUTPUT_NAMES, EOPT_NAMES, environment_functions
from ...model.dynamics import IX
from ...model.parameters import Vehicle
from .env_inputs import env_step_inputs
from .result import SimResult
from .settings import SimSettings

_DVL = GROUPS.index("dvl")


def simulate_environment(vehicle: Vehicle, ref, s: SimSettings, backend: str, overrides=None) -> SimResult:
    """One environment run on ``backend`` ("generated" or "interpreted"); rows as :func:`.simulate.simulate`."""
    inp = env_step_inputs(vehicle, ref, s, overrides)
    if backend == "generated":
        out = compiled_env(vehicle, s.controller, s.substeps).run(inp, s.n_steps, s.decimate)
        t, x, y, code, t_fail = out.t, out.x, out.y, out.fail_code, out.fail_time
    else:
        t, x, y, code, t_fail = interpreted_run(vehicle, s, inp)
    return SimResult(t, x, y, code, t_fail, s, ref, output_names=ENV_OUTPUT_NAMES)


def _senv(S, name, n=None):
    o = SENV_OFFSET[name]
    return S[o] if n is None else S[o:o + n]


class _Sensors:
    """The measured channels as the controller reads them (the twin of env_driver.c: sense)."""

    def __init__(self, S):
        seed, run = int(_senv(S, "seed")), int(_senv(S, "run"))
        self.keys = [noise.stream_key(seed, run, c) for c in range(len(CHANNELS))]
        self.key_drop = noise.stream_key(seed, run, noise.STREAM_DROPOUT)
        self.every = [int(v) for v in _senv(S, "n_sample", 3)]
        self.delay = [int(v) for v in _senv(S, "n_delay", 3)]
        self.sigma, self.bias = [float(v) for v in _senv(S, "sigma", 10)], [float(v) for v in _senv(S, "bias", 10)]
        self.res = [float(v) for v in _senv(S, "resolution", 10)]
        self.dropout = float(_senv(S, "dropout"))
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


def interpreted_run(vehicle: Vehicle, s: SimSettings, inp: dict):
    """The environment loop in Python around the CasADi functions (the twin of env_driver.c).

    Returns
    -------
    tuple
        ``(t, x, y, fail_code, fail_time)`` as the C run's.
    """
    ctrl, plant = environment_functions(vehicle, s.controller, s.substeps)
    S = [float(v) for v in inp["senv"]]
    h = float(inp["eopts"][EOPT_NAMES.index("h")])
    n_ctrl, cdelay = int(_senv(S, "n_ctrl")), _senv(S, "compute_delay") != 0.0
    seed, run = int(_senv(S, "seed")), int(_senv(S, "run"))
    key_gm = [noise.stream_key(seed, run, noise.STREAM_CURRENT + i) for i in range(3)]
    gm_sigma, gm_phi, gm_gain = _senv(S, "gm_sigma", 3), _senv(S, "gm_phi", 3), _senv(S, "gm_gain", 3)
    current = _senv(S, "current", 3)
    gm = [gm_sigma[i] * noise.normal(key_gm[i], 0) if gm_sigma[i] != 0.0 else 0.0 for i in range(3)]
    sensors = _Sensors(S)
    d = {k: ca.DM(inp[k]) for k in ENV_INPUT_KEYS}
    x, xc, a = d["x0"], d["xc0"], d["a0"]
    ylaw = ca.DM.zeros(ctrl.numel_out(2))
    cmd = pending = float(inp["a0"][0])
    meas = [0.0] * len(CHANNELS)
    ts, xs, ys = [], [], []
    code, t_fail = 0, math.nan
    for k in range(s.n_steps):
        t = k * h
        xv = [float(v) for v in np.array(x).ravel()]
        sensors.record(xv)
        if k % n_ctrl == 0:
            meas = list(sensors.read(k))
            for i in range(3):                              # the Gauss-Markov current, once a control period
                if k > 0 and gm_sigma[i] != 0.0:
                    gm[i] = gm_phi[i] * gm[i] + gm_gain[i] * noise.normal(key_gm[i], k // n_ctrl)
            m = list(xv)
            for c, name in enumerate(CHANNELS):
                m[IX[name]] = meas[c]
            u_new, xc, ylaw = ctrl.call([ca.DM(m), xc, ca.DM(t), d["ref"], d["gains"], d["unc"], d["opts"]])
            u_new = float(u_new)
            cmd, pending = (pending, u_new) if cdelay else (u_new, pending)
        V = ca.DM([current[i] + gm[i] for i in range(3)])
        x_next, a_next, y = plant.call([x, a, ca.DM(cmd), ylaw, ca.DM(meas), ca.DM(t), d["ref"], d["unc"], d["p"],
                                        d["dist"], V, d["opts"], d["eopts"]])
        fail = float(y[len(ENV_OUTPUT_NAMES) - 1])
        if k % s.decimate == 0:
            ts.append(t), xs.append(x), ys.append(y)
        if fail:
            code, t_fail = int(fail), t + h
            ts.append(t_fail), xs.append(x_next), ys.append(y)
            break
        x, a = x_next, a_next
    X = np.array(ca.horzcat(*xs)).T
    Y = np.array(ca.horzcat(*ys)).T.reshape(-1, len(ENV_OUTPUT_NAMES))
    return np.array(ts), X, Y, code, t_fail
