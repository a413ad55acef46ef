"""The paper's experiments (Fig. 5-10) as plain data: the scenarios and the list of runs.

``auvdepth figures`` (:func:`reproduce`) runs every case of :func:`run_list`
through the generated C (:func:`auvdepth.scripts.simulation.simulate.simulate`), computes
the metrics of :mod:`auvdepth.scripts.simulation.metrics`, draws one PNG per paper figure
(depth response: Fig. 5, 7, 9; state response: Fig. 6, 8, 10) and writes
``results.md`` and ``results.json`` with one row per run and, next to them,
the paper's claims with a verdict computed from the numbers
(:func:`evaluate_claims`).  Nothing here is tuned per row: the controllers run
with the paper's gains (Section 4) and the recorded baseline tuning of
:data:`auvdepth.control.laws.DEFAULT_GAINS`, and every verdict is a fixed
comparison against the tolerances below.

Scenarios (seed-notes.md, "Specified" and "Left open"):

- Fig. 5-6: constant depth.  The paper gives no value; 20 m is used (the first
  level of its Fig. 9 reference, the ``constant`` preset).  A 5 m case
  (``fig05b``/``fig06b``) is added because the convergence time depends on
  the depth: the surge speed builds up from rest.
- Fig. 7-8: the composite reference (ramps and cosine).
- Fig. 9-10: the ``uncertain`` reference with the controller's f_q and g_q off
  by 35 % in opposite directions (f_q x 1.35, g_q x 0.65, the ``--uncertainty
  0.35`` shorthand of ``auvdepth sim``): at an equilibrium f_q + g_q x_G = 0,
  so scaling both by the same factor leaves x_G, and the steady state,
  unchanged (a supplementary run without a figure checks this).
- ``fig09b``/``fig10b``: the same reference with the nominal model and a
  constant unmodelled pitch torque on the plant, the disturbance the NDO
  (eq. 14) is built for.
"""

from __future__ import annotations

import dataclasses

from ....control import reference as reference_mod
from ....control.environment_loop import reads_model_error
from ....control.gains import controllers, uncertainty_scales
from ....model import load_vehicle
from ....model.parameters import Vehicle
from ...simulation.settings import SimSettings

#: Controllers of every figure: the proposed law with and without the NDO, then the baselines.
FIGURE_CONTROLLERS = controllers("paper-figures")
BASELINES = ("los-smc", "los-pid", "pid")
#: The paper's comparison controller (Tran et al. 2019), reconstructed: the "faster" claim is scored against it.
COMPARISON = "los-smc"
PROPOSED = ("backstepping-ndo", "backstepping")

#: Model error of Fig. 9-10: the controller's f_q x (1 + F), g_q x (1 - F).
MODEL_ERROR = 0.35
#: Constant unmodelled pitch moment of the disturbance case, N m.
PITCH_TORQUE_NM = 1.0
#: Second constant depth (the seed notes' 17-20 s settling case), m.
SHALLOW_DEPTH_M = 5.0

@dataclasses.dataclass(frozen=True)
class Scenario:
    """One paper figure pair (or a supplementary case).

    Attributes
    ----------
    key : str
        Identifier, used in run ids and file names.
    title : str
        Human-readable scenario.
    figs : tuple of int or None
        The paper's (depth, state) figure numbers it reproduces, e.g. ``(5, 6)``;
        None for a supplementary run.
    variant : str
        What distinguishes it from the paper's case (e.g. ``"5 m"``), or empty.
    reference : Reference
    t_final, t_final_quick : float
        Final time of the full and of the ``--quick`` run, s.
    fq_scale, gq_scale : float
        Controller model error (factors on f_q, g_q).
    pitch_torque : float
        Unmodelled pitch moment on the plant, N m.
    controllers : tuple of str
    depth_png, states_png : str or None
        File names of the depth and state figures (None: no figure).
    kind : str
        ``constant`` (a constant depth) or ``tracking``.
    """

    key: str
    title: str
    figs: tuple | None
    variant: str
    reference: reference_mod.Reference
    t_final: float
    t_final_quick: float
    fq_scale: float = 1.0
    gq_scale: float = 1.0
    pitch_torque: float = 0.0
    controllers: tuple = FIGURE_CONTROLLERS
    depth_png: str | None = None
    states_png: str | None = None
    kind: str = "tracking"

    @property
    def paper(self) -> str:
        """The paper's figures, e.g. ``Fig. 5-6`` or ``Fig. 9-10 (pitch torque)``; ``-`` if none."""
        if self.figs is None:
            return "-"
        return f"Fig. {self.figs[0]}-{self.figs[1]}" + (f" ({self.variant})" if self.variant else "")

    @property
    def disturbed(self) -> bool:
        """True with a model error or an unmodelled torque."""
        return (self.fq_scale, self.gq_scale) != (1.0, 1.0) or self.pitch_torque != 0.0

    def condition(self, controller: str | None = None, vehicle: Vehicle | None = None) -> str:
        """Model error / disturbance, as text.

        Parameters
        ----------
        controller : str, optional
            With a law that does not read the model error (its command and next state do not
            depend on the f_q, g_q scales, by AD: the PID baselines), the model error is marked
            as unused.
        vehicle : Vehicle, optional
            The controller's model the dependence is derived on (default: the packaged vehicle).

        Returns
        -------
        str
        """
        parts = []
        if (self.fq_scale, self.gq_scale) != (1.0, 1.0):
            unused = controller is not None and not reads_model_error(vehicle or load_vehicle(), controller)
            parts.append(f"controller's f_q x {self.fq_scale:g}, g_q x {self.gq_scale:g}"
                         + (" (not used by this law)" if unused else ""))
        if self.pitch_torque:
            parts.append(f"unmodelled pitch torque {self.pitch_torque:g} N m")
        return "; ".join(parts) or "none (nominal model)"


@dataclasses.dataclass(frozen=True)
class Run:
    """One simulation of the experiment list.

    Attributes
    ----------
    id : str
        ``<scenario key>/<controller>``.
    scenario : Scenario
    controller : str
    settings : SimSettings
    """

    id: str
    scenario: Scenario
    controller: str
    settings: SimSettings


@dataclasses.dataclass
class Outcome:
    """A run, its result and its metrics.

    Attributes
    ----------
    run : Run
    result : SimResult
    metrics : dict
        :data:`auvdepth.scripts.simulation.metrics.METRIC_NAMES` plus ``surge_90_s`` (time u
        first reaches 90 % of its final value, s) and ``failure`` (text or None).
    """

    run: Run
    result: object
    metrics: dict


def scenarios() -> list[Scenario]:
    """The scenarios of the paper's Fig. 5-10 and the supplementary cases.

    Returns
    -------
    list of Scenario
        In figure order; see the module docstring for the choices.
    """
    f = MODEL_ERROR
    fq, gq = uncertainty_scales(f)
    return [
        Scenario("constant_20m", "constant depth 20 m", (5, 6), "", reference_mod.PRESETS["constant"](),
                 reference_mod.PRESET_T_FINAL["constant"], 70.0, depth_png="fig05_depth_constant_20m.png",
                 states_png="fig06_states_constant_20m.png", kind="constant"),
        Scenario("constant_5m", f"constant depth {SHALLOW_DEPTH_M:g} m", (5, 6), f"{SHALLOW_DEPTH_M:g} m",
                 reference_mod.constant(SHALLOW_DEPTH_M, f"constant {SHALLOW_DEPTH_M:g} m"),
                 reference_mod.PRESET_T_FINAL["constant"], 70.0, depth_png="fig05b_depth_constant_5m.png",
                 states_png="fig06b_states_constant_5m.png", kind="constant"),
        Scenario("composite", "composite reference (ramps, cosine)", (7, 8), "", reference_mod.composite(),
                 reference_mod.PRESET_T_FINAL["composite"], 150.0, depth_png="fig07_depth_composite.png",
                 states_png="fig08_states_composite.png"),
        Scenario("uncertain_model_error", f"uncertain reference, model error ±{100 * f:g} %", (9, 10), "",
                 reference_mod.uncertain(), reference_mod.PRESET_T_FINAL["uncertain"], 150.0,
                 fq_scale=fq, gq_scale=gq, depth_png="fig09_depth_uncertain_model_error.png",
                 states_png="fig10_states_uncertain_model_error.png"),
        Scenario("uncertain_pitch_torque", "uncertain reference, disturbance",
                 (9, 10), "pitch torque", reference_mod.uncertain(), reference_mod.PRESET_T_FINAL["uncertain"],
                 150.0, pitch_torque=PITCH_TORQUE_NM, depth_png="fig09b_depth_uncertain_pitch_torque.png",
                 states_png="fig10b_states_uncertain_pitch_torque.png"),
        Scenario("uncertain_same_direction", f"uncertain reference, f_q and g_q both x {fq:g}",
                 None, "", reference_mod.uncertain(),
                 reference_mod.PRESET_T_FINAL["uncertain"], 150.0, fq_scale=fq, gq_scale=fq,
                 controllers=("backstepping",)),
    ]


def run_list(quick: bool = False, ideal_actuator: bool = False, dt: float = 0.01) -> list[Run]:
    """Every run of the experiments.

    Parameters
    ----------
    quick : bool
        Use the shorter final times (for tests).
    ideal_actuator : bool
        Instantaneous counterweight (the paper's) instead of the vehicle file's shifter speed.
    dt : float
        Control period and RK4 step, s.

    Returns
    -------
    list of Run
    """
    runs = []
    for sc in scenarios():
        for c in sc.controllers:
            s = SimSettings(controller=c, dt=dt, t_final=sc.t_final_quick if quick else sc.t_final,
                            fq_scale=sc.fq_scale, gq_scale=sc.gq_scale, pitch_torque=sc.pitch_torque,
                            ideal_actuator=ideal_actuator)
            runs.append(Run(f"{sc.key}/{c}", sc, c, s))
    return runs
