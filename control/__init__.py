"""The depth controller, symbolically: everything here builds CasADi expressions or checks numbers.

Modules (one concept each): ``depth_plane`` (f_q, g_q of eqs. 9-13, derived by AD),
``registry`` (the registered laws: :data:`LAWS`, one :class:`Law` object each, and the
generic :class:`Registry`), ``gains`` (gain vectors from a law's gains), ``laws`` (NDO eq. 14, backstepping eqs. 16-26,
baselines), ``reference`` (z_d tables and presets), ``closed_loop`` (one closed-loop step as a
CasADi function), ``lyapunov`` (V1..V4 and the V̇4 identity, eqs. 27-31), ``bounds`` (the
Δ bounds of Assumptions 1-5), ``gain_conditions`` (eq. 34, ρ and μ of eq. 35, eq. 37).
Nothing here runs a simulation or writes a file: that is ``auvdepth.scripts``.
"""

from .closed_loop import FAIL_CODES, OUTPUT_NAMES, closed_loop_step
from .gains import CONTROLLERS, DEFAULT_GAINS
from .reference import PRESETS, Reference, load_reference
from .registry import LAWS, Gain, Law, Registry

__all__ = ["FAIL_CODES", "OUTPUT_NAMES", "closed_loop_step", "CONTROLLERS", "DEFAULT_GAINS", "PRESETS",
           "Reference", "load_reference", "LAWS", "Gain", "Law", "Registry"]
