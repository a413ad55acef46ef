"""Solve the optimal-control bound (:mod:`auvdepth.control.optimal_bound`), verify it by replay, report it.

:func:`solve_bound` warm-starts ipopt (mumps, exact Hessian) from the rate-aware law's run at the same
shifter speed, solves with rho = 1e-4 then from that solution with rho = 1e-6, and replays the optimum on
the full 12-state model at the sim's dt with a time-varying LQR correction (:mod:`.replay`). The bound is
reported as failed if ipopt did not converge or the replay's RMS differs from the optimum's by more than
:data:`REPLAY_TOLERANCE`.
"""

from __future__ import annotations

import dataclasses
import json
import time

import casadi as ca
import numpy as np

from ....control.gains import RATE_LAW
from ....control.optimal_bound import IS, N_S, SHOOTING_STATES, BoundGrid, BoundProblem, bound_problem
from ....control.reference import Reference
from ....model.dynamics import IX
from ....model.parameters import Vehicle
from ...simulation.metrics import compute_metrics
from ...simulation.provenance import CSV_PREFIX, CSV_RECORD_KEY, run_record
from ...simulation.settings import SimSettings, initial_counterweight
from ...simulation.simulate import simulate
from .replay import ReplayResult, stabilised_replay

#: The regularisation continuation of the prototype (started at 1e-6, ipopt stalled at 0.02 m/s).
RHO_STEPS = (1e-4, 1e-6)
#: Largest relative difference of the replay's RMS from the optimum's for a verified bound...
REPLAY_TOLERANCE = 0.01
#: ...or absolute, m: below a micron the RMS of a bound is integration noise (the 20 m dive's optimum
#: arrives within the unscored 60 s and holds: its RMS is ~0.2 um, its replay's ~0.3 um).
REPLAY_FLOOR_M = 1e-6
#: ipopt's iteration limit per continuation step.
MAX_ITER = 3000
#: The ipopt options of the bound (mumps, exact Hessian; tolerances on the objective in mm^2).
IPOPT_OPTIONS = {"linear_solver": "mumps", "hessian_approximation": "exact", "tol": 1e-8,
                 "acceptable_tol": 1e-6, "max_iter": MAX_ITER, "print_level": 0, "mu_strategy": "adaptive",
                 "sb": "yes"}
#: Further options of the continuation's later steps: start from the previous solution and its multipliers.
WARM_OPTIONS = {"warm_start_init_point": "yes", "mu_init": 1e-6, "warm_start_bound_push": 1e-9,
                "warm_start_mult_bound_push": 1e-9, "warm_start_slack_bound_push": 1e-9}


@dataclasses.dataclass
class BoundResult:
    """The bound of one scenario and shifter speed.

    Attributes
    ----------
    rate : float
        Shifter speed, m/s.
    grid : BoundGrid
    rms_m, max_abs_m : float
        RMS and max |e| of the optimum over the metrics window (at the RK4 points), m.
    status : list of str
        ipopt's return status per continuation step.
    converged : bool
        Every step ended in Solve_Succeeded (or Solved_To_Acceptable_Level).
    regularisation_share : float
        The rho term's share of the final objective.
    iterations : list of int
    solve_s : float
        Wall time of the solves, s.
    t, nodes, v_m : numpy.ndarray
        Node times, node states (n + 1, 10), rates (n).
    t_points, z_points, e_points : numpy.ndarray
        RK4 points of the optimum: times, depth, error.
    law_rms_m : float
        The warm-start law's RMS over the same window (the dt = 0.01 run), m.
    replay : ReplayResult
    """

    rate: float
    grid: BoundGrid
    rms_m: float
    max_abs_m: float
    status: list
    converged: bool
    regularisation_share: float
    iterations: list
    solve_s: float
    t: np.ndarray
    nodes: np.ndarray
    v_m: np.ndarray
    t_points: np.ndarray
    z_points: np.ndarray
    e_points: np.ndarray
    law_rms_m: float
    replay: ReplayResult

    @property
    def replay_disagreement(self) -> float:
        """Relative difference of the replay's RMS from the optimum's, both at the optimum's RK4 points."""
        return abs(self.replay.rms_on_grid_m - self.rms_m) / self.rms_m

    @property
    def verified(self) -> bool:
        """Converged, and the replay agrees within :data:`REPLAY_TOLERANCE` (or :data:`REPLAY_FLOOR_M`)."""
        close = abs(self.replay.rms_on_grid_m - self.rms_m) <= REPLAY_FLOOR_M
        return self.converged and (self.replay_disagreement <= REPLAY_TOLERANCE or close)

    def summary(self) -> dict:
        """JSON-ready summary (no time series)."""
        return {"rate_m_s": self.rate, "rms_error_m": self.rms_m, "max_abs_error_m": self.max_abs_m,
                "ipopt_status": self.status, "iterations": self.iterations, "converged": self.converged,
                "regularisation_share": self.regularisation_share, "solve_s": self.solve_s,
                "grid": {"interval_s": self.grid.interval_s, "rk4_step_s": self.grid.rk4_step_s,
                         "t_final_s": self.grid.t_final, "metrics_from_s": self.grid.metrics_from_s,
                         "n_intervals": self.grid.n_intervals},
                # the bound is the verified replay's (at the sim's dt), as in the record and `figures`
                "bound_rms_m": self.replay.rms_m, "bound_max_abs_m": self.replay.max_abs_m,
                "rate_aware_law_rms_error_m": self.law_rms_m,
                "law_over_bound": ratio_to_bound(self.law_rms_m, self.replay.rms_m),
                "replay": self.replay.summary(), "replay_disagreement": self.replay_disagreement,
                "verdict": "verified" if self.verified else "failed"}


def ratio_to_bound(rms_m: float, bound_rms_m: float) -> float | None:
    """A run's RMS over the bound's: the bound is the verified replay's RMS at the sim's dt
    (:attr:`ReplayResult.rms_m`, the record's ``bound_rms_m``), not the optimum's at its RK4 points; None for a
    bound within :data:`REPLAY_FLOOR_M` of zero (the 20 m dive), where a ratio means nothing."""
    return rms_m / bound_rms_m if bound_rms_m > REPLAY_FLOOR_M else None


@dataclasses.dataclass(frozen=True)
class PerturbedPlant:
    """A plant other than the nominal vehicle at rest: e.g. one run's draw of a Monte Carlo study
    (:func:`auvdepth.scripts.studies.robustness.plants.draw_samples`), for the bound of that plant."""

    params: dict
    """Plant parameters by name (those of the vehicle file that the draw changed; the rest stay nominal)."""
    buoyancy_offset: float = 0.0
    """Buoyancy minus weight, N (the draw's residual after ballasting)."""
    pitch_torque: float = 0.0
    """Constant pitch moment, N m."""
    x0: tuple | None = None
    """Initial 12-state (None: at rest at the surface)."""

    @property
    def disturbance(self) -> tuple:
        """The plant's ``dist`` input: (pitch torque, buoyancy offset)."""
        return (self.pitch_torque, self.buoyancy_offset)


def law_run(vehicle: Vehicle, ref: Reference, rate: float, t_final: float, controller: str = RATE_LAW,
            plant: PerturbedPlant | None = None):
    """The warm-start run: ``controller`` (default gains; nominal plant from rest unless ``plant``) at this speed."""
    extra = {} if plant is None else {"plant_params": dict(plant.params), "buoyancy_offset": plant.buoyancy_offset,
                                      "pitch_torque": plant.pitch_torque, "x0": plant.x0}
    return simulate(vehicle, ref, SimSettings(controller=controller, t_final=t_final, x_m_rate_max=rate, **extra))


def warm_start(problem: BoundProblem, run, rate: float) -> np.ndarray:
    """Decision vector sampled from a closed-loop run at the node times (v_m from the x_m differences)."""
    grid = problem.grid
    t_nodes = np.arange(grid.n_intervals + 1) * grid.interval_s
    nodes = np.empty((len(t_nodes), N_S))
    for i, name in enumerate(SHOOTING_STATES):
        col = run.col("x_m") if name == "x_m" else run.x[:, IX[name]]
        nodes[:, i] = np.interp(t_nodes, run.t, col)
    nodes[0] = problem.lbx[:N_S]                     # the fixed initial node
    v_m = np.clip(np.diff(nodes[:, IS["x_m"]]) / grid.interval_s, -rate, rate)
    return problem.pack(nodes, v_m)


def _solve(problem: BoundProblem, w0: np.ndarray):
    """ipopt over :data:`RHO_STEPS`; return (solution, statuses, iterations, wall seconds)."""
    statuses, iterations, w, multipliers = [], [], w0, {}
    t0 = time.perf_counter()
    for i, rho in enumerate(RHO_STEPS):
        options = IPOPT_OPTIONS if i == 0 else {**IPOPT_OPTIONS, **WARM_OPTIONS}
        solver = ca.nlpsol("bound", "ipopt", problem.nlp, {"ipopt": options, "print_time": False})
        sol = solver(x0=w, p=rho, lbx=problem.lbx, ubx=problem.ubx, lbg=problem.lbg, ubg=problem.ubg, **multipliers)
        stats = solver.stats()
        statuses.append(stats["return_status"])
        iterations.append(int(stats["iter_count"]))
        w = np.array(sol["x"]).ravel()
        multipliers = {"lam_g0": sol["lam_g"], "lam_x0": sol["lam_x"]}
    return w, statuses, iterations, time.perf_counter() - t0


def optimum_points(problem: BoundProblem, w: np.ndarray):
    """The optimum at its RK4 points: times, shooting states (n*substeps, 10)."""
    nodes, v_m = problem.unpack(w)
    n = problem.grid.n_intervals
    pts = problem.interval.map(n)(nodes[:n].T, v_m[None, :], problem.z_d.T, problem.weights.T)[2]
    states = np.array(pts).T                     # the mapped calls side by side: interval by interval
    return problem.grid.sample_times().ravel(), states


def solve_bound(vehicle: Vehicle, ref: Reference, rate: float, grid: BoundGrid, replay_dt: float = 0.01,
                plant: PerturbedPlant | None = None, warm_rate: float | None = None) -> BoundResult:
    """Solve, verify and measure the bound (see the module docstring).

    ``plant``: solve it for that plant (parameters, disturbance, initial state) instead of the nominal vehicle
    at rest; the warm start is the law flying it (the law's model stays the nominal ``vehicle``), at
    ``warm_rate`` (default ``rate``: a faster shifter's run is a better start where the law loses the plant).
    """
    x_m0 = initial_counterweight(vehicle, None)
    plant_vehicle = vehicle if plant is None else vehicle.replace(**plant.params)
    disturbance = (0.0, 0.0) if plant is None else plant.disturbance
    problem = bound_problem(plant_vehicle, ref, rate, grid, x_m0=x_m0, disturbance=disturbance,
                            start=None if plant is None else plant.x0)
    run = law_run(vehicle, ref, warm_rate or rate, grid.t_final, plant=plant)
    w, statuses, iterations, wall = _solve(problem, warm_start(problem, run, rate))
    t_pts, states = optimum_points(problem, w)
    e = states[:, IS["z"]] - problem.z_d.ravel()
    window = t_pts >= grid.metrics_from_s - 1e-9
    tracking = float(problem.tracking_cost(w))
    reg = float(problem.regularisation(w, RHO_STEPS[-1]))
    nodes, v_m = problem.unpack(w)
    replay = stabilised_replay(plant_vehicle, ref, problem, nodes, v_m, rate, replay_dt, disturbance)
    ok = {"Solve_Succeeded", "Solved_To_Acceptable_Level"}
    return BoundResult(rate=rate, grid=grid, rms_m=float(np.sqrt(np.mean(e[window] ** 2))),
                       max_abs_m=float(np.max(np.abs(e[window]))), status=statuses,
                       converged=all(s in ok for s in statuses), regularisation_share=reg / (tracking + reg),
                       iterations=iterations, solve_s=wall, t=np.arange(grid.n_intervals + 1) * grid.interval_s,
                       nodes=nodes, v_m=v_m, t_points=t_pts, z_points=states[:, IS["z"]], e_points=e,
                       law_rms_m=float(compute_metrics(run, grid.metrics_from_s)["rms_error_m"]), replay=replay)


def write_bound_run(path, result: BoundResult, vehicle: Vehicle, ref: Reference, scenario: str):
    """Write the bound's replay as a saved run (the CSV of ``sim``; ``auvdepth plot`` overlays it).

    The record is ``sim``'s (:func:`~auvdepth.scripts.simulation.provenance.run_record`) of the replay's
    settings (their controller is the warm start's law), plus ``label`` (the legend of ``plot``) and
    ``bound`` (:meth:`BoundResult.summary`). Returns the path.
    """
    run = result.replay.run
    record = run_record(vehicle, ref, run.settings, "bound replay", scenario)
    record["label"] = f"optimal bound ({result.rate:g} m/s)"
    record["bound"] = result.summary()
    head = "\n".join(CSV_PREFIX + line for line in (
        f"auvdepth {record['auvdepth_version']} optimal-control bound of {scenario} at {result.rate:g} m/s "
        f"(stabilised replay of the optimum on the full model; the settings' controller is the warm start's)",
        f"{CSV_RECORD_KEY}: " + json.dumps(record, separators=(",", ":"))))
    run.write_csv(path, head=head)
    return path
