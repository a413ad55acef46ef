"""The depth controller and everything that runs it.

Modules (one concept each): ``depth_plane`` (f_q, g_q of eqs. 9-13, derived by AD),
``laws`` (NDO eq. 14, backstepping eqs. 16-26, baselines), ``reference`` (z_d tables and
presets), ``closed_loop`` (one closed-loop step as a CasADi function), ``simulate``
(settings and the interpreted path), ``metrics``, ``lyapunov`` (eqs. 27-37),
``experiments`` (the paper's figures), ``montecarlo``, ``tuning`` (baselines), ``plots``.
"""

from .closed_loop import FAIL_CODES, OUTPUT_NAMES, closed_loop_step
from .laws import CONTROLLERS, DEFAULT_GAINS
from .reference import PRESETS, Reference, load_reference
from .simulate import SimResult, SimSettings, simulate_interpreted

__all__ = ["FAIL_CODES", "OUTPUT_NAMES", "closed_loop_step", "CONTROLLERS", "DEFAULT_GAINS", "PRESETS",
           "Reference", "load_reference", "SimResult", "SimSettings", "simulate_interpreted"]
