"""Batches of closed-loop runs in one call of the generated code, over all cores.

:func:`run_batch` builds each run's settings (a base :class:`SimSettings`
with per-run plant parameters, initial states, gains, model error and
disturbances), turns them into step inputs and hands them to the compiled
library's batch (:meth:`auvdepth.codegen.library.CompiledStep.batch`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ...codegen.batch_output import BatchOutput
from ...codegen.env_library import compiled_env
from ...codegen.library import capacity, compiled_step
from ...control.closed_loop import N_Y
from ...control.registry import LAWS
from ...errors import InputError, positive_int
from ...model.dynamics import STATE_NAMES
from ...model.parameters import Vehicle
from ...model.schema import PARAM_NAMES
from .env_inputs import env_step_inputs
from .result import SimResult
from .settings import MAX_STORED_BYTES, step_inputs


@dataclasses.dataclass
class BatchResult(BatchOutput):
    """A batch's outcome (:class:`~auvdepth.codegen.library.BatchOutput`) with the settings of each run.

    Attributes
    ----------
    settings : list of SimSettings or None
        Per-run settings; each reproduces its run alone with
        :func:`auvdepth.scripts.simulation.simulate.simulate`.
    references : list of Reference or None
    """

    settings: list | None = None
    references: list | None = None

    def result(self, i: int) -> SimResult:
        """One run of the batch as a single-run result.

        Parameters
        ----------
        i : int
            Run index.

        Returns
        -------
        SimResult
            The rows :func:`~auvdepth.scripts.simulation.simulate.simulate` gives for ``settings[i]`` alone
            (the failing row at ``fail_time``).
        """
        if self.x is None:
            raise InputError("this batch was run without time series (series=False)")
        n = int(self.n_written[i])
        t = self.t[:n].copy()
        if self.fail_code[i]:
            t[-1] = self.fail_time[i]
        s = self.settings[i] if self.settings is not None else None
        r = self.references[i] if self.references is not None else None
        return SimResult(t, self.x[i, :n].copy(), self.y[i, :n].copy(), int(self.fail_code[i]),
                         float(self.fail_time[i]), s, r, output_names=self.output_names)


def _per_run(name, values, n_cols, n_runs):
    """Validate an (N, n_cols) override; return (array or None, N)."""
    if values is None:
        return None, n_runs
    a = np.asarray(values, dtype=float)
    if a.ndim != 2 or a.shape[1] != n_cols:
        raise InputError(f"{name} must have shape (N, {n_cols}), got {a.shape}")
    if n_runs is not None and a.shape[0] != n_runs:
        raise InputError(f"{name} has {a.shape[0]} runs, other per-run inputs {n_runs}")
    return a, a.shape[0]


def run_batch(vehicle: Vehicle, ref, settings, *, x0=None, p=None, gains=None, unc=None, dist=None,
              n_runs: int | None = None, decimate: int | None = None, series: bool = True,
              stats_from: float = 0.0, n_threads: int | None = None, simd: bool | None = None,
              sensors=None) -> BatchResult:
    """N closed-loop runs in one call of the generated code, over all cores.

    Each run may differ in its plant parameters, initial state, gains,
    uncertainty factors, disturbances, reference and settings; only the
    controller, ``substeps``, ``dt`` and ``t_final`` are common (one library,
    one time grid). Each run stops at its own first failure and the batch
    goes on with the others.

    Parameters
    ----------
    vehicle : Vehicle
        Nominal vehicle: the controllers' model (baked into the one library)
        and the plants' default parameters.
    ref : Reference or sequence of Reference
        One reference for all runs, or one per run.
    settings : SimSettings or sequence of SimSettings
        Base settings for every run, or one per run.
    x0 : array_like, optional
        (N, 12) initial states (replacing ``settings.x0``; the NDO state is
        initialised from it as in a single run).
    p : array_like, optional
        (N, len(PARAM_NAMES)) plant parameter vectors in
        :data:`~auvdepth.model.PARAM_NAMES` order (replacing the vehicle's
        and ``settings.plant_params``). The controller keeps the nominal model.
    gains : array_like or sequence of dict, optional
        (N, k) gains in ``laws.GAIN_NAMES[family]`` order, or one dict of gain
        overrides per run (merged on ``settings.gains``).
    unc : array_like, optional
        (N, 2) ``(fq_scale, gq_scale)``, the controller's model error.
    dist : array_like, optional
        (N, 2) ``(pitch_torque, buoyancy_offset)``, N m and N.
    n_runs : int, optional
        Number of runs when nothing else sets it (identical runs).
    decimate : int, optional
        Keep every ``decimate``-th row (default ``settings.decimate``).
    series : bool
        Store the time series; False keeps only the per-run summaries
        (fail code and time, final state, absmax/rms), e.g. for large Monte
        Carlo batches (1000 runs x 30,000 steps x 31 columns is 7 GB).
    stats_from : float
        Start time of the absmax/rms statistics, s (e.g. after the transient).
    n_threads : int, optional
        Threads; default the CPUs this process may use.
    simd : bool, optional
        Runs in SIMD lanes (default: when the CPU supports them, see
        :meth:`auvdepth.codegen.library.CompiledStep.batch`); False forces the
        scalar driver.  Environment runs always take the scalar environment driver.
    sensors : sequence of SensorOverrides, optional
        Per-run sensor biases, noise levels and mean currents, for settings
        with an environment.  With an environment and one base settings, run i
        gets ``run_index = i`` (its own random streams).

    Returns
    -------
    BatchResult
        ``t`` (n_samples,), ``x`` (N, n_samples, 12), ``y`` (N, n_samples, N_Y),
        ``fail_code`` (N,), ``fail_time`` (N,), ``n_written`` (N,), and the
        summaries; ``settings[i]`` reproduces run i alone with
        :func:`simulate` (``result(i)`` gives it as a SimResult).

    Raises
    ------
    InputError
        For inconsistent shapes, runs that differ in controller, substeps, dt
        or t_final, or invalid settings or gains.
    BuildError
        If the library cannot be compiled.

    Notes
    -----
    Every run's inputs come from :func:`.settings.step_inputs`
    of its own settings, so a batch run and the same run done alone are the
    same computation (equal to the last bit). Inputs equal in every run are
    passed once. Threads take the next run when free, so early failures do
    not leave cores idle.
    """
    base = list(settings) if isinstance(settings, (list, tuple)) else None
    n = len(base) if base is not None else None
    if base is not None and not base:
        raise InputError("a batch needs at least one run")
    refs = list(ref) if isinstance(ref, (list, tuple)) else None
    if refs is not None:
        if n is not None and len(refs) != n:
            raise InputError(f"{len(refs)} references for {n} runs")
        n = len(refs)
    x0, n = _per_run("x0", x0, len(STATE_NAMES), n)
    p, n = _per_run("p", p, len(PARAM_NAMES), n)
    unc, n = _per_run("unc", unc, 2, n)
    dist, n = _per_run("dist", dist, 2, n)
    s0 = base[0] if base is not None else settings
    fam_names = LAWS.get(s0.controller).gain_names
    if gains is not None and not (len(gains) and isinstance(gains[0], dict)):
        gains, n = _per_run("gains", gains, len(fam_names), n)
        gains = [dict(zip(fam_names, row.tolist())) for row in gains]
    elif gains is not None:
        if n is not None and len(gains) != n:
            raise InputError(f"gains has {len(gains)} runs, other per-run inputs {n}")
        n = len(gains)
    if n_runs is not None:
        if n is not None and n != n_runs:
            raise InputError(f"n_runs = {n_runs} but the per-run inputs have {n} runs")
        n = int(n_runs)
    n = 1 if n is None else n
    if n < 1:
        raise InputError(f"a batch needs at least one run, got n_runs = {n}")
    if sensors is not None and len(sensors) != n:
        raise InputError(f"sensors has {len(sensors)} runs, other per-run inputs {n}")

    runs, run_refs, inputs = [], [], []
    for i in range(n):
        s = base[i] if base is not None else settings
        change = {}
        if x0 is not None:
            change["x0"] = tuple(x0[i].tolist())
        if p is not None:
            change["plant_params"] = dict(zip(PARAM_NAMES, p[i].tolist()))
        if gains is not None:
            change["gains"] = dict(s.gains, **gains[i])
        if unc is not None:
            change["fq_scale"], change["gq_scale"] = unc[i].tolist()
        if dist is not None:
            change["pitch_torque"], change["buoyancy_offset"] = dist[i].tolist()
        if s.environment is not None and base is None:
            change["run_index"] = i
        s = dataclasses.replace(s, **change) if change else s
        r = refs[i] if refs is not None else ref
        for what in ("controller", "substeps", "dt", "t_final", "estimator_used"):
            if getattr(s, what) != getattr(s0, what):
                raise InputError(f"run {i} has {what} = {getattr(s, what)!r}, run 0 {getattr(s0, what)!r}; "
                                 f"all runs of a batch share controller, substeps, dt, t_final and estimator")
        if s.environment is not None:
            inputs.append(env_step_inputs(vehicle, r, s, sensors[i] if sensors is not None else None))
        else:
            inputs.append(step_inputs(vehicle, r, s))
        runs.append(s), run_refs.append(r)
    dec = s0.decimate if decimate is None else decimate
    dec = positive_int(dec, "decimate")
    stored = n * capacity(s0.n_steps, dec) * (len(STATE_NAMES) + N_Y) * 8 if series else 0
    if stored > MAX_STORED_BYTES:
        raise InputError(f"a batch of {n} runs of {s0.t_final:g} s would store {stored / 1e9:.3g} GB of time series; "
                         f"use fewer runs per batch or a larger decimation (auvdepth montecarlo: a smaller -n "
                         f"or a shorter --t-final)")
    if s0.environment is not None:
        out = compiled_env(vehicle, s0.controller, s0.substeps, s0.estimator_used).batch(
            inputs, s0.n_steps, dec, n_threads=n_threads, series=series, stats_from=stats_from)
    else:
        cs = compiled_step(vehicle, s0.controller, s0.substeps)
        out = cs.batch(inputs, s0.n_steps, dec, n_threads=n_threads, series=series, stats_from=stats_from, simd=simd)
    return BatchResult(**{f.name: getattr(out, f.name) for f in dataclasses.fields(out)}, settings=runs,
                       references=run_refs)
