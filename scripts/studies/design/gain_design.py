"""Gains of ``backstepping-ndo-rate`` designed for a vehicle and a shifter speed (``auvdepth design-gains``).

The gains that work at one shifter speed fail at another (issue 10: k1 = 0.8
gives 3.9 cm at 0.05 m/s but 40 cm at 0.02 m/s), so they are chosen per
vehicle and shifter speed, by optimisation over closed-loop 6-DOF runs through
the generated batch runner:

- the composite reference (Fig. 7) from rest, 300 s, nominal plant;
- the constant 20 m dive from rest, 100 s, nominal plant;
- a small Monte Carlo subset of the composite (perturbed plants and initial
  states, :mod:`auvdepth.control.montecarlo`, fixed seed).

The cost, fixed before looking at any result (:func:`design_cost`), is the
tracking error plus penalties that are zero inside the requirements of issue
10 and grow outside them.  The optimiser is a cross-entropy search in
log-gain space (no gradient: the cost comes from whole runs with rate and
travel limits), one batch of candidates per generation, seeded, starting from
the prototype gain set; the best candidate ever evaluated is kept, so the
result never costs more than the prototype.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ....control.bounds import default_bounds
from ....control.estimators import resolve_estimator
from ....control.gains import RATE_LAW
from ....control.reference import CONSTANT_DEPTH_M, composite, constant
from ....control.region import MAX_ENCLOSED
from ....control.region_check import check_rate_law
from ....control.registry import LAWS
from ....errors import InputError
from ...simulation import metrics
from ...simulation.batch import run_batch
from ...simulation.settings import SimSettings
from ..robustness.plants import MonteCarloSpec, draw_samples

#: Designed gains and their search box (log-uniform for the k's); u_min stays at its default, and so does the
#: NDO gain L without an environment.
SEARCH_BOX = {"k1": (0.05, 3.0), "k2": (0.05, 5.0), "k3": (0.2, 10.0), "theta_max": (0.2, 0.6)}
#: The NDO gain's box (log-uniform), searched with an environment (issue 20): d_hat = F_hat + L q passes the
#: gyro's noise to the law through L, so on the vehicle's sensors L trades disturbance tracking against
#: chatter (the gains the law flies under an estimator came from a search that moved L, 5 -> 3.37).  Without
#: sensor noise nothing in the cost pays for a larger L, so the noiseless design keeps the paper's L (and its
#: draws, hence its results, are those of before).
L_BOX = (0.5, 20.0)
#: The single gain set of the prototype in issue 10: the search starts from it and is compared with it.
PROTOTYPE_GAINS = {"k1": 0.4, "k2": 0.3, "k3": 2.0, "theta_max": 0.5}
#: Requirement-like limits the penalties of the cost start from (issue 10).
DIVE_SETTLE_S, DIVE_OVERSHOOT_M, RATE_LIMITED_MAX = 55.0, 0.1, 0.01


@dataclasses.dataclass
class DesignSettings:
    """Settings of one gain design.

    Attributes
    ----------
    rates : tuple of float
        Shifter speeds the gains are designed for, m/s; the cost is the mean
        of the costs at each (one gain set for a range of shifters).
    generations : int
        Cross-entropy generations (one batch of candidates each).
    population : int
        Candidates per generation.
    elite : int
        Best candidates that set the next generation's mean and spread.
    n_montecarlo : int
        Perturbed plants of the Monte Carlo subset (composite each).
    seed : int
        Seed of the search and of the Monte Carlo subset.
    sigma0 : float
        Initial spread of the search, in log-gain units.
    dt : float
        Control period, s (without an environment; with one, the plant step).
    min_step : float or None
        With a value: the chosen gains must certify this reference step (m) at every rate: the
        certified region of ``check-gains`` (``control/region_check.py``) holds a step of at least
        this size.  Checked on the cheapest candidates in cost order after the search (a certificate
        costs tens of seconds, too much for every candidate).
    n_verify : int
        How many of the cheapest distinct candidates are certified at most.
    verify_boxes : int
        Branch-and-bound budget of each certificate (boxes enclosed): check-gains' (with V̇ < 0 proven, a
        smaller budget leaves the boxes at the ball open and certifies almost nothing).
    """

    rates: tuple = (0.05,)
    generations: int = 14
    population: int = 20
    elite: int = 4
    n_montecarlo: int = 6
    seed: int = 1
    sigma0: float = 0.5
    dt: float = 0.01
    min_step: float | None = None
    n_verify: int = 5
    verify_boxes: int = MAX_ENCLOSED
    environment: object = None
    """With an environment (``--environment``): the sensors, timing, actuators and estimator in the
    loop (issue 20); the composite runs once per seed of ``env_seeds``, the same seeds for every
    candidate, so the comparison is fair."""
    env_seeds: tuple = (1, 2, 3)
    """Noise seeds of the composite runs with an environment."""

    def validate(self) -> None:
        """Raise :class:`InputError` for settings no design can use."""
        if not self.rates or not all(isinstance(r, (int, float)) and math.isfinite(r) and r > 0
                                     for r in self.rates):
            raise InputError(f"--rate must be one or more positive shifter speeds in m/s, got {self.rates!r}")
        # the messages name design-gains' options, which are not always the fields' names
        for option, v, what in (("--generations", self.generations, "search generations (0: the prototype only)"),
                                ("--montecarlo", self.n_montecarlo, "perturbed plants (0: no Monte Carlo subset)")):
            if not (isinstance(v, int) and v >= 0):
                raise InputError(f"{option} {v!r} must be 0 or more {what}")
        if not (isinstance(self.elite, int) and self.elite >= 1):
            raise InputError(f"DesignSettings.elite must be a positive integer, got {self.elite!r}")
        if not (isinstance(self.population, int) and self.population >= self.elite):
            raise InputError(f"--population {self.population!r} must be at least {self.elite}: each generation's "
                             f"{self.elite} best candidates set the next one; give --population {self.elite} or more")
        if self.min_step is not None and not (math.isfinite(self.min_step) and self.min_step > 0):
            raise InputError(f"--min-step must be a positive reference step in metres, got {self.min_step:g}")


def design_cost(m: dict) -> float:
    """Cost of one candidate from its scenario metrics (lower is better).

    ``J = RMS_composite + 0.1 max|e|_composite + mean RMS_MonteCarlo
    + 10 max(0, rate-limited fraction - 1 %)
    + 0.05 /s max(0, dive settling - 55 s) + 2 max(0, dive overshoot - 0.1 m)``,
    and 100 per failed or unsettled run, so a run that leaves the envelope
    never wins.
    """
    c, d, mc = m["composite"], m["dive"], m["montecarlo"]
    fails = c["failed"] + d["failed"] + mc["failed"] + (d["settling_time_s"] is None)
    if fails:
        return 100.0 * fails
    return (c["rms_error_m"] + 0.1 * c["max_abs_error_m"] + mc["mean_rms_error_m"]
            + 10 * max(0.0, c["rate_limited_fraction"] - RATE_LIMITED_MAX)
            + 0.05 * max(0.0, d["settling_time_s"] - DIVE_SETTLE_S)
            + 2 * max(0.0, d["overshoot_m"] - DIVE_OVERSHOOT_M))


#: With an environment the chatter limits of issue 20 replace the rate-limited fraction's: at the speed
#: limit (>= 90 %) at most 5 % of the steps from 150 s, and at most 0.4 m/min of shifter travel.
AT_RATE_MAX, TRAVEL_MAX = 0.05, 0.4


def environment_cost(m: dict) -> float:
    """:func:`design_cost` with the environment's chatter terms: ``10 max(0, at-rate - 5 %)
    + 0.25 min/m max(0, travel - 0.4 m/min)`` instead of the rate-limited fraction's."""
    c = m["composite"]
    base = design_cost(dict(m, composite=dict(c, rate_limited_fraction=0.0)))
    if base >= 100.0:
        return base
    return (base + 10 * max(0.0, c["at_rate_fraction_after_150s"] - AT_RATE_MAX)
            + 0.25 * max(0.0, c["shifter_travel_m_per_min"] - TRAVEL_MAX))


def _run_metrics(batch, i, rate) -> dict:
    r = batch.result(i)
    m = metrics.compute_metrics(r, rate=rate)
    failed = batch.fail_code[i] != 0
    return {"failed": int(failed), "rms_error_m": m["rms_error_m"],
            "max_abs_error_m": m["max_abs_error_m"], "settling_time_s": m["settling_time_s"],
            "overshoot_m": m["overshoot_m"], "max_abs_pitch_deg": m["max_abs_pitch_deg"],
            "rate_limited_fraction": metrics.rate_limited_fraction(r, rate) if not failed else 1.0,
            **{k: (m[k] if not failed else 1.0) for k in metrics.CHATTER_NAMES}}


def _seed_mean(rows: list[dict]) -> dict:
    """Metrics over the seeds of one candidate: the mean, the worst for max |e| and failures summed."""
    out = {k: float(np.mean([r[k] for r in rows])) for k in rows[0] if k not in ("failed", "max_abs_error_m",
                                                                                 "settling_time_s")}
    out["failed"] = sum(r["failed"] for r in rows)
    out["max_abs_error_m"] = max(r["max_abs_error_m"] for r in rows)
    out["max_rms_error_m"] = max(r["rms_error_m"] for r in rows)
    out["settling_time_s"] = rows[0]["settling_time_s"]
    return out


def _design_plants(vehicle, ds, n_sets: int) -> dict:
    """The design's Monte Carlo plants (``ds.n_montecarlo`` of seed ``ds.seed``; under an environment the starts
    are in the water, :meth:`MonteCarloSpec.resolved`), the same plants for each of ``n_sets`` gain sets:
    ``run_batch``'s ``p``, ``dist`` and ``x0``."""
    P, dist, X0 = draw_samples(vehicle, MonteCarloSpec(n=ds.n_montecarlo, seed=ds.seed).resolved(ds.environment))
    return {"p": np.tile(P, (n_sets, 1)), "dist": np.tile(dist, (n_sets, 1)), "x0": np.tile(X0, (n_sets, 1))}


def _evaluate_environment(vehicle, gain_sets, rate, ds: DesignSettings) -> list[dict]:
    """:func:`evaluate_at_rate` with the environment in the loop (fixed seeds for every candidate)."""
    n, seeds = len(gain_sets), tuple(ds.env_seeds)
    base = SimSettings(controller=RATE_LAW, dt=ds.dt, x_m_rate_max=rate, environment=ds.environment,
                       t_final=300.0)
    runs = [dataclasses.replace(base, gains=g, seed=sd) for g in gain_sets for sd in seeds]
    comp = run_batch(vehicle, composite(), runs)
    dive = run_batch(vehicle, constant(CONSTANT_DEPTH_M),
                     [dataclasses.replace(base, t_final=100.0, gains=g, seed=seeds[0]) for g in gain_sets])
    out = []
    for i in range(n):
        rows = [_run_metrics(comp, i * len(seeds) + j, rate) for j in range(len(seeds))]
        out.append({"composite": _seed_mean(rows), "dive": _run_metrics(dive, i, rate)})
    k = ds.n_montecarlo
    if k:
        mc_runs = [dataclasses.replace(base, gains=g, seed=ds.seed, run_index=j) for g in gain_sets for j in range(k)]
        mc = run_batch(vehicle, composite(), mc_runs, series=False, stats_from=60.0, **_design_plants(vehicle, ds, n))
    for o, summary in zip(out, _montecarlo_summaries(mc if k else None, n, k), strict=True):
        o["montecarlo"] = summary
        o["cost"] = environment_cost(o)
    return out


def _montecarlo_summaries(mc, n: int, k: int) -> list[dict]:
    """Per gain set, the Monte Carlo of its ``k`` runs (rows ``i k .. i k + k - 1`` of ``mc``; None when k = 0):
    runs, failures, mean and worst RMS error."""
    if not k:
        return [{"runs": 0, "failed": 0, "mean_rms_error_m": 0.0, "max_rms_error_m": 0.0} for _ in range(n)]
    rms, failed = mc.stat("e", "rms").reshape(n, k), (mc.fail_code != 0).reshape(n, k)
    return [{"runs": k, "failed": int(failed[i].sum()), "mean_rms_error_m": float(np.mean(rms[i])),
             "max_rms_error_m": float(np.max(rms[i]))} for i in range(n)]


def evaluate_candidates(vehicle, gain_sets, ds: DesignSettings) -> list[dict]:
    """Scenario metrics and cost of every gain set at every speed of ``ds.rates``.

    Returns
    -------
    list of dict
        Per gain set: ``gains``, ``cost`` (mean over the speeds) and ``by_rate``:
        speed (str) -> the dict of :func:`evaluate_at_rate`.
    """
    per_rate = {f"{r:g}": evaluate_at_rate(vehicle, gain_sets, r, ds) for r in ds.rates}
    out, flown = [], flown_defaults(ds)
    for i, g in enumerate(gain_sets):
        by_rate = {k: v[i] for k, v in per_rate.items()}
        out.append({"gains": dict(flown, **g), "by_rate": by_rate,
                    "cost": float(np.mean([v["cost"] for v in by_rate.values()]))})
    return out


def evaluate_at_rate(vehicle, gain_sets, rate, ds: DesignSettings) -> list[dict]:
    """Scenario metrics and cost of every gain set at one shifter speed, three batches in all.

    Parameters
    ----------
    vehicle : Vehicle
    gain_sets : list of dict
        Gains of ``backstepping-ndo-rate`` by name (missing ones: defaults).
    rate : float
        Shifter speed, m/s.
    ds : DesignSettings

    Returns
    -------
    list of dict
        Per gain set: ``composite``, ``dive``, ``montecarlo`` metrics and ``cost``.
    """
    if ds.environment is not None:
        return _evaluate_environment(vehicle, gain_sets, rate, ds)
    n = len(gain_sets)
    base = SimSettings(controller=RATE_LAW, dt=ds.dt, x_m_rate_max=rate)
    comp = run_batch(vehicle, composite(), dataclasses.replace(base, t_final=300.0), gains=gain_sets)
    dive = run_batch(vehicle, constant(CONSTANT_DEPTH_M), dataclasses.replace(base, t_final=100.0),
                     gains=gain_sets)
    out = [{"composite": _run_metrics(comp, i, rate), "dive": _run_metrics(dive, i, rate)} for i in range(n)]
    k = ds.n_montecarlo
    if k:
        mc = run_batch(vehicle, composite(), dataclasses.replace(base, t_final=300.0), series=False,
                       stats_from=60.0, gains=[g for g in gain_sets for _ in range(k)], **_design_plants(vehicle, ds, n))
    for o, summary in zip(out, _montecarlo_summaries(mc if k else None, n, k), strict=True):
        o["montecarlo"] = summary
        o["cost"] = design_cost(o)
    return out


def search_box(ds: DesignSettings) -> dict:
    """The searched gains and their boxes: :data:`SEARCH_BOX`, and L (:data:`L_BOX`) with an environment."""
    return {**SEARCH_BOX, "L": L_BOX} if ds.environment is not None else dict(SEARCH_BOX)


def flown_defaults(ds: DesignSettings) -> dict:
    """The gains a candidate flies where it names none: the law's defaults for the run's estimator (with an
    environment other than ``calm`` the estimated ones, ``Law.defaults_for``), as ``SimSettings`` resolves them."""
    # at the first speed: a schedule on the speed (Law.slow_shifter_defaults) only moves searched gains, which
    # every candidate with an environment names
    return LAWS.get(RATE_LAW).defaults_for(resolve_estimator(None, ds.environment), ds.rates[0])


#: CPU seconds per simulated second of one closed-loop run in the design's batches (lanes), measured with
#: ``/usr/bin/time auvdepth design-gains --rate 0.05 [--environment realistic --env-seeds 1,2] --generations 2
#: --population 10 --montecarlo 3`` (user + sys: 1.7 s for 2.73e4 simulated s, 3.1 s for 3.36e4 with the
#: environment) on this project's 2-core machine (AVX-512, load 4), build cache warm; a rough guide for
#: :func:`workload`, not a promise (a busier machine runs slower, a first compile adds about a minute).
CPU_PER_SIMULATED_S = {"plain": 6e-5, "environment": 1e-4}


def workload(ds: DesignSettings) -> dict:
    """What a design runs, counted before it starts: ``candidates`` (the prototype and ``generations x
    population``), closed-loop ``runs`` and ``simulated_s`` over every speed, an ``estimate_s`` of CPU time
    from :data:`CPU_PER_SIMULATED_S`, and ``certificates`` (``--min-step``: at most ``n_verify`` per speed)."""
    candidates = 1 + ds.generations * ds.population
    seeds = len(ds.env_seeds) if ds.environment is not None else 1
    per_rate = candidates * (seeds * 300.0 + 100.0 + ds.n_montecarlo * 300.0)     # composite, dive, Monte Carlo
    simulated = per_rate * len(ds.rates)
    kind = "environment" if ds.environment is not None else "plain"
    return {"candidates": candidates, "runs": candidates * len(ds.rates) * (seeds + 1 + ds.n_montecarlo),
            "simulated_s": simulated, "estimate_s": simulated * CPU_PER_SIMULATED_S[kind],
            "certificates": ds.n_verify * len(ds.rates) if ds.min_step is not None else 0}


def _to_gains(z, box: dict) -> dict:
    """Search vector (log of each gain, theta_max itself) -> gains, clipped to ``box`` (:func:`search_box`)."""
    g = {}
    for v, (name, (lo, hi)) in zip(z, box.items(), strict=True):
        g[name] = float(np.clip(math.exp(v) if name != "theta_max" else v, lo, hi))
    return g


def _start(proto: dict, box: dict, sigma0: float) -> tuple:
    """Mean, spread and spread floor of the first generation in the search vector's coordinates (log gains:
    ``sigma0``, floor 0.05; theta_max in rad: 0.1, floor 0.01)."""
    lin = [name == "theta_max" for name in box]
    mean = np.array([proto[k] if is_lin else math.log(proto[k]) for k, is_lin in zip(box, lin, strict=True)])
    return mean, np.where(lin, 0.1, sigma0), np.where(lin, 0.01, 0.05)


def design_gains(vehicle, ds: DesignSettings, progress=None) -> dict:
    """Choose k1, k2, k3 and theta_max of ``backstepping-ndo-rate`` for ``ds.rates`` by cross-entropy search;
    with an environment the NDO gain L too (:func:`search_box`), from the L the run would fly.

    Parameters
    ----------
    vehicle : Vehicle
    ds : DesignSettings
    progress : callable, optional
        ``progress(generation, best_cost)`` after each generation.

    Returns
    -------
    dict
        ``best`` and ``prototype`` (each as :func:`evaluate_candidates` gives it),
        ``rates``, ``evaluated`` (number of candidates), ``searched`` (False for ``generations`` 0: ``best``
        is the prototype, not a design) and ``settings``.
    """
    ds.validate()
    rng, box = np.random.default_rng(ds.seed), search_box(ds)
    proto = {k: PROTOTYPE_GAINS.get(k, flown_defaults(ds)[k]) for k in box}   # L: the one the run would fly
    mean, sigma, floor = _start(proto, box, ds.sigma0)
    best = evaluate_candidates(vehicle, [proto], ds)[0]
    prototype, evaluated, pool = best, 1, [best]
    for gen in range(ds.generations):
        Z = mean + sigma * rng.standard_normal((ds.population, len(box)))
        cands = evaluate_candidates(vehicle, [_to_gains(z, box) for z in Z], ds)
        evaluated += len(cands)
        pool += cands
        order = np.argsort([c["cost"] for c in cands])
        if cands[order[0]]["cost"] < best["cost"]:
            best = cands[order[0]]
        elite = Z[order[: ds.elite]]
        # Mean moves to the elite; the spread follows it but never collapses below a floor.
        mean, sigma = elite.mean(axis=0), np.maximum(elite.std(axis=0), floor)
        if progress:
            progress(gen + 1, best["cost"])
    out = {"rates": list(ds.rates), "best": best, "prototype": prototype, "evaluated": evaluated,
           "searched": ds.generations > 0,
           "settings": dict(dataclasses.asdict(dataclasses.replace(ds, environment=None)),
                            environment=ds.environment.name if ds.environment is not None else None)}
    if ds.min_step is not None:
        out.update(certified_choice(vehicle, pool, ds))
    return out


def certified_steps(vehicle, gains: dict, ds: DesignSettings) -> dict:
    """The certified reference step (m) of ``gains`` at each rate of ``ds`` (``check-gains``'s ``step_m``)."""
    steps = {}
    for rate in ds.rates:
        out = check_rate_law(vehicle, gains, rate, default_bounds()["u_max"], max_enclosed=ds.verify_boxes,
                             progress=None)
        steps[str(rate)] = out["region"]["step_m"] if out["region"] else 0.0
    return steps


def certified_choice(vehicle, pool: list, ds: DesignSettings) -> dict:
    """The cheapest of the ``ds.n_verify`` cheapest distinct candidates whose certified step is >= ``ds.min_step``.

    Returns
    -------
    dict
        ``best`` (replaced by the certified candidate when one is found), ``min_step_met``,
        ``certified_step_m`` (per rate, of the chosen candidate or of the best tried) and ``verified``
        (cost and certified steps of each candidate tried).
    """
    tried, seen = [], set()
    for cand in sorted(pool, key=lambda c: c["cost"]):
        key = tuple(round(v, 6) for v in cand["gains"].values())
        if key in seen:
            continue
        seen.add(key)
        steps = certified_steps(vehicle, cand["gains"], ds)
        tried.append({"gains": cand["gains"], "cost": cand["cost"], "certified_step_m": steps})
        if min(steps.values()) >= ds.min_step:
            return {"best": cand, "min_step_met": True, "certified_step_m": steps, "verified": tried}
        if len(tried) >= ds.n_verify:
            break
    top = max(tried, key=lambda t: min(t["certified_step_m"].values()))
    return {"min_step_met": False, "certified_step_m": top["certified_step_m"], "verified": tried}


#: Shifter speeds ``--min-rate`` tries, fastest first (m/s).
MIN_RATE_LADDER = (0.05, 0.04, 0.03, 0.025, 0.02, 0.015, 0.01)
#: What "holds" means for ``--min-rate``: issue 20's requirements at 0.02 m/s, on every seed.
HOLD_RMS_M, HOLD_MAX_M, HOLD_AT_RATE = 0.10, 0.90, 0.30


def holds(composite_metrics: dict) -> bool:
    """Whether a candidate's composite runs meet :data:`HOLD_RMS_M` (worst seed), :data:`HOLD_MAX_M` and
    :data:`HOLD_AT_RATE`, none failing."""
    c = composite_metrics
    worst_rms = c.get("max_rms_error_m", c["rms_error_m"])
    at_rate = c.get("at_rate_fraction_after_150s")
    return (not c["failed"] and worst_rms <= HOLD_RMS_M and c["max_abs_error_m"] <= HOLD_MAX_M
            and (at_rate is None or at_rate <= HOLD_AT_RATE))


def slowest_rate(vehicle, gains: dict, ds: DesignSettings) -> dict:
    """The slowest speed of :data:`MIN_RATE_LADDER` down to which ``gains`` hold (:func:`holds`), and each step.

    Returns
    -------
    dict
        ``min_rate_m_s`` (None if not even the fastest holds) and ``ladder``: per speed tried, the
        composite metrics and whether it holds; the ladder stops at the first speed that does not.
    """
    quick = dataclasses.replace(ds, n_montecarlo=0)
    ladder, slowest = [], None
    for rate in MIN_RATE_LADDER:
        c = evaluate_at_rate(vehicle, [gains], rate, quick)[0]["composite"]
        ok = holds(c)
        ladder.append({"rate_m_s": rate, "holds": ok, **c})
        if not ok:
            break
        slowest = rate
    return {"min_rate_m_s": slowest, "ladder": ladder}


def gains_argument(gains: dict) -> str:
    """Gains in the ``--gains`` format: ``k1=..,k2=..,...``."""
    return ",".join(f"{k}={v:.4g}" for k, v in gains.items())
