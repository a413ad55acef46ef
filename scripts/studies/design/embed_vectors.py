"""Record the exported controller's test vectors along an interpreted closed-loop run."""

from __future__ import annotations

import numpy as np

from ....codegen.embed_estimator import EmbeddedEstimator
from ....codegen.embed_parts import NO_PARTS, ExportParts
from ....codegen.embed_vectors import UNC_NAMES, TestVectors, config_fields, diag_names, gain_names
from ....control import closed_loop, laws
from ....control.environment_loop import LAW_Y
from ....control.estimators import EST_PARAM_NAMES, estimator_parameters, resolve_estimator
from ....control.gains import check_controller, controllers
from ....control.reference import PRESETS, Reference
from ....errors import InputError, SimulationError, positive_seconds
from ....model.dynamics import IX, STATE_NAMES
from ....model.parameters import Vehicle
from ...simulation.env_inputs import env_step_inputs, sensor_model
from ...simulation.env_simulate import interpreted_run
from ...simulation.settings import SimSettings, step_inputs
from ...simulation.simulate import simulate

#: Start of the recorded test run: a few metres down, moving, pitching (so that
#: the initial NDO state of auvdepth_init is not trivially 0), counterweight off centre.
TEST_X0 = {"z": 2.0, "theta": 0.05, "u": 1.0, "w": 0.05, "q": 0.02}
TEST_X_M0 = 0.01
#: Longest recorded run, s (60,000 steps, a vectors file of about 25 MB).
MAX_TEST_SECONDS = 600.0
#: The run recorded for an export with the envelope's supervisor, so that it acts: from NEAR_SURFACE_DEPTH_M below
#: z_min the reference climbs at NEAR_SURFACE_RISE_M_S to z_min and holds it, on a shifter of at most
#: NEAR_SURFACE_RATE_M_S (the supervisor levels the vehicle before it passes z_min; measured for every exportable
#: law, tests/codegen/test_embed_parts.py).
NEAR_SURFACE_DEPTH_M, NEAR_SURFACE_RISE_M_S, NEAR_SURFACE_RATE_M_S = 3.5, 0.3, 0.1


def near_surface(z_min: float) -> tuple:
    """``(reference, x0)`` of the near-surface run above an envelope's ``z_min`` (see :data:`NEAR_SURFACE_DEPTH_M`)."""
    start = z_min + NEAR_SURFACE_DEPTH_M
    ref = Reference("near-surface", ((0.0, start, -NEAR_SURFACE_RISE_M_S, 0.0, 0.0, 0.0),
                                     (NEAR_SURFACE_DEPTH_M / NEAR_SURFACE_RISE_M_S, z_min, 0.0, 0.0, 0.0, 0.0)))
    x0 = [TEST_X0.get(n, 0.0) for n in STATE_NAMES]
    x0[IX["z"]] = start
    return ref, tuple(x0)


def record_test_vectors(vehicle: Vehicle, controller: str = "backstepping-ndo", *, scenario: str | Reference = "composite",
                        t_final: float = 40.0, dt: float = 0.01, x0=None, x_m0: float | None = None,
                        environment=None, seed: int = 0, estimator: str | None = None,
                        parts: ExportParts = NO_PARTS, x_m_rate_max: float | None = None) -> TestVectors:
    """Record controller inputs and outputs along an interpreted closed-loop run.

    Parameters
    ----------
    vehicle : Vehicle
        Nominal vehicle (controller model and plant).
    controller : str
        ``backstepping-ndo``, ``backstepping`` or ``backstepping-ndo-rate``.
    scenario : str or Reference
        Reference preset (:data:`auvdepth.control.reference.PRESETS`), or a reference table.
    t_final, dt : float
        Duration and control period, s (the vehicle's finite counterweight speed).
    x0, x_m0 : optional
        Initial state (12 floats; default :data:`TEST_X0`, other states 0) and counterweight
        position, m (default :data:`TEST_X_M0`).
    environment : Environment, optional
        Record along an environment run instead (``dt`` is then the plant step):
        the inputs are the *measurements* the law read once a control period
        (noisy, biased, delayed, held), ``x0`` the first of them, and the
        config's ``dt`` the control period.
    seed : int
        Seed of the environment's noise.
    estimator : str, optional
        With an environment: the estimator between its sensors and the law (default: the
        environment's, :func:`~auvdepth.control.estimators.resolve_estimator`); unless none,
        the vectors carry the readings it was fed (``readings``).
    parts : ExportParts
        The heading autopilot and the envelope's supervisor the run flies (their config fields and
        diagnostics are recorded; :mod:`auvdepth.codegen.embed_parts`); default neither.
    x_m_rate_max : float, optional
        Shifter speed limit of the run, m/s (default: the vehicle file's).

    Returns
    -------
    TestVectors
        States x_k and times t_k of the run as the measured inputs; the closed-loop
        step's own outputs (y columns ``x_m`` and :data:`DIAG_NAMES`) as the
        expected values.

    Raises
    ------
    InputError
        For an unknown controller or scenario.
    SimulationError
        If the run leaves the envelope before ``t_final``.
    """
    check_controller(controller, controllers("embed"))
    if not (positive_seconds(t_final, "--test-seconds") <= MAX_TEST_SECONDS):
        raise InputError(f"--test-seconds {t_final:g} is longer than {MAX_TEST_SECONDS:g} s (the vectors file "
                         f"holds about 400 bytes a step); a shorter run tests the same code")
    ref = _reference(scenario)
    scenario = ref.name if isinstance(scenario, Reference) else scenario
    s = _run_settings(controller, dt, t_final, x0, x_m0, environment, seed, estimator, parts, x_m_rate_max)
    if environment is not None:
        return _record_environment(vehicle, ref, s, scenario)
    return _record_scalar(vehicle, ref, s, scenario)


def _run_settings(controller, dt, t_final, x0, x_m0, environment, seed, estimator, parts,
                  x_m_rate_max) -> SimSettings:
    """The recorded run's settings: the test start state and counterweight unless given, the parts' options."""
    x0 = [TEST_X0.get(n, 0.0) for n in STATE_NAMES] if x0 is None else x0
    return SimSettings(controller=controller, dt=dt, t_final=t_final, x0=tuple(float(v) for v in x0),
                       x_m0=TEST_X_M0 if x_m0 is None else float(x_m0), environment=environment, seed=seed,
                       estimator=estimator if environment is not None else None, heading_deg=parts.heading_deg,
                       envelope=parts.envelope, heading_gains=dict(parts.heading_gains), x_m_rate_max=x_m_rate_max)


def _reference(scenario) -> Reference:
    """The run's reference: a :class:`Reference` as given, or a preset by name (else one line)."""
    if isinstance(scenario, Reference):
        return scenario
    if scenario in PRESETS:
        return PRESETS[scenario]()
    raise InputError(f"unknown scenario '{scenario}'; choose one of {', '.join(PRESETS)}")


def _record_scalar(vehicle: Vehicle, ref: Reference, s: SimSettings, scenario: str) -> TestVectors:
    """The vectors along an interpreted run in the paper's world (exact state at every step)."""
    controller, t_final, dt = s.controller, s.t_final, s.dt
    inp = step_inputs(vehicle, ref, s)
    res = simulate(vehicle, ref, s, backend="interpreted")
    if res.fail_code:
        raise SimulationError(res.failure_message())
    names = _parts_of(s)
    return TestVectors(controller=controller, config=_config(inp, controller, names), parts=names,
                       ref=np.asarray(inp["ref"], float), x0=inp["x0"].copy(), x_m0=float(inp["xc0"][laws.XC_X_M]),
                       F_hat0=float(inp["xc0"][laws.XC_F_HAT]), t=res.t.copy(), x=res.x.copy(), x_m=res.col("x_m").copy(),
                       diag=np.column_stack([res.col(n) for n in diag_names(names)]),
                       note=f"{scenario} reference, {t_final:g} s at dt = {dt:g} s from z = {s.x0[IX['z']]:g} m, "
                            f"simulate_interpreted")


def _parts_of(s: SimSettings) -> tuple:
    return ExportParts(s.heading_deg, s.envelope, dict(s.heading_gains)).names


def _config(inp, controller: str, parts: tuple) -> dict:
    """The config the run had, by field name (:func:`auvdepth.codegen.embed_vectors.config_fields`)."""
    values = dict(zip(gain_names(controller), inp["gains"], strict=False))
    values.update(zip(closed_loop.OPT_NAMES, inp["opts"], strict=True))
    values.update(zip(UNC_NAMES, inp["unc"], strict=True))
    return {k: float(values[k]) for k in config_fields(controller, parts)}


def _record_environment(vehicle, ref, s: SimSettings, scenario: str) -> TestVectors:
    """Test vectors along an interpreted environment run: the law's measured inputs once a control period."""
    inp = env_step_inputs(vehicle, ref, s)
    log = []
    _, _, _, code, t_fail = interpreted_run(vehicle, s, inp, log)
    if code:
        raise SimulationError(f"the environment run for the test vectors stopped at t = {t_fail:.2f} s "
                              f"({closed_loop.FAIL_CODES[code]})")
    names = _parts_of(s)
    cols = [LAW_Y.index(n) for n in diag_names(names)]
    t = np.array([row[0] for row in log])
    m = np.array([row[1] for row in log])
    readings = (np.array([[*row[4][0], *row[4][1], *row[4][2]] for row in log])
                if s.estimator_used != "none" else None)
    return TestVectors(controller=s.controller, config=_config(inp, s.controller, names), parts=names,
                       ref=np.asarray(inp["ref"], float), x0=m[0].copy(),
                       x_m0=float(inp["xc0"][laws.XC_X_M]), F_hat0=float(inp["xc0"][laws.XC_F_HAT]), t=t, x=m,
                       x_m=np.array([row[2] for row in log]), diag=np.array([[row[3][i] for i in cols] for row in log]),
                       readings=readings,
                       note=f"{scenario} reference, {s.t_final:g} s, measurements of environment "
                            f"'{s.environment.name}' (seed {s.seed}) every {inp['opts'][0]:g} s, estimator "
                            f"{s.estimator_used}, interpreted_run")


def embedded_estimator(vehicle: Vehicle, environment, estimator: str | None = None) -> EmbeddedEstimator | None:
    """The estimator an export carries for ``environment`` (its default unless named), tuned on its sensors;
    None for ``none`` or without an environment."""
    name = resolve_estimator(estimator, environment)
    if environment is None or name == "none":
        return None
    par = estimator_parameters(sensor_model(environment), vehicle["U0"])
    return EmbeddedEstimator(name, tuple(par[n] for n in EST_PARAM_NAMES), environment.name)
