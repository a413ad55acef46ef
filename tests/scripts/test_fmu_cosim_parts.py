"""Issue 21 in the autopilot FMU: the heading autopilot and the envelope's supervisor, connected by name.

The autopilot FMU exported with ``--heading 30 --z-min 0.5`` and the plant FMU (its rudder input
``delta_r_cmd`` driven by the autopilot's output of that name) fly the near-surface run of
tests/codegen/test_embed_parts.py as ``simulate`` flies it with the same heading and envelope.
"""

import numpy as np
import pytest
from auvdepth.control.cosim_autopilot import autopilot_block, reference_names
from auvdepth.control.heading import HEADING_OPTS, HeadingGains
from auvdepth.control.reference import PRESETS, Reference
from auvdepth.control.supervisor import ENVELOPE_OPTS, envelope_opts
from auvdepth.model import STATE_NAMES
from auvdepth.scripts.cli import main
from auvdepth.scripts.simulation.settings import SimSettings
from auvdepth.scripts.simulation.simulate import simulate

from ..fmu_master import cosim, fmpy, refs

validate_fmu = pytest.importorskip("fmpy.validation").validate_fmu

pytestmark = pytest.mark.compiles

#: The agreement of the FMU tests (tests/scripts/test_fmu_cosim.py), m and rad.
TOLERANCE = 1e-9
SECONDS, RATE, X_M0 = 40.0, 0.1, 0.01
REFERENCE = Reference("near-surface", ((0.0, 4.0, -0.3, 0.0, 0.0, 0.0), (3.5 / 0.3, 0.5, 0.0, 0.0, 0.0, 0.0)))
X0 = [0.0] * 12
for _n, _v in (("z", 4.0), ("theta", 0.05), ("u", 1.0), ("w", 0.05), ("q", 0.02)):
    X0[STATE_NAMES.index(_n)] = _v


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    root = tmp_path_factory.mktemp("cosim-parts")
    assert main(["export", "--out", str(root / "plant"), "--fmu", "plant"]) == 0
    assert main(["export", "--out", str(root / "pilot"), "--fmu", "autopilot", "--heading", "30", "--z-min", "0.5"]) == 0
    return root / "plant" / "auvdepth_plant.fmu", root / "pilot" / "auvdepth_autopilot.fmu"


def _setup(plant, pv, pilot, av):
    pilot.setReal(refs(av, reference_names()), list(REFERENCE.table()))
    pilot.setReal(refs(av, ["x_m_rate_max", "x_m0"]), [RATE, X_M0])
    plant.setReal(refs(pv, [f"x0_{n}" for n in STATE_NAMES] + ["x_m0"]), [*X0, X_M0])


def test_fmus_with_autopilot_and_supervisor_reproduce_sim(fmus, vehicle):
    plant, pilot = fmus
    s = SimSettings(controller="backstepping-ndo", t_final=SECONDS, x0=tuple(X0), x_m0=X_M0, heading_deg=30.0,
                    envelope=(0.5, 100.0), x_m_rate_max=RATE)
    run = simulate(vehicle, REFERENCE, s)
    rows = []

    def exchange(k, plant_fmu, pv, pilot_fmu, av):
        rows.append((pilot_fmu.getInteger(refs(av, ["supervisor"]))[0], pilot_fmu.getReal(refs(av, ["delta_r_cmd"]))[0]))

    _, z = cosim(plant, pilot, SECONDS, 0.01, setup=_setup, exchange=exchange)
    z_sim = run.col("z")[1:]
    assert len(z) == len(z_sim) + 1 and np.abs(z[:-1] - z_sim).max() <= TOLERANCE
    acted = run.col("supervisor") != 0
    assert 0 < acted.sum() < len(acted)
    assert abs(np.degrees(run.x[-1, STATE_NAMES.index("psi")]) - 30.0) < 2.0      # the rudder turned it
    # What the autopilot FMU output at each exchange (before its step) is the sim's rudder and flag.
    flags, rudder = np.array(rows)[1:, 0], np.array(rows)[1:, 1]
    np.testing.assert_array_equal(flags, run.col("supervisor")[:len(flags)])
    np.testing.assert_allclose(rudder, run.col("delta_r")[:len(rudder)], rtol=0, atol=TOLERANCE)


def test_without_parts_the_block_is_unchanged(vehicle):
    """The default autopilot block has none of the parts' variables; with them it has all, and the rudder
    output is named for the plant's input."""
    ref = PRESETS["constant"]()
    plain = {v.name for v in autopilot_block(vehicle, "backstepping-ndo", ref).variables}
    names = set(HEADING_OPTS + ENVELOPE_OPTS) | {"delta_r_cmd", "delta_r_law", "psi_err", "supervisor"}
    assert not plain & names
    block = autopilot_block(vehicle, "backstepping-ndo", ref, heading_opts=HeadingGains().opts(0.5),
                            envelope=envelope_opts(0.5, 60.0))
    full = {v.name: v for v in block.variables}
    assert names <= set(full) and plain <= set(full)
    assert full["delta_r_cmd"].causality == "output" and full["z_max"].start == 60.0
    assert [v.name for v in block.variables][:len(plain)] == [v.name for v in
                                                              autopilot_block(vehicle, "backstepping-ndo", ref).variables]


def test_the_parts_fmu_validates(fmus):
    assert validate_fmu(str(fmus[1])) == []
    starts = {v.name: v.start for v in fmpy.read_model_description(str(fmus[1])).modelVariables}
    assert float(starts["psi_d"]) == pytest.approx(np.radians(30.0)) and float(starts["z_min"]) == 0.5


def test_plant_fmu_refuses_the_parts_in_one_line(tmp_path, capsys):
    assert main(["export", "--out", str(tmp_path), "--fmu", "plant", "--heading", "10"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--heading" in err[0]
