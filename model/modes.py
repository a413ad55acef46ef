"""Modes of the 6-DOF model linearised at the level-flight trim, by AD.

The Jacobian ``A = d f / d x`` of the plant (eqs. 1-3) at the trim of
:func:`auvdepth.model.trim.level_trim` (counterweight held at its trim value,
propeller at its trim speed) is computed by CasADi's AD, not by finite
differences.  Its eigenvalues tell why the paper's law needs a fast shifter:
with the counterweight fixed, the pitch/heave mode at U0 is unstable (the Munk
moment beats the hydrostatic one), so only the shifter stabilises pitch, and a
rate-limited actuator on an unstable plant recovers only from disturbances up
to a size that shrinks with the rate.

The positions x, y, z and the heading psi do not feed back into the dynamics
at trim; they give the four zero eigenvalues of the neutral modes.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from .dynamics import IX, STATE_NAMES, state_derivative
from .parameters import Vehicle
from .trim import level_trim

#: Eigenvector components below this fraction of the largest are not listed.
COMPONENT_FLOOR = 0.05
#: States whose eigenvalues are zero by construction (they do not feed back at trim).
NEUTRAL_STATES = ("x", "y", "z", "psi")


@dataclasses.dataclass(frozen=True)
class Mode:
    """One eigenvalue of the linearised model (one member of a complex pair).

    Attributes
    ----------
    eigenvalue : complex
        1/s.  A positive real part is an unstable mode.
    components : dict
        State name -> ``(magnitude, phase_deg)`` of the eigenvector, scaled so
        that its largest component among the states that feed back (all but
        x, y, z, psi) has magnitude 1 and phase 0; components
        below :data:`COMPONENT_FLOOR` are left out.  The angles are in rad and
        the rates in rad/s, so their magnitudes compare with velocities in m/s.
    name : str
        The dominant states, e.g. ``"theta/w"``.
    """

    eigenvalue: complex
    components: dict
    name: str

    @property
    def unstable(self) -> bool:
        """True if the real part is positive (beyond rounding)."""
        return self.eigenvalue.real > 1e-9

    @property
    def period_s(self) -> float | None:
        """Oscillation period 2 pi / |Im|, s (None for a real mode)."""
        return 2 * math.pi / abs(self.eigenvalue.imag) if abs(self.eigenvalue.imag) > 1e-9 else None


@dataclasses.dataclass(frozen=True)
class Linearisation:
    """The plant linearised at level trim.

    Attributes
    ----------
    speed : float
        Surge speed of the trim, m/s.
    x_trim : numpy.ndarray
        Trim state (12).
    x_m_trim, n_trim : float
        Counterweight position (m) and propeller speed (rev/s) at trim.
    A : numpy.ndarray
        (12, 12) ``d f / d x`` at trim.
    B : numpy.ndarray
        (12,) ``d f / d x_m`` at trim (the counterweight input).
    modes : tuple of Mode
        Sorted by decreasing real part; neutral modes (zero eigenvalues of x,
        y, z, psi) are left out.
    """

    speed: float
    x_trim: np.ndarray
    x_m_trim: float
    n_trim: float
    A: np.ndarray
    B: np.ndarray
    modes: tuple

    def as_dict(self) -> dict:
        """JSON-ready form (complex numbers as re/im pairs)."""
        return {"speed": self.speed, "x_m_trim": self.x_m_trim, "n_trim": self.n_trim,
                "x_trim": dict(zip(STATE_NAMES, self.x_trim.tolist(), strict=True)),
                "modes": [{"name": m.name, "re": m.eigenvalue.real, "im": m.eigenvalue.imag,
                           "unstable": m.unstable, "period_s": m.period_s,
                           "eigenvector": {k: {"magnitude": a, "phase_deg": ph} for k, (a, ph) in
                                           m.components.items()}} for m in self.modes]}


def _named_mode(lam: complex, vec: np.ndarray, names=STATE_NAMES, neutral=NEUTRAL_STATES) -> Mode:
    """Scale ``vec`` to unit largest component with phase 0 and name it by its dominant states."""
    dynamic = [i for i, n in enumerate(names) if n not in neutral]
    k = max(dynamic, key=lambda i: abs(vec[i]))
    v = vec / vec[k]
    comps = {names[i]: (float(abs(v[i])), float(math.degrees(np.angle(v[i]))))
             for i in np.argsort(-np.abs(v)) if abs(v[i]) >= COMPONENT_FLOOR}
    # Named by the states that feed back (a mode's position drift can dwarf its velocities).
    dominant = [n for n, (a, _) in comps.items() if a >= 0.3 and n not in neutral][:3]
    return Mode(complex(lam), comps, "/".join(dominant))


def modes_of(A: np.ndarray, names=STATE_NAMES, neutral=NEUTRAL_STATES) -> tuple:
    """The modes of a linear system x_dot = A x, named by ``names``; zero eigenvalues of ``neutral`` states left out.

    Returns
    -------
    tuple of Mode
        One member of each complex pair, sorted by decreasing real part.
    """
    lam, vecs = np.linalg.eig(A)
    modes = []
    for i in range(len(lam)):
        if abs(lam[i]) < 1e-9 and names[int(np.argmax(np.abs(vecs[:, i])))] in neutral:
            continue
        if lam[i].imag < -1e-12:                       # one member of each complex pair
            continue
        modes.append(_named_mode(lam[i], vecs[:, i], names, neutral))
    modes.sort(key=lambda m: -m.eigenvalue.real)
    return tuple(modes)


def linearise(vehicle: Vehicle, speed: float | None = None) -> Linearisation:
    """Linearise the 6-DOF plant at level trim by AD and compute its modes.

    Parameters
    ----------
    vehicle : Vehicle
    speed : float, optional
        Surge speed of the trim, m/s (default the vehicle's U0).

    Returns
    -------
    Linearisation

    Raises
    ------
    AuvdepthError
        If no level trim exists at ``speed`` (from :func:`level_trim`).
    """
    tr = level_trim(vehicle, speed)
    x = ca.SX.sym("x", 12)
    x_m = ca.SX.sym("x_m")
    f = state_derivative(x, ca.vertcat(x_m, tr.n), vehicle.params)
    jac = ca.Function("plant_jacobian", [x, x_m], [ca.jacobian(f, x), ca.jacobian(f, x_m)])
    x0 = np.zeros(12)
    x0[IX["u"]], x0[IX["w"]], x0[IX["theta"]], x0[IX["phi"]] = tr.speed, tr.w, tr.theta, tr.phi
    A, B = (np.array(m) for m in jac(x0, tr.x_m))
    return Linearisation(tr.speed, x0, tr.x_m, tr.n, A, B.ravel(), modes_of(A))


__all__ = ["Linearisation", "Mode", "linearise", "modes_of"]
