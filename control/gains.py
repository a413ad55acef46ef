"""Controller names, gains and their defaults, gain vectors, the law's U0 and the model-error shorthand.

One place for what a run's controller is and which numbers it takes; the laws
(:mod:`.laws`) read their gains from the vector built here.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError

CONTROLLERS = ("backstepping-ndo", "backstepping", "los-smc", "los-pid", "pid", "backstepping-ndo-u",
               "backstepping-ndo-rate")
#: The rate-aware law for a real (slow) shifter, issue 10 (its own gain family).
RATE_LAW = "backstepping-ndo-rate"
#: Controllers for studies, not for the paper's figures: backstepping-ndo-u is eq. 18b with the measured
#: surge speed u in place of U0 (the paper chose U0 "for a smoother signal"), floored at U_FLOOR_FRAC U0
#: so that theta_d stays finite from rest; the rate-aware law has the shifter-speed study.
STUDY_VARIANTS = ("backstepping-ndo-u", RATE_LAW)
U_FLOOR_FRAC = 0.25
#: Gains per law family, in gain-vector order (the vector has N_GAINS slots).
GAIN_NAMES = {
    "backstepping": ("k1", "k2", "k3", "L", "U0"),
    "los-smc": ("lambda", "K", "Phi", "lookahead", "theta_max"),     # auvdepth.control.los_smc
    "los-pid": ("Kp", "Ki", "Kd", "lookahead", "theta_max"),
    "pid": ("Kz", "Kzi", "Kzd", "Kp", "Ki", "Kd", "theta_max"),
    RATE_LAW: ("k1", "k2", "k3", "L", "theta_max", "u_min"),
}
#: Paper's gains (Section 4) and the baseline tuning recorded by ``auvdepth tune``
#: (grid search on the constant 20 m case, see auvdepth.scripts.studies.design.tuning and the README).
DEFAULT_GAINS = {
    "backstepping": {"k1": 3.0, "k2": 7.5, "k3": 0.15, "L": 5.0, "U0": 1.28},
    "los-smc": {"lambda": 0.5, "K": 1.0, "Phi": 1.0, "lookahead": 2.0, "theta_max": 1.2},
    "los-pid": {"Kp": 0.48, "Ki": 0.16, "Kd": 0.1, "lookahead": 2.0, "theta_max": 1.2},
    "pid": {"Kz": 0.5, "Kzi": 0.0, "Kzd": 0.5, "Kp": 0.12, "Ki": 0.04, "Kd": 0.05, "theta_max": 1.1},
    # Designed for real shifters of 2-5 cm/s: `auvdepth design-gains --rate 0.02,0.05` (seed 1, commit a7d2d01; the
    # search starts from the prototype set of issue 10, gain_design.PROTOTYPE_GAINS). L and u_min are not designed.
    # The Monte Carlo subset of the cost changed with issue 15's per-run streams; rerun now, the local search
    # ends at a set of higher cost than these (docs/rate_aware_law.md, section 3).
    RATE_LAW: {"k1": 0.4299, "k2": 0.1154, "k3": 2.961, "L": 5.0, "theta_max": 0.5707, "u_min": 0.5},
}
#: Baseline gains that may be zero (a term switched off); all others must be > 0.
GAINS_ZERO_OK = frozenset({"Ki", "Kzi", "Kzd", "Kd"})
#: Per family, further gains that may be zero: L = 0 switches the rate law's NDO off (d_hat = 0).
FAMILY_ZERO_OK = {RATE_LAW: frozenset({"L"})}
#: Slots of the runtime gain vector (the longest family, pid, uses 7; the rest are 0).
N_GAINS = 8
#: Controllers the standalone C99 export supports (the backstepping family).
EMBEDDABLE = ("backstepping-ndo", "backstepping", RATE_LAW)


#: The analysed range of a gain (check-gains).  The gains multiply errors of at most about 1e2 (m, rad,
#: rad/s) in eqs. 18-26: beyond 1e6 the command saturates the counterweight at a micron of error and the
#: margins of eq. 34 (squares and products of gains) lose every digit, up to overflow (k1 = 1e308 gave
#: NaN there while the run's law gave inf); below 1e-6 a gain does nothing in a run of any length.
#: Runs accept any finite gain: their law outputs are checked (failure code 5).
MIN_GAIN, MAX_GAIN = 1e-6, 1e6


def out_of_range(gains: dict) -> list[str]:
    """``name = value`` of every non-zero gain outside [MIN_GAIN, MAX_GAIN] (see :data:`MAX_GAIN`)."""
    return [f"{k} = {v:g}" for k, v in gains.items() if v != 0 and not MIN_GAIN <= abs(v) <= MAX_GAIN]


def check_controller(controller: str, allowed=CONTROLLERS) -> str:
    """Return ``controller`` if it is one of ``allowed``, else raise :class:`InputError`."""
    if controller not in allowed:
        raise InputError(f"unknown controller '{controller}'; choose one of {', '.join(allowed)}")
    return controller


def family(controller: str) -> str:
    """Law family of a controller name (``backstepping-ndo`` -> ``backstepping``).

    The rate-aware law is its own family (its gains differ).
    """
    if controller == RATE_LAW:
        return RATE_LAW
    return "backstepping" if controller.startswith("backstepping") else controller


def has_ndo(controller: str) -> bool:
    """True for the laws that carry the NDO state (eq. 14) and its gain L (gain slot 3)."""
    return family(controller) in ("backstepping", RATE_LAW)


def zero_ok(controller: str, gain: str) -> bool:
    """True if ``gain`` of ``controller`` may be 0 (a term switched off)."""
    return gain in GAINS_ZERO_OK or gain in FAMILY_ZERO_OK.get(family(controller), ())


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
        Length :data:`N_GAINS`, the family's gains first in :data:`GAIN_NAMES` order.
    """
    fam = family(controller)
    names = GAIN_NAMES[fam]
    vals = dict(DEFAULT_GAINS[fam])
    for k, v in (overrides or {}).items():
        if k not in names:
            raise InputError(f"unknown gain '{k}' for controller {controller}; its gains are {', '.join(names)}")
        lower_ok = 0.0 if zero_ok(controller, k) else None
        if not (isinstance(v, (int, float)) and math.isfinite(v) and (v > 0 or (lower_ok is not None and v == 0))):
            need = "a non-negative" if lower_ok is not None else "a positive"
            raise InputError(f"gain {k} = {v!r} must be {need} finite number")
        vals[k] = float(v)
    g = np.zeros(N_GAINS)
    g[: len(names)] = [vals[n] for n in names]
    return g


def run_gains(vehicle, controller: str, overrides: dict | None = None) -> np.ndarray:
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
    if family(controller) == "backstepping":
        gains.setdefault("U0", vehicle["U0"])
    return gain_vector(controller, gains)


def gain_index(controller: str, name: str) -> int:
    """Slot of gain ``name`` in the gain vector of ``controller``."""
    return GAIN_NAMES[family(controller)].index(name)
