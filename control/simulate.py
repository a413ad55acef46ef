"""Closed-loop simulation settings, inputs of the step function, and the interpreted reference path.

:class:`SimSettings` holds everything a run needs besides the vehicle and the
reference; :func:`step_inputs` turns it into the numeric inputs of
:func:`auvdepth.control.closed_loop.closed_loop_step`, which both the
interpreted path here and the generated C path (:mod:`auvdepth.codegen.runner`)
consume, so the two agree to rounding.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import InputError, positive_int
from ..model.dynamics import STATE_NAMES
from ..model.openloop import MAX_RK4_STEP
from ..model.parameters import PARAM_NAMES, Vehicle
from . import laws
from .closed_loop import FAIL_CODES, N_Y, OPT_NAMES, OUTPUT_NAMES, closed_loop_step
from .reference import Reference

#: x_m_rate_max used for the paper's ideal (instantaneous) counterweight.
IDEAL_RATE = 1e9


@dataclasses.dataclass
class SimSettings:
    """Settings of one closed-loop run (all SI).

    Attributes
    ----------
    controller : str
        ``backstepping-ndo``, ``backstepping`` (no NDO), ``los-pid``, ``pid`` or
        ``backstepping-ndo-rate`` (the rate-aware law; gain L = 0 switches its NDO off).
    dt : float
        Control period and RK4 step, s.
    t_final : float
        Final time, s.
    substeps : int
        RK4 sub-steps per control period (compile-time for generated code).
    gains : dict
        Gain overrides by name (see ``laws.GAIN_NAMES``); missing ones take ``laws.DEFAULT_GAINS``.
    fq_scale, gq_scale : float
        The controller's f_q and g_q are the nominal ones times these (model error, Fig. 9-10).
    pitch_torque : float
        Constant unmodelled pitch moment on the plant, N m.
    buoyancy_offset : float
        Plant buoyancy minus weight, N.
    ideal_actuator : bool
        Counterweight without rate limit (the paper's actuator).
    x_m_rate_max : float or None
        Shifter speed, m/s; None = the vehicle file's.
    x0 : sequence or None
        Initial 6-DOF state (12); None = all zero (at the surface, at rest; paper Section 4).
    x_m0 : float or None
        Initial counterweight position, m; None: centred (x_m = 0), or the
        nearest end of the travel if 0 is outside it.
    pitch_limit_deg : float
        A run whose |theta| exceeds this stops and is reported (J2 of eq. 1 is singular at 90 deg).
    depth_max : float
        A run deeper than this stops (m).
    depth_min : float
        A run above this (z < depth_min, i.e. out of the water) stops (m).
    g_q_min_frac : float
        Guard: |g_q| is kept >= this fraction of W/(I_yy - M_qdot) (|theta| ~ 84 deg at 0.1).
    plant_params : dict
        Plant parameter overrides (the controller keeps the nominal vehicle).
    decimate : int
        Keep every ``decimate``-th sample of the time series.
    """

    controller: str = "backstepping-ndo"
    dt: float = 0.01
    t_final: float = 300.0
    substeps: int = 1
    gains: dict = dataclasses.field(default_factory=dict)
    fq_scale: float = 1.0
    gq_scale: float = 1.0
    pitch_torque: float = 0.0
    buoyancy_offset: float = 0.0
    ideal_actuator: bool = False
    x_m_rate_max: float | None = None
    x0: tuple | None = None
    x_m0: float | None = None
    pitch_limit_deg: float = 80.0
    depth_max: float = 100.0
    depth_min: float = -0.1
    g_q_min_frac: float = 0.1
    plant_params: dict = dataclasses.field(default_factory=dict)
    decimate: int = 1

    @property
    def n_steps(self) -> int:
        """Number of control periods."""
        return int(round(self.t_final / self.dt))


def uncertainty_scales(uncertainty: float) -> tuple[float, float]:
    """The ``--uncertainty F`` shorthand: the controller's f_q x (1 + F) and g_q x (1 - F).

    Parameters
    ----------
    uncertainty : float
        Relative model error F in [0, 1).

    Returns
    -------
    tuple
        ``(fq_scale, gq_scale)``.

    Notes
    -----
    Opposite directions on purpose: scaling f_q and g_q by the same factor
    gives the same x_G at an equilibrium (f_q + g_q x_G = 0), so it leaves no
    steady-state error to remove (seed-notes.md).
    """
    if not (math.isfinite(uncertainty) and 0 <= uncertainty < 1):
        raise InputError(f"--uncertainty {uncertainty:g} must be in [0, 1)")
    return 1.0 + uncertainty, 1.0 - uncertainty


def gain_vector(controller: str, overrides: dict | None = None) -> np.ndarray:
    """Gain vector of ``controller`` with ``overrides`` applied.

    Parameters
    ----------
    controller : str
    overrides : dict, optional
        Gains by name.

    Returns
    -------
    numpy.ndarray
        Length ``laws.N_GAINS``.
    """
    fam = laws.family(controller)
    names = laws.GAIN_NAMES[fam]
    vals = dict(laws.DEFAULT_GAINS[fam])
    for k, v in (overrides or {}).items():
        if k not in names:
            raise InputError(f"unknown gain '{k}' for controller {controller}; its gains are {', '.join(names)}")
        lower_ok = 0.0 if laws.zero_ok(controller, k) else None
        if not (isinstance(v, (int, float)) and math.isfinite(v) and (v > 0 or (lower_ok is not None and v == 0))):
            need = "a non-negative" if lower_ok is not None else "a positive"
            raise InputError(f"gain {k} = {v!r} must be {need} finite number")
        vals[k] = float(v)
    g = np.zeros(laws.N_GAINS)
    g[: len(names)] = [vals[n] for n in names]
    return g


def run_gains(vehicle: Vehicle, controller: str, overrides: dict | None = None) -> np.ndarray:
    """Gain vector of a run: defaults, the backstepping U0 from the vehicle file, then ``overrides``.

    Parameters
    ----------
    vehicle : Vehicle
    controller : str
    overrides : dict, optional

    Returns
    -------
    numpy.ndarray
        As :func:`gain_vector`; the law's U0 (eq. 18b) is the vehicle's operating
        speed unless a ``U0`` override is given.
    """
    gains = dict(overrides or {})
    if laws.family(controller) == "backstepping":
        gains.setdefault("U0", vehicle["U0"])
    return gain_vector(controller, gains)


def validate_settings(s: SimSettings, check_memory: bool = True) -> None:
    """Raise :class:`InputError` for settings no run can use.

    Parameters
    ----------
    s : SimSettings
    check_memory : bool
        Refuse a run whose stored time series would exceed :data:`MAX_STORED_BYTES`
        (a batch checks its own storage instead).
    """
    laws.check_controller(s.controller)
    for name in ("dt", "t_final"):
        v = getattr(s, name)
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"--{name.replace('_', '-')} must be a positive number of seconds, got {v:g}")
    if s.dt > s.t_final:
        raise InputError(f"--dt {s.dt:g} s is longer than --t-final {s.t_final:g} s")
    positive_int(s.substeps, "--substeps")
    # RK4 on this plant is stable to about 0.15-0.2 s (fast sway/roll modes at high lateral speed,
    # tests/test_numerics.py); refuse an RK4 step beyond a safe 0.05 s.
    if s.dt / s.substeps > MAX_RK4_STEP:
        raise InputError(f"--dt {s.dt:g} s per RK4 step is beyond the stable step of RK4 for this model "
                         f"(use dt <= {MAX_RK4_STEP:g} s, or --substeps {math.ceil(s.dt / MAX_RK4_STEP)})")
    if not (math.isfinite(s.pitch_limit_deg) and 0 < s.pitch_limit_deg < 90):
        raise InputError(f"--pitch-limit {s.pitch_limit_deg:g} must be between 0 and 90 deg "
                         f"(the Euler angles of eq. 1 are singular at 90 deg)")
    for name in ("pitch_torque", "buoyancy_offset", "depth_max", "depth_min") + (("x_m0",) if s.x_m0 is not None
                                                                                  else ()):
        if not math.isfinite(getattr(s, name)):
            raise InputError(f"--{name.replace('_', '-')} must be a finite number, got {getattr(s, name)}")
    if s.controller in ("backstepping-ndo", laws.RATE_LAW):
        L = gain_vector(s.controller, s.gains)[laws.GAIN_NAMES["backstepping"].index("L")]
        if L * s.dt >= 1.0:
            raise InputError(f"the NDO gain L = {L:g} with a control period dt = {s.dt:g} s gives L dt = "
                             f"{L * s.dt:.3g} >= 1: the discrete NDO (eq. 14, forward Euler) would oscillate or "
                             f"diverge; use a smaller L or dt < {1 / L:.3g} s")
    for name in ("fq_scale", "gq_scale"):
        v = getattr(s, name)
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"--{name.replace('_', '-')} must be a positive factor, got {v:g}")
    positive_int(s.decimate, "--decimate")
    stored = s.n_steps // s.decimate * (13 + N_Y) * 8
    if check_memory and stored > MAX_STORED_BYTES:
        raise InputError(f"a run of {s.t_final:g} s at dt = {s.dt:g} s would store {stored / 1e9:.3g} GB of time "
                         f"series; shorten the run or keep every k-th sample (sim --decimate "
                         f"{math.ceil(stored / MAX_STORED_BYTES) * s.decimate})")
    if s.x0 is not None and len(s.x0) != 12:
        raise InputError(f"initial state needs 12 values ({', '.join(STATE_NAMES)}), got {len(s.x0)}")


#: Largest time series a single run may store (bytes); see validate_settings.
MAX_STORED_BYTES = 2_000_000_000


def step_inputs(vehicle: Vehicle, ref: Reference, s: SimSettings) -> dict:
    """Numeric inputs of the step function that stay fixed during a run.

    Parameters
    ----------
    vehicle : Vehicle
        Nominal vehicle (the controller's model and the plant's default).
    ref : Reference
    s : SimSettings

    Returns
    -------
    dict
        ``x0``, ``xc0``, ``ref``, ``gains``, ``unc``, ``dist``, ``p``, ``opts`` as numpy arrays.
    """
    validate_settings(s, check_memory=False)            # storage is checked by whoever stores
    p = dict(vehicle.params)
    for k, v in s.plant_params.items():
        if k not in p:
            raise InputError(f"unknown plant parameter '{k}'")
        p[k] = float(v)
    rate = IDEAL_RATE if s.ideal_actuator else (vehicle["x_m_rate_max"] if s.x_m_rate_max is None
                                                else s.x_m_rate_max)
    if not (rate > 0 and math.isfinite(rate)):
        raise InputError(f"--rate must be a positive speed in m/s, got {rate:g}")
    W = (vehicle["m_h"] + vehicle["m_m"]) * vehicle["g"]
    g_q_min = s.g_q_min_frac * W / (vehicle["I_yy"] - vehicle["M_qdot"])
    opts = dict(dt=s.dt, x_m_rate_max=rate, use_ndo=1.0, n_prop=vehicle["n0"],
                pitch_limit=math.radians(s.pitch_limit_deg), depth_max=s.depth_max, depth_min=s.depth_min,
                g_q_min=g_q_min)
    if s.x_m0 is None:
        x_m0 = min(max(0.0, vehicle["x_m_min"]), vehicle["x_m_max"])
    elif vehicle["x_m_min"] <= s.x_m0 <= vehicle["x_m_max"]:
        x_m0 = float(s.x_m0)
    else:
        raise InputError(f"--x-m0 {s.x_m0:g} m is outside the counterweight travel "
                         f"[{vehicle['x_m_min']:g}, {vehicle['x_m_max']:g}] m")
    x0 = np.zeros(12) if s.x0 is None else np.asarray(s.x0, dtype=float)
    gains = run_gains(vehicle, s.controller, s.gains)
    xc0 = np.zeros(laws.N_XC)
    xc0[1] = x_m0
    if laws.has_ndo(s.controller):
        L = gains[laws.GAIN_NAMES["backstepping"].index("L")]
        xc0[0] = laws.ndo_state_for(0.0, x0[STATE_NAMES.index("q")], L)     # d_hat(0) = 0
    return {"x0": x0, "xc0": xc0, "ref": ref.table(), "gains": gains,
            "unc": np.array([s.fq_scale, s.gq_scale]), "dist": np.array([s.pitch_torque, s.buoyancy_offset]),
            "p": np.array([p[n] for n in PARAM_NAMES]), "opts": np.array([opts[n] for n in OPT_NAMES])}


@dataclasses.dataclass
class SimResult:
    """Time series of one run.

    Attributes
    ----------
    t : numpy.ndarray
        Sample times, s: ``t[k] = k decimate dt``, the state at ``t[k]`` and the
        diagnostics of the step from ``t[k]`` (so the last row of a completed
        run is at t_final - dt).  A failed run has one more row: the failing
        state at ``fail_time`` with the diagnostics of the step that led to it.
    x : numpy.ndarray
        States, shape (n, 12), columns :data:`auvdepth.model.STATE_NAMES`.
    y : numpy.ndarray
        Diagnostics, shape (n, N_Y), columns :data:`auvdepth.control.closed_loop.OUTPUT_NAMES`.
    fail_code : int
        0 if the run completed; else the code of :data:`FAIL_CODES`.
    fail_time : float
        Time at which the failing state is reached (end of the failing step; NaN if none).
    settings : SimSettings
    reference : Reference
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    fail_code: int
    fail_time: float
    settings: SimSettings
    reference: Reference

    def col(self, name: str) -> np.ndarray:
        """A state or diagnostic column by name."""
        if name in STATE_NAMES:
            return self.x[:, STATE_NAMES.index(name)]
        return self.y[:, OUTPUT_NAMES.index(name)]

    def write_csv(self, path) -> None:
        """Write the time series as CSV; the header names each column and its unit.

        Parameters
        ----------
        path : str or pathlib.Path
        """
        from ..model.dynamics import STATE_UNITS
        from .closed_loop import OUTPUT_UNITS
        header = (["t [s]"] + [f"{n} [{u}]" for n, u in zip(STATE_NAMES, STATE_UNITS)]
                  + [f"{n} [{OUTPUT_UNITS[n]}]" for n in OUTPUT_NAMES])
        data = np.column_stack([self.t, self.x, self.y])
        np.savetxt(path, data, delimiter=",", header=",".join(header), comments="", fmt="%.10g")

    def failure_message(self) -> str | None:
        """One line describing the failure, or None."""
        if not self.fail_code:
            return None
        last = self.x[-1]
        state = ", ".join(f"{n}={v:.4g}" for n, v in zip(STATE_NAMES, last))
        return (f"simulation stopped at t = {self.fail_time:.2f} s: {FAIL_CODES.get(self.fail_code, '?')} "
                f"(state after the step: {state})")


def simulate_interpreted(vehicle: Vehicle, ref: Reference, s: SimSettings) -> SimResult:
    """Run the closed loop by calling the CasADi step function from a Python loop.

    The reference path for checking the generated code (about 25 us a step; ``auvdepth bench``).

    Parameters
    ----------
    vehicle : Vehicle
    ref : Reference
    s : SimSettings

    Returns
    -------
    SimResult
        Stops at the first step whose failure code is non-zero; the last row
        is then the failing state (see :class:`SimResult`).
    """
    import casadi as ca
    validate_settings(s)
    inp = step_inputs(vehicle, ref, s)
    step = closed_loop_step(vehicle, s.controller, s.substeps)
    n = s.n_steps
    # Inputs fixed during the run are converted to DM once and the state stays a DM between steps:
    # converting numpy arrays on every call would cost ~4x the evaluation itself.
    fixed = [ca.DM(inp[k]) for k in ("ref", "gains", "unc", "dist", "p", "opts")]
    x, xc = ca.DM(inp["x0"]), ca.DM(inp["xc0"])
    ts, xs, ys = [], [], []
    fail, t_fail = 0, math.nan
    for k in range(n):
        t = k * s.dt
        x_next, xc_next, y = step.call([x, xc, ca.DM(t)] + fixed)
        code = float(y[N_Y - 1])
        if k % s.decimate == 0:
            ts.append(t), xs.append(x), ys.append(y)
        if code:                                            # the failing state, at t + dt (see SimResult)
            fail, t_fail = int(code), t + s.dt
            ts.append(t_fail), xs.append(x_next), ys.append(y)
            break
        x, xc = x_next, xc_next
    xs = np.array(ca.horzcat(*xs)).T if xs else np.zeros((0, 12))
    ys = np.array(ca.horzcat(*ys)).T if ys else np.zeros((0, N_Y))
    return SimResult(np.array(ts), xs, ys.reshape(-1, N_Y), fail, t_fail, s, ref)
