"""State estimators between a vehicle's sensors and its law, written symbolically for code generation.

An estimator is one CasADi function, called once per control period by the
environment driver (``codegen/env_driver.c``, its interpreted twin
``auvdepth.scripts.simulation.env_simulate`` and the embedded export)::

    env_est(meas, mean, fresh, xe, first, epar) -> (m_hat, xe_next)

``meas``
    the newest reading of each channel (:data:`CHANNELS`);
``mean``
    the same channels with the IMU's averaged over its newest
    ``imu_average`` samples (the samples taken since the last control period);
``fresh``
    per sensor group (depth, IMU, DVL) 1 if a new sample arrived since the
    last control period, else 0: a lost DVL ping is a missing measurement
    (no update), never a held value;
``xe``
    the estimator's state (:data:`EST_STATE_NAMES`), ``first`` = 1 at the
    first control period (the state is then set from the readings);
``epar``
    the tuning (:data:`EST_PARAM_NAMES`), computed from the environment file's
    noise levels and rates by :func:`estimator_parameters`, so a changed
    sensor gives a retuned filter without a rebuild.

``m_hat`` are the channel values the law reads.  Estimators are registered in
:data:`ESTIMATORS` (``--estimator none|NAME``).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable

import casadi as ca

from ..errors import InputError
from .registry import Registry

#: Measured channels, in the driver's order (the same tuple as environment_loop.CHANNELS).
CHANNELS = ("z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
N_CH = len(CHANNELS)
#: Sensor groups, in the order of ``fresh``.
GROUPS = ("depth_sensor", "imu", "dvl")
#: The estimator state (one layout for every estimator; ``none`` keeps it at 0).
EST_STATE_NAMES = ("phi", "theta", "p", "q", "r", "z", "w", "u", "v")
N_XE = len(EST_STATE_NAMES)
#: The tuning vector ``epar``.
EST_PARAM_NAMES = ("T", "alpha_attitude", "alpha_rate", "l_z", "l_w", "alpha_dvl", "delay_depth", "delay_attitude",
                   "dvl_present", "u_model")
N_EPAR = len(EST_PARAM_NAMES)

#: Heave acceleration the vehicle's w wanders with, as a white-noise spectral density (m^2/s^3).  It is
#: the one modelling constant of the depth channel's Kalman tuning (the sensors give the rest): with the
#: realistic depth sensor it gives the prototype's observer bandwidth omega_0 = 0.5 rad/s (issue 20).
HEAVE_ACCEL_DENSITY = 6.25e-7
#: Lag the loop tolerates on q (s): tau = 0.1 s already puts the shifter at its rate limit 16 % of the
#: time, 0.2 s 84 % (issue 20's prototype).  The q low-pass uses this much, less the averaging's lag.
Q_LAG_BUDGET_S = 0.07


def _p(epar, name):
    return epar[EST_PARAM_NAMES.index(name)]


def _none(meas, mean, fresh, xe, first, epar):
    """No estimator: the law reads the newest readings (today's behaviour, to the bit)."""
    return meas, ca.SX.zeros(N_XE)


def _initial(meas, mean, epar):
    """The complementary estimator's state at the first control period: the readings (w, v 0 without a DVL)."""
    dvl = _p(epar, "dvl_present")
    ch = {c: (mean[i] if c in ("phi", "theta", "p", "q", "r") else meas[i]) for i, c in enumerate(CHANNELS)}
    return dict(phi=ch["phi"], theta=ch["theta"], p=ch["p"], q=ch["q"], r=ch["r"], z=ch["z"], w=dvl * ch["w"],
                u=ca.if_else(dvl > 0, ch["u"], _p(epar, "u_model")), v=dvl * ch["v"])


def _complementary(meas, mean, fresh, xe, first, epar):
    """Complementary attitude filter, rate low-pass and a depth/heave observer (issue 20's prototype).

    - phi, theta: the gyro rates integrated through the Euler kinematics, pulled to the AHRS
      (gain ``alpha_attitude`` per sample, i.e. time constant sigma_att / sigma_rate);
    - p, q, r: the averaged IMU rates low-passed (``alpha_rate``);
    - z, w: a two-state observer on the kinematics (eq. 1's heave row)
      z_dot = -u sin(theta) + v cos(theta) sin(phi) + w cos(theta) cos(phi), corrected by each
      depth sample (steady-state Kalman gains of a double integrator, omega_0), with the DVL's w
      blended in per ping received (``alpha_dvl``); u, v from the DVL, or the model's U0 without one.
    Delayed attitude readings are compared with the estimate propagated back by their delay (first
    order); the depth reading as it is (``delay_depth`` = 0, see :func:`estimator_parameters`).
    """
    s = {n: xe[i] for i, n in enumerate(EST_STATE_NAMES)}
    m = {c: mean[i] for i, c in enumerate(CHANNELS)}
    raw = {c: meas[i] for i, c in enumerate(CHANNELS)}
    T = _p(epar, "T")
    sphi, cphi, sth, cth = ca.sin(s["phi"]), ca.cos(s["phi"]), ca.sin(s["theta"]), ca.cos(s["theta"])
    phi_dot = m["p"] + (m["q"] * sphi + m["r"] * cphi) * sth / cth
    theta_dot = m["q"] * cphi - m["r"] * sphi
    z_dot = -s["u"] * sth + s["v"] * cth * sphi + s["w"] * cth * cphi
    depth, imu, dvl = fresh[0], fresh[1], fresh[2]
    a_att, a_rate, d_att = _p(epar, "alpha_attitude"), _p(epar, "alpha_rate"), _p(epar, "delay_attitude")
    phi = s["phi"] + T * phi_dot
    theta = s["theta"] + T * theta_dot
    phi = phi + imu * a_att * (m["phi"] - (phi - d_att * phi_dot))
    theta = theta + imu * a_att * (m["theta"] - (theta - d_att * theta_dot))
    rates = {c: s[c] + imu * a_rate * (m[c] - s[c]) for c in ("p", "q", "r")}
    z = s["z"] + T * z_dot
    # delay_depth is 0 by default: propagating the estimate back by the sensor's delay cost RMS in
    # development runs (realistic, 0.05 m/s; docs/guide/estimator.md)
    innovation = raw["z"] - (z - _p(epar, "delay_depth") * z_dot)
    z = z + depth * _p(epar, "l_z") * innovation
    w = s["w"] + depth * _p(epar, "l_w") * innovation / (cth * cphi)
    a_dvl = dvl * _p(epar, "alpha_dvl")
    w = w + a_dvl * (raw["w"] - w)
    u = s["u"] + a_dvl * (raw["u"] - s["u"])
    v = s["v"] + a_dvl * (raw["v"] - s["v"])
    new = dict(phi=phi, theta=theta, z=z, w=w, u=u, v=v, **rates)
    init = _initial(meas, mean, epar)
    xe_next = ca.vertcat(*[ca.if_else(first > 0, init[n], new[n]) for n in EST_STATE_NAMES])
    st = {n: xe_next[i] for i, n in enumerate(EST_STATE_NAMES)}
    m_hat = ca.vertcat(*[st[c] if c in st else mean[i] for i, c in enumerate(CHANNELS)])
    return m_hat, xe_next


@dataclasses.dataclass(frozen=True)
class Estimator:
    """A registered estimator."""

    name: str
    """``--estimator`` name."""
    equations: Callable
    """``(meas, mean, fresh, xe, first, epar) -> (m_hat, xe_next)`` on CasADi symbols."""
    description: str
    """One line for ``--help`` and the docs."""


#: The estimators (``--estimator``), a :class:`~.registry.Registry` like the laws'; the C driver and the
#: twin call whichever the run names.
ESTIMATORS: Registry[Estimator] = Registry("estimator")
ESTIMATORS.register(Estimator("none", _none, "the law reads the newest raw readings"))
ESTIMATORS.register(Estimator("complementary", _complementary,
                              "complementary attitude filter + rate low-pass + depth/heave observer, DVL blended"))
#: The estimator of a run with an environment when none is named; ``calm`` (the paper's world) keeps none.
DEFAULT_ESTIMATOR = "complementary"


def check_estimator(name: str) -> str:
    """``name`` if registered, else one InputError line listing the registered ones."""
    if name not in ESTIMATORS:
        raise InputError(f"--estimator '{name}' is unknown; use one of {', '.join(ESTIMATORS.names())}")
    return name


def resolve_estimator(name: str | None, environment) -> str:
    """The estimator a run uses: ``name``, or the default for its environment (none for calm and no environment)."""
    if name is not None:
        return check_estimator(name)
    if environment is None or environment.name == "calm":
        return "none"
    return DEFAULT_ESTIMATOR


@functools.lru_cache(maxsize=8)
def estimator_function(name: str) -> ca.Function:
    """The CasADi function ``env_est_<name>`` of a registered estimator."""
    est = ESTIMATORS.get(check_estimator(name))
    meas, mean = ca.SX.sym("meas", N_CH), ca.SX.sym("mean", N_CH)
    fresh, xe, first, epar = ca.SX.sym("fresh", 3), ca.SX.sym("xe", N_XE), ca.SX.sym("first"), ca.SX.sym("epar", N_EPAR)
    m_hat, xe_next = est.equations(meas, mean, fresh, xe, first, epar)
    m_hat, xe_next = ca.cse([ca.SX(m_hat), ca.SX(xe_next)])
    return ca.Function("env_est_" + name, [meas, mean, fresh, xe, first, epar], [m_hat, xe_next],
                       ["meas", "mean", "fresh", "xe", "first", "epar"], ["m_hat", "xe_next"])


def _effective_sigma(sigma: float, resolution: float) -> float:
    """Noise plus the quantisation's (uniform: res^2 / 12)."""
    return math.sqrt(sigma * sigma + resolution * resolution / 12.0)


@dataclasses.dataclass(frozen=True)
class SensorModel:
    """What the estimator's tuning reads of an environment (SI units; the file's nominal values)."""

    period: float
    """Control period T, s."""
    rate_hz: tuple
    """Sample rate of each group (:data:`GROUPS`)."""
    delay_s: tuple
    """Delay of each group, s."""
    sigma: dict
    """Noise sigma per channel (:data:`CHANNELS`)."""
    resolution: dict
    """Quantisation step per channel."""
    dvl_dropout: float
    """Probability a ping is lost; 1 = no DVL (no bottom lock ever)."""


def imu_average_count(model: SensorModel) -> int:
    """IMU samples the estimator averages: those of one control period (at least 1)."""
    return max(1, round(model.period * model.rate_hz[1]))


def estimator_parameters(model: SensorModel, u_model: float) -> dict:
    """The tuning ``epar`` (:data:`EST_PARAM_NAMES`) from the sensors' noise and rates.

    - attitude: a steady-state Kalman filter of theta_dot = q_gyro + noise with theta_AHRS
      measured has the bandwidth sigma_rate / sigma_att (both sampled at the IMU rate), so the
      complementary filter's time constant is tau_att = sigma_att / sigma_rate (s), clipped to
      [0.1, 10] s;
    - q: the low-pass takes the loop's lag budget :data:`Q_LAG_BUDGET_S` less the averaging's
      lag, and nothing when the gyro is noiseless;
    - depth: the steady-state Kalman gains of a double integrator driven by the heave acceleration
      density q_a = :data:`HEAVE_ACCEL_DENSITY`, measured with R = sigma_z^2 / f_z:
      omega_0 = (q_a / R)^(1/4), l_z = sqrt(2) omega_0 / f_z, l_w = omega_0^2 / f_z;
    - DVL: w as a random walk of density q_a measured at f (1 - dropout) pings per s with noise
      sigma_w: tau_w = sqrt(R_w / q_a), gain 1 / (tau_w f (1 - dropout)) per ping received;
    - delays: the attitude is compared with the estimate propagated back by the IMU's delay plus
      the averaging's lag; the depth is not (delay_depth = 0: measured better without).
    """
    f_z, f_imu, f_dvl = model.rate_hz
    s = {c: _effective_sigma(model.sigma[c], model.resolution[c]) for c in CHANNELS}
    n_avg = imu_average_count(model)
    T_imu = max(model.period, 1.0 / f_imu)
    tau_att = min(10.0, max(0.1, s["theta"] / s["q"])) if s["q"] > 0 else 10.0
    avg_lag = (n_avg - 1) / (2.0 * f_imu)
    tau_q = max(0.0, Q_LAG_BUDGET_S - avg_lag) if s["q"] > 0 else 0.0
    R_z = max(s["z"], 1e-6) ** 2 / f_z
    omega_0 = min((HEAVE_ACCEL_DENSITY / R_z) ** 0.25, 0.5 * f_z)
    present = model.dvl_dropout < 1.0
    if present:
        received = f_dvl * (1.0 - model.dvl_dropout)
        tau_w = math.sqrt(max(s["w"], 1e-6) ** 2 / received / HEAVE_ACCEL_DENSITY)
        alpha_dvl = min(1.0, 1.0 / (tau_w * received))
    else:
        alpha_dvl = 0.0
    return dict(T=model.period, alpha_attitude=min(1.0, T_imu / tau_att), alpha_rate=T_imu / (tau_q + T_imu),
                l_z=math.sqrt(2.0) * omega_0 / f_z, l_w=omega_0 ** 2 / f_z, alpha_dvl=alpha_dvl,
                delay_depth=0.0, delay_attitude=model.delay_s[1] + avg_lag,
                dvl_present=1.0 if present else 0.0, u_model=u_model)
