"""Issue 27: the plant FMU and the autopilot FMU, connected by name, reproduce ``auvdepth sim`` to 1e-9 m in depth."""

import contextlib
import io
import pathlib
import re

import numpy as np
import pytest
from auvdepth.control.environment_loop import CHANNELS, ENV_OUTPUT_NAMES
from auvdepth.control.reference import PRESETS, constant
from auvdepth.scripts.cli import main
from auvdepth.scripts.simulation.env_inputs import env_step_inputs
from auvdepth.scripts.simulation.env_simulate import interpreted_run
from auvdepth.scripts.simulation.environment import load_environment
from auvdepth.scripts.simulation.result import SimResult
from auvdepth.scripts.simulation.settings import SimSettings
from auvdepth.scripts.simulation.simulate import simulate

from ..fmu_master import cosim, fmpy, refs

pytestmark = pytest.mark.compiles

#: The issue's agreement in depth, m.
TOLERANCE_M = 1e-9
LAWS = ("backstepping-ndo", "backstepping-ndo-rate")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    root = tmp_path_factory.mktemp("cosim")
    assert main(["export", "--out", str(root), "--fmu", "plant"]) == 0
    paths = {"plant": root / "auvdepth_plant.fmu"}
    for law in LAWS:
        assert main(["export", "--out", str(root / law), "--fmu", "autopilot", "--controller", law,
                     "--scenario", "composite"]) == 0
        paths[law] = root / law / "auvdepth_autopilot.fmu"
    return paths


@pytest.mark.parametrize("law", LAWS)
def test_two_fmus_reproduce_sim_composite(fmus, vehicle, law, capsys):
    """The whole composite (300 s at dt = 0.01 s), as `auvdepth sim composite --controller LAW` runs it."""
    run = simulate(vehicle, PRESETS["composite"](), SimSettings(controller=law, t_final=300.0))
    t, z = cosim(fmus["plant"], fmus[law], 300.0, 0.01)
    z_sim = run.col("z")[1:]                # the rows hold the state at t_k: the state after steps 0 .. 29998
    assert len(z) == len(z_sim) + 1 == 30000 and np.allclose(t[:-1], run.t[1:], rtol=0, atol=1e-9)
    dz = np.abs(z[:-1] - z_sim).max()
    print(f"{law}: max |dz| = {dz:.3g} m over {t[-1]:g} s")
    assert dz <= TOLERANCE_M
    assert z_sim.max() > 10.0                                  # it dived: the comparison is not of two zeros


def test_agreement_at_the_csv_precision_of_the_cli(fmus, tmp_path):
    """The CLI's own output: `auvdepth sim composite` (its CSV holds 10 digits) over 30 s."""
    assert main(["sim", "composite", "--t-final", "30", "--out", str(tmp_path), "--name", "run", "--no-plot", "--full-output"]) == 0
    data = np.genfromtxt(tmp_path / "run.csv", delimiter=",", comments="#", skip_header=0)
    data = data[~np.isnan(data).any(axis=1)]
    _, z = cosim(fmus["plant"], fmus["backstepping-ndo"], 30.0, 0.01)
    np.testing.assert_allclose(z[:-1], data[1:, 3], rtol=1e-9, atol=1e-9)   # column 3: z [m]


def _environment_exchange(run, env, h):
    """The recorded measurements (the C driver's noise) and current, fed at each control period."""
    shear = env.current["shear_per_m"]
    period = round(env.control["period_s"] / h)

    def exchange(j, plant, pv, pilot, av):
        k = j * period                                         # plant step of this control period
        pilot.setReal(refs(av, CHANNELS), [run.col(f"{c}_meas")[k] for c in CHANNELS])
        z = run.col("z")[k]
        plant.setReal(refs(pv, [f"current_{a}" for a in ("north", "east", "down")]),
                      [run.col(f"current_{a}")[k] - shear[i] * z for i, a in enumerate(("north", "east", "down"))])
    return exchange


def _environment_setup(env, h):
    sh, prop = env.shifter, env.propeller

    def setup(plant, pv, pilot, av):
        plant.setReal(refs(pv, ["h", "shifter_accel_max", "shifter_deadband", "shifter_resolution", "shifter_t_stuck",
                                "propeller_time_constant", "shear_north", "shear_east", "shear_down"]),
                      [h, sh["accel_max_m_s2"], sh["deadband_m"], sh["resolution_m"], sh["stuck_at_s"],
                       prop["time_constant_s"], *env.current["shear_per_m"]])
        plant.setBoolean(refs(pv, ["shifter_ideal", "propeller_start_from_rest"]), [False, prop["start_from_rest"]])
        pilot.setReal(refs(av, ["dt", "x_m_rate_max"]), [env.control["period_s"], sh["rate_max_m_s"]])
        pilot.setBoolean(refs(av, ["compute_delay"]), [env.control["compute_delay"]])
    return setup


def test_same_master_reproduces_an_environment_run(fmus, vehicle):
    """`sim composite --environment realistic --estimator none`: sensors replayed from the run, actuators and
    current in the FMUs (the autopilot FMU carries no estimator yet: the law reads the raw readings)."""
    env, h = load_environment("realistic"), 0.01
    run = simulate(vehicle, PRESETS["composite"](), SimSettings(t_final=300.0, environment=env, estimator="none"))
    period = env.control["period_s"]
    t, z = cosim(fmus["plant"], fmus["backstepping-ndo"], 300.0, period, setup=_environment_setup(env, h),
                 exchange=_environment_exchange(run, env, h))
    n = round(period / h)
    z_sim = run.col("z")[n::n]
    dz = np.abs(z[:len(z_sim)] - z_sim).max()
    print(f"environment realistic: max |dz| = {dz:.3g} m over {t[len(z_sim) - 1]:g} s")
    assert len(z_sim) >= 5999 and dz <= TOLERANCE_M
    assert np.abs(run.col("z_meas") - run.col("z")).max() > 0.01          # the sensors were really noisy


def test_the_guide_fmpy_example_runs_and_agrees(fmus, vehicle, tmp_path):
    """docs/guide/fmu.md's FMPy master, run as written (on the first 10 s), gives the simulation's depth."""
    guide = (pathlib.Path(__file__).resolve().parents[2] / "docs" / "guide" / "fmu.md").read_text()
    code = re.search(r"## In FMPy.*?```python\n(.*?)```", guide, re.S).group(1)
    folder = tmp_path / "fmus"
    folder.mkdir()
    for name in ("plant", "backstepping-ndo"):
        target = "auvdepth_plant.fmu" if name == "plant" else "auvdepth_autopilot.fmu"
        (folder / target).write_bytes(fmus[name].read_bytes())
    code = code.replace('"fmus/', f'"{folder}/').replace("range(30000)", "range(1000)")
    scope = {}
    with contextlib.redirect_stdout(io.StringIO()) as printed:
        exec(compile(code, "docs/guide/fmu.md", "exec"), scope)
    z = float(printed.getvalue().strip().strip("[]"))
    run = simulate(vehicle, PRESETS["composite"](), SimSettings(t_final=10.01))
    assert abs(z - run.col("z")[1000]) <= TOLERANCE_M and z > 1.0
    for fmu in (scope["plant"], scope["pilot"]):
        fmu.terminate()
        fmu.freeInstance()


def test_depth_setpoint_input_instead_of_the_table(fmus, vehicle):
    """use_reference_table = false: z_d is the input depth_setpoint (the run of a constant reference at that depth)."""
    def setup(plant, pv, pilot, av):
        pilot.setBoolean(refs(av, ["use_reference_table"]), [False])

    def exchange(k, plant, pv, pilot, av):
        pilot.setReal(refs(av, ["depth_setpoint"]), [7.5])
        if k == 100:
            assert pilot.getReal(refs(av, ["z_d"])) == [7.5]

    _, z = cosim(fmus["plant"], fmus["backstepping-ndo"], 60.0, 0.01, setup=setup, exchange=exchange)
    run = simulate(vehicle, constant(7.5), SimSettings(t_final=60.0))
    assert np.abs(z[:-1] - run.col("z")[1:]).max() <= TOLERANCE_M and abs(z[-1] - 7.5) < 0.5


def test_autopilot_fmu_with_the_estimator_reproduces_an_environment_run(tmp_path, vehicle):
    """`--environment realistic` (its default estimator, complementary) on 30 s: the FMU's estimator and law
    fed the run's readings, IMU means and fresh flags (logged by the interpreted twin of the C driver)."""
    assert main(["export", "--out", str(tmp_path), "--fmu", "autopilot", "--environment", "realistic",
                 "--scenario", "composite"]) == 0
    env, h = load_environment("realistic"), 0.01
    starts = {v.name: v.start for v in fmpy.read_model_description(str(tmp_path / "auvdepth_autopilot.fmu")).modelVariables}
    assert (float(starts["dt"]), starts["compute_delay"], float(starts["x_m_rate_max"])) == (0.05, "true", 0.5)
    s = SimSettings(t_final=30.0, environment=env)
    assert s.estimator_used == "complementary"
    log = []
    t_run, x_run, y_run, code, _ = interpreted_run(vehicle, s, env_step_inputs(vehicle, PRESETS["composite"](), s),
                                                   log)
    assert code == 0
    run = SimResult(t_run, x_run, y_run, 0, float("nan"), s, PRESETS["composite"](), output_names=ENV_OUTPUT_NAMES)
    current = _environment_exchange(run, env, h)

    def exchange(j, plant, pv, pilot, av):
        current(j, plant, pv, pilot, av)
        meas, mean, fresh = log[j][4]
        pilot.setReal(refs(av, CHANNELS), meas)
        pilot.setReal(refs(av, [f"{c}_mean" for c in CHANNELS]), mean)
        pilot.setReal(refs(av, ["fresh_depth_sensor", "fresh_imu", "fresh_dvl"]), [float(f) for f in fresh])

    plant_fmu = tmp_path / "plant"
    assert main(["export", "--out", str(plant_fmu), "--fmu", "plant"]) == 0
    period = env.control["period_s"]
    _, z = cosim(plant_fmu / "auvdepth_plant.fmu", tmp_path / "auvdepth_autopilot.fmu", 30.0, period,
                 setup=_environment_setup(env, h), exchange=exchange)
    n = round(period / h)
    z_sim = run.col("z")[n::n]
    dz = np.abs(z[:len(z_sim)] - z_sim).max()
    print(f"environment realistic with the complementary estimator: max |dz| = {dz:.3g} m over 30 s")
    assert len(z_sim) >= 599 and dz <= TOLERANCE_M
