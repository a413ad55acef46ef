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
from ...codegen.env_library import ENV_INPUT_KEYS, compiled_env
from ...control.environment_loop import CHANNELS, ENV_OUTPUT_NAMES, EOPT_NAMES, environment_functions
from ...control.estimators import N_XE, estimator_function
from ...model.dynamics import IX
from ...model.parameters import Vehicle
from .env_inputs import env_step_inputs
from .env_sensors import Sensors, estimate, senv_field
from .result import SimResult
from .settings import SimSettings


def simulate_environment(vehicle: Vehicle, ref, s: SimSettings, backend: str, overrides=None) -> SimResult:
    """One environment run on ``backend`` ("generated" or "interpreted"); rows as :func:`.simulate.simulate`."""
    inp = env_step_inputs(vehicle, ref, s, overrides)
    if backend == "generated":
        out = compiled_env(vehicle, s.controller, s.substeps, s.estimator_used).run(inp, s.n_steps, s.decimate)
        t, x, y, code, t_fail = out.t, out.x, out.y, out.fail_code, out.fail_time
    else:
        t, x, y, code, t_fail = interpreted_run(vehicle, s, inp)
    return SimResult(t, x, y, code, t_fail, s, ref, output_names=ENV_OUTPUT_NAMES)


def interpreted_run(vehicle: Vehicle, s: SimSettings, inp: dict, log: list | None = None):
    """The environment loop in Python around the CasADi functions (the twin of env_driver.c).

    Parameters
    ----------
    vehicle : Vehicle
    s : SimSettings
    inp : dict
        From :func:`.env_inputs.env_step_inputs`.
    log : list, optional
        If given, receives ``(t, m, x_m_ctrl, ylaw)`` of every control period: the time, the
        12 values the law read, the command it computed and its diagnostics (test vectors of
        the exported controller).

    Returns
    -------
    tuple
        ``(t, x, y, fail_code, fail_time)`` as the C run's.
    """
    ctrl, plant = environment_functions(vehicle, s.controller, s.substeps)
    est = estimator_function(inp.get("estimator", s.estimator_used))
    xe = [0.0] * N_XE
    S = [float(v) for v in inp["senv"]]
    h = float(inp["eopts"][EOPT_NAMES.index("h")])
    n_ctrl, cdelay = int(senv_field(S, "n_ctrl")), senv_field(S, "compute_delay") != 0.0
    seed, run = int(senv_field(S, "seed")), int(senv_field(S, "run"))
    key_gm = [noise.stream_key(seed, run, noise.STREAM_CURRENT + i) for i in range(3)]
    gm_sigma, gm_phi, gm_gain = senv_field(S, "gm_sigma", 3), senv_field(S, "gm_phi", 3), senv_field(S, "gm_gain", 3)
    current = senv_field(S, "current", 3)
    gm = [gm_sigma[i] * noise.normal(key_gm[i], 0) if gm_sigma[i] != 0.0 else 0.0 for i in range(3)]
    sensors = Sensors(S)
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
            m_hat, xe = estimate(est, sensors, xe, k, S)
            m = list(xv)
            for c, name in enumerate(CHANNELS):
                m[IX[name]] = m_hat[c]
            u_new, xc, ylaw = ctrl.call([ca.DM(m), xc, ca.DM(t), d["ref"], d["gains"], d["unc"], d["opts"]])
            u_new = float(u_new)
            if log is not None:
                log.append((t, list(m), u_new, [float(v) for v in np.array(ylaw).ravel()],
                            (list(meas), list(sensors.mean), list(sensors.fresh))))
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
