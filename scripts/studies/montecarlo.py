"""Monte Carlo robustness: many closed-loop runs with a perturbed plant, through the generated batch.

Each run draws, from one seeded generator (reproducible from its seed):

- the hydrodynamic coefficients (drag, added mass, lift; every coefficient
  independently) as nominal x (1 + hydro_spread xi);
- the inertias as nominal x (1 + inertia_spread xi), the hull and
  counterweight masses as nominal x (1 + mass_spread xi), the hull CG
  (l_hx, l_hz) shifted by cg_spread_m xi; the ballast piston is re-trimmed for
  B = W for the perturbed mass (as a vehicle is ballasted before a mission)
  and a residual buoyancy error of buoyancy_spread_n xi newtons is added;
- the initial state: depth in [0, x0_depth_max_m], pitch within
  +-x0_pitch_deg, surge speed in [0, x0_speed_max_ms];

where xi is uniform on [-1, 1] (or standard normal, clipped to +-3, with
``distribution="normal"``).  The controller keeps the nominal model, so the
plant's model error is what is being tested.  Runs that leave the envelope
(NaN/inf, pitch or depth limit, out of the water) are counted and reported,
never dropped.

The RMS and max depth error come from the batch's full-resolution statistics;
max |pitch| and |roll| from the stored series (every 0.5 s by default), so
their peaks may be under-reported by a fraction of a degree.
"""

from __future__ import annotations

import dataclasses
import math
import sys

import numpy as np

from ...control.closed_loop import FAIL_CODES
from ...errors import InputError
from ...model import mechanisms
from ...model.dynamics import mass_matrix_min_eigenvalue
from ...model.schema import PARAM_NAMES, SCHEMA
from ..simulation.batch import run_batch
from ..simulation.settings import SimSettings

#: Most runs of one study (the sample matrices alone take ~0.5 kB a run).
MAX_RUNS = 100_000
#: Most depth-error samples kept for the envelope plot, over all runs (8 bytes each).
MAX_STORED_SAMPLES = 20_000_000
#: Parameters perturbed by ``hydro_spread``.
HYDRO_PARAMS = SCHEMA["drag"] + SCHEMA["added_mass"] + SCHEMA["lift"]
#: Every plant parameter a run draws (the piston x_p is re-trimmed from the others); the rest stay nominal.
SAMPLED_PARAMS = HYDRO_PARAMS + ("I_xx", "I_yy", "I_zz", "m_h", "m_m", "l_hx", "l_hz", "x_p")
#: The initial-state components a run draws (the others are zero).
SAMPLED_X0 = ("z", "theta", "u")


@dataclasses.dataclass
class MonteCarloSpec:
    """What to perturb and how much (defaults in the spirit of the paper's 20-40 % model error).

    Attributes
    ----------
    n : int
        Number of runs.
    seed : int
        Seed of the random generator; the same seed gives the same runs.
    distribution : str
        ``uniform`` (xi on [-1, 1]) or ``normal`` (xi standard normal, clipped to +-3).
    hydro_spread : float
        Relative spread of every drag, added-mass and lift coefficient (0.3 = +-30 %).
    inertia_spread : float
        Relative spread of I_xx, I_yy, I_zz.
    mass_spread : float
        Relative spread of m_h and m_m (the piston is re-trimmed for B = W).
    cg_spread_m : float
        Spread of the hull CG position l_hx and l_hz, m.
    buoyancy_spread_n : float
        Residual buoyancy error after ballasting, N.
    x0_depth_max_m : float
        Initial depth drawn in [0, this], m.
    x0_pitch_deg : float
        Initial pitch drawn in +-this, deg.
    x0_speed_max_ms : float
        Initial surge speed drawn in [0, this], m/s.
    """

    n: int = 500
    seed: int = 1
    distribution: str = "uniform"
    hydro_spread: float = 0.3
    inertia_spread: float = 0.2
    mass_spread: float = 0.01
    cg_spread_m: float = 0.002
    buoyancy_spread_n: float = 0.5
    x0_depth_max_m: float = 2.0
    x0_pitch_deg: float = 5.0
    x0_speed_max_ms: float = 0.5

    def validate(self) -> None:
        """Raise :class:`InputError` for a spec no run can use."""
        if not (isinstance(self.n, int) and 1 <= self.n <= MAX_RUNS):
            raise InputError(f"-n must be a number of runs from 1 to {MAX_RUNS}, got {self.n}")
        if not (isinstance(self.seed, int) and self.seed >= 0):
            raise InputError(f"--seed must be a non-negative integer, got {self.seed}")
        if not (math.isfinite(self.x0_pitch_deg) and self.x0_pitch_deg < 90):
            raise InputError(f"--x0-pitch-deg {self.x0_pitch_deg:g} must be below 90 deg")
        if self.distribution not in ("uniform", "normal"):
            raise InputError(f"--distribution must be uniform or normal, got {self.distribution!r}")
        for name in ("hydro_spread", "inertia_spread", "mass_spread"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0 <= v < 1):
                raise InputError(f"--{name.replace('_', '-')} {v:g} must be a fraction in [0, 1)")
        for name in ("cg_spread_m", "buoyancy_spread_n", "x0_depth_max_m", "x0_pitch_deg", "x0_speed_max_ms"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise InputError(f"--{name.replace('_', '-')} {v:g} must be a non-negative number")


def _xi(rng, spec, size):
    if spec.distribution == "uniform":
        return rng.uniform(-1.0, 1.0, size)
    return np.clip(rng.standard_normal(size), -3.0, 3.0)


def draw_samples(vehicle, spec: MonteCarloSpec):
    """Perturbed plant parameter vectors, buoyancy offsets and initial states.

    Parameters
    ----------
    vehicle : Vehicle
        Nominal vehicle.
    spec : MonteCarloSpec

    Raises
    ------
    InputError
        If a perturbed plant is not physical (mass matrix not positive definite).

    Returns
    -------
    tuple
        ``(P, dist, X0)``: (n, len(PARAM_NAMES)) plant parameters,
        (n, 2) disturbances (pitch torque 0, buoyancy offset), (n, 12) initial states.
    """
    spec.validate()
    rng = np.random.default_rng(spec.seed)
    n = spec.n
    nominal = np.array(vehicle.vector())
    P = np.tile(nominal, (n, 1))
    col = {k: i for i, k in enumerate(PARAM_NAMES)}
    for name in HYDRO_PARAMS:
        P[:, col[name]] *= 1 + spec.hydro_spread * _xi(rng, spec, n)
    for name in ("I_xx", "I_yy", "I_zz"):
        P[:, col[name]] *= 1 + spec.inertia_spread * _xi(rng, spec, n)
    for name in ("m_h", "m_m"):
        P[:, col[name]] *= 1 + spec.mass_spread * _xi(rng, spec, n)
    for name in ("l_hx", "l_hz"):
        P[:, col[name]] += spec.cg_spread_m * _xi(rng, spec, n)
    for i in range(n):                                       # ballast re-trimmed for B = W (eqs. 4-8)
        p = dict(zip(PARAM_NAMES, P[i]))
        P[i, col["x_p"]] = min(max(mechanisms.piston_for_neutral_buoyancy(p), 0.0), p["l_c"])
    bad = [i for i in range(n) if not mass_matrix_min_eigenvalue(
        P[i], (P[i, col["x_m_min"]], P[i, col["x_m_max"]])) > 0]
    if bad:
        raise InputError(f"{len(bad)} of {n} perturbed plants have a mass matrix that is not positive definite "
                         f"(first: run {bad[0]}); reduce --inertia-spread, --mass-spread or --cg-spread-m")
    dist = np.zeros((n, 2))
    dist[:, 1] = spec.buoyancy_spread_n * _xi(rng, spec, n)
    X0 = np.zeros((n, 12))
    X0[:, 2] = rng.uniform(0.0, spec.x0_depth_max_m, n)
    X0[:, 4] = np.radians(spec.x0_pitch_deg) * rng.uniform(-1.0, 1.0, n)
    X0[:, 6] = rng.uniform(0.0, spec.x0_speed_max_ms, n)
    return P, dist, X0


def run_montecarlo(vehicle, ref, settings: SimSettings, spec: MonteCarloSpec, transient_s: float = 60.0,
                   decimate: int = 50, chunk: int = 256, progress=None, simd: bool | None = None) -> dict:
    """Run the Monte Carlo study through the generated batch function.

    Parameters
    ----------
    vehicle : Vehicle
        Nominal vehicle (the controller's model).
    ref : Reference
    settings : SimSettings
        Base settings (controller, gains, dt, t_final, model error of the controller, ...).
    spec : MonteCarloSpec
    transient_s : float
        RMS and max depth error are taken for t >= this.
    decimate : int
        Decimation of the stored time series (for the error envelope); raised
        automatically so that at most :data:`MAX_STORED_SAMPLES` error samples
        are kept in memory over all runs.
    chunk : int
        Runs per batch call (progress is reported between calls); a multiple
        of 2 threads x 8 SIMD lanes, so that few lanes idle at a call's end.
    progress : callable, optional
        ``progress(done, total)`` after each chunk.
    simd : bool, optional
        Lane-batched SIMD runs (default: when the CPU supports them); False
        forces the scalar batch (``--no-simd``).

    Returns
    -------
    dict
        ``summary`` (JSON-ready: spec, counts, percentiles, ``interrupted``) and
        ``t``, ``e`` (k, n_samples) decimated depth errors (NaN after a failure),
        ``rms_error``, ``max_abs_error``, ``max_abs_pitch_deg``,
        ``max_abs_roll_deg``, ``fail_code``, ``fail_time`` per run, and the
        samples ``P``, ``dist``, ``X0`` (every array over the k runs done).

    Notes
    -----
    Ctrl-C (KeyboardInterrupt) stops the study after the chunks already
    finished: the result covers those k runs and ``summary["interrupted"]`` is
    True, so the caller can still write what finished.
    """
    P, dist, X0 = draw_samples(vehicle, spec)
    n = spec.n
    decimate = max(int(decimate), math.ceil(n * settings.n_steps / MAX_STORED_SAMPLES))
    e_rows, t_grid = [], None
    rms, emax, pitch, roll = (np.full(n, np.nan) for _ in range(4))
    fail_code, fail_time = np.zeros(n, int), np.full(n, np.nan)
    done, interrupted = 0, False
    try:
        for lo in range(0, n, chunk):
            hi = min(n, lo + chunk)
            b = run_batch(vehicle, ref, settings, x0=X0[lo:hi], p=P[lo:hi], dist=dist[lo:hi], decimate=decimate,
                          stats_from=transient_s, simd=simd)
            fail_code[lo:hi], fail_time[lo:hi] = b.fail_code, b.fail_time
            rms[lo:hi] = b.stat("e", "rms")
            emax[lo:hi] = b.stat("e", "absmax")
            pitch[lo:hi] = np.degrees(np.nanmax(np.abs(b.col("theta")), axis=1))
            roll[lo:hi] = np.degrees(np.nanmax(np.abs(b.col("phi")), axis=1))
            t_grid = b.t
            e_rows.append(b.col("e"))
            done = hi
            if progress:
                progress(hi, n)
    except KeyboardInterrupt:                       # keep the chunks that finished (see Notes)
        interrupted = True
    e = np.vstack(e_rows)[:done] if e_rows else np.zeros((0, 0))
    res = {"t": t_grid, "e": e, "rms_error": rms[:done], "max_abs_error": emax[:done],
           "max_abs_pitch_deg": pitch[:done], "max_abs_roll_deg": roll[:done], "fail_code": fail_code[:done],
           "fail_time": fail_time[:done], "P": P[:done], "dist": dist[:done], "X0": X0[:done]}
    ok = res["fail_code"] == 0
    for k in ("rms_error", "max_abs_error", "max_abs_pitch_deg", "max_abs_roll_deg"):
        res[k][~ok] = np.nan
    res["summary"] = _summary(vehicle, ref, settings, spec, transient_s, res, interrupted)
    return res


def _pct(a, ok):
    a = a[ok]
    if not a.size:
        return None
    q = np.percentile(a, [5, 50, 95])
    return {"p5": float(q[0]), "p50": float(q[1]), "p95": float(q[2]), "max": float(np.max(a))}


def _summary(vehicle, ref, settings, spec, transient_s, res, interrupted) -> dict:
    """The JSON-ready summary of :func:`run_montecarlo` over the runs done."""
    fail_code, fail_time = res["fail_code"], res["fail_time"]
    ok = fail_code == 0
    done = len(fail_code)
    failures = [{"run": int(i), "code": int(fail_code[i]), "reason": FAIL_CODES[int(fail_code[i])],
                 "time_s": float(fail_time[i])} for i in np.nonzero(~ok)[0]]
    ranked = np.isfinite(res["rms_error"])                 # completed runs long enough to have an RMS error
    worst = int(np.nanargmax(res["rms_error"])) if ranked.any() else None
    status = f"interrupted: {done} of {spec.n}" if interrupted else "complete"
    return {
        "scenario": ref.name, "controller": settings.controller, "vehicle": vehicle.name,
        "t_final_s": settings.t_final, "dt_s": settings.dt, "transient_s": transient_s,
        "spec": dataclasses.asdict(spec), "runs": done, "completed": int(ok.sum()), "failed": int((~ok).sum()),
        "interrupted": interrupted, "status": status,
        "failures_by_reason": {FAIL_CODES[c]: int(np.sum(fail_code == c)) for c in sorted(set(fail_code)) if c},
        "failures": failures[:20], "worst_run": worst,
        "rms_error_m": _pct(res["rms_error"], ok), "max_abs_error_m": _pct(res["max_abs_error"], ok),
        "max_abs_pitch_deg": _pct(res["max_abs_pitch_deg"], ok), "max_abs_roll_deg": _pct(res["max_abs_roll_deg"], ok),
    }


def text_progress(done: int, total: int) -> None:
    """A one-line progress bar on stderr."""
    width = 30
    k = int(width * done / total)
    sys.stderr.write(f"\r[{'#' * k}{'.' * (width - k)}] {done}/{total} runs")
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()
