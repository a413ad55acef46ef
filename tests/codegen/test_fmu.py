"""Issue 27: the FMI 2.0 co-simulation FMUs -- valid, stable, connectable by name, and strict about misuse."""

import contextlib
import ctypes
import dataclasses
import datetime
import json
import math
import os
import shlex
import subprocess
import xml.etree.ElementTree as ET
import zipfile

import casadi as ca
import numpy as np
import pytest
from auvdepth.codegen import fmu as fmu_export
from auvdepth.control import registry
from auvdepth.control.cosim_autopilot import autopilot_block
from auvdepth.control.cosim_plant import plant_block
from auvdepth.control.gains import controllers
from auvdepth.control.reference import PRESETS
from auvdepth.control.registry import Gain, Law
from auvdepth.model.dynamics import IX
from auvdepth.scripts.cli import main

from ..fmu_master import links, load, refs

fmpy = pytest.importorskip("fmpy")
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import (  # noqa: E402
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.validation import validate_fmu  # noqa: E402

pytestmark = pytest.mark.compiles

LAWS = ("backstepping-ndo", "backstepping-ndo-rate")
HOSTILE = 'quote " apos \' <tag> & amp; ]]> tab\t\x01\x7f caf\u00e9 --> <!-- \\x41'


def _export(out, *args):
    assert main(["export", "--out", str(out), *args]) == 0


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """The plant FMU and the autopilot FMU of each law (composite reference)."""
    root = tmp_path_factory.mktemp("fmus")
    _export(root, "--fmu", "plant")
    paths = {"plant": root / "auvdepth_plant.fmu"}
    for law in LAWS:
        _export(root / law, "--fmu", "autopilot", "--controller", law, "--scenario", "composite")
        paths[law] = root / law / "auvdepth_autopilot.fmu"
    return paths


def _xml(path):
    with zipfile.ZipFile(path) as zf:
        return ET.fromstring(zf.read("modelDescription.xml"))


def test_fmpy_validation_finds_no_problem(fmus):
    for path in fmus.values():
        assert validate_fmu(str(path)) == [], path


def test_zip_holds_description_sources_and_binary(fmus):
    with zipfile.ZipFile(fmus["plant"]) as zf:
        names = set(zf.namelist())
    assert {"modelDescription.xml", "binaries/linux64/auvdepth_plant.so", "sources/fmu_fmi2.c",
            "sources/auvdepth_plant.c", "sources/fmi2Functions.h", "sources/fmu_model.h"} <= names
    listed = {f.get("name") for f in _xml(fmus["plant"]).iter("File")}
    assert listed == {"auvdepth_plant.c", "fmu_fmi2.c"}


def test_every_variable_has_unit_causality_variability(fmus):
    for path in fmus.values():
        for sv in _xml(path).iter("ScalarVariable"):
            assert sv.get("causality") in ("parameter", "input", "output"), sv.get("name")
            assert sv.get("variability") in ("fixed", "tunable", "discrete", "continuous"), sv.get("name")
            typed = sv[0]
            if typed.tag == "Real":
                assert typed.get("unit"), sv.get("name")
            assert (typed.get("start") is None) == (sv.get("causality") == "output"), sv.get("name")


def test_connect_by_name_closes_the_loop(fmus):
    plant = {sv.get("name"): sv for sv in _xml(fmus["plant"]).iter("ScalarVariable")}
    for law in LAWS:
        pilot = {sv.get("name"): sv for sv in _xml(fmus[law]).iter("ScalarVariable")}
        inputs = [n for n, sv in pilot.items() if sv.get("causality") == "input"]
        assert set(inputs) - {"depth_setpoint"} == {"z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r"}
        for n in inputs:
            if n != "depth_setpoint":
                assert plant[n].get("causality") == "output"
                assert plant[n][0].get("unit") == pilot[n][0].get("unit"), n
        for n in ("x_m_cmd", "n_cmd"):
            assert pilot[n].get("causality") == "output" and plant[n].get("causality") == "input"
            assert plant[n][0].get("unit") == pilot[n][0].get("unit")
    # no algebraic loop: the plant's outputs depend on no input at the same instant, the autopilot's on its inputs
    assert {u.get("dependencies") for u in _xml(fmus["plant"]).find("ModelStructure/Outputs")} == {""}
    pilot_inputs = [i + 1 for i, sv in enumerate(_xml(fmus[LAWS[0]]).iter("ScalarVariable"))
                    if sv.get("causality") == "input"]
    for unknown in _xml(fmus[LAWS[0]]).find("ModelStructure/Outputs"):
        assert [int(i) for i in unknown.get("dependencies").split()] == pilot_inputs


def test_value_references_are_stable(fmus, vehicle):
    """The same name has the same value reference in every export (laws, vehicles); a fixed known value."""
    by_law = [{sv.get("name"): sv.get("valueReference") for sv in _xml(fmus[law]).iter("ScalarVariable")}
              for law in LAWS]
    shared = set(by_law[0]) & set(by_law[1])
    assert {"k1", "L", "x_m_cmd", "q", "dt"} <= shared
    assert all(by_law[0][n] == by_law[1][n] for n in shared)
    other = plant_block(vehicle.replace(X_uu=-2.0, I_yy=3.0))
    assert fmu_export.value_references(other) == fmu_export.value_references(plant_block(vehicle))
    assert fmu_export.value_references(other)["x_m_cmd"] == 501387978      # CRC-32 of the name, 31 bits
    plant = {sv.get("name"): int(sv.get("valueReference")) for sv in _xml(fmus["plant"]).iter("ScalarVariable")}
    assert plant["x_m_cmd"] == 501387978


def test_exported_twice_is_byte_identical(tmp_path, monkeypatch):
    """Twice, the second time compiled afresh in another build folder: the same bytes."""
    _export(tmp_path / "a", "--fmu", "autopilot", "--scenario", "composite")
    monkeypatch.setenv("AUVDEPTH_BUILD_DIR", str(tmp_path / "fresh-build"))
    _export(tmp_path / "b", "--fmu", "autopilot", "--scenario", "composite")
    a, b = (tmp_path / d / "auvdepth_autopilot.fmu" for d in ("a", "b"))
    assert a.read_bytes() == b.read_bytes()
    assert (tmp_path / "fresh-build").is_dir()            # it really compiled there


def test_generation_time_comes_from_the_provenance(tmp_path, monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")
    _export(tmp_path, "--fmu", "plant")
    path = tmp_path / "auvdepth_plant.fmu"
    assert _xml(path).get("generationDateAndTime") == "2023-11-14T22:13:20Z"
    with zipfile.ZipFile(path) as zf:
        assert {i.date_time for i in zf.infolist()} == {(2023, 11, 14, 22, 13, 20)}


def test_bad_source_date_epoch_is_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "yesterday")
    assert main(["export", "--out", str(tmp_path), "--fmu", "plant"]) == 2
    err = capsys.readouterr().err
    assert "SOURCE_DATE_EPOCH" in err and "Traceback" not in err


@pytest.mark.parametrize("args", [["--fmu", "plant", "--scenario", "composite"], ["--scenario", "composite"],
                                  ["--fmu", "autopilot", "--with-test"], ["--fmu", "autopilot", "--scenario", "nowhere.toml"],
                                  ["--fmu", "autopilot", "--controller", "pid"],
                                  ["--fmu", "autopilot", "--estimator", "complementary"],
                                  ["--fmu", "plant", "--environment", "realistic"]])
def test_bad_export_options_are_one_line(tmp_path, args, capsys):
    with pytest.raises(SystemExit) if "pid" in args else contextlib.nullcontext():
        assert main(["export", "--out", str(tmp_path), *args]) == 2
    err = capsys.readouterr().err
    assert err.strip() and "Traceback" not in err and len(err.strip().splitlines()) <= 2
    assert not list(tmp_path.glob("*.fmu"))


def test_file_text_reaches_the_xml_only_escaped(tmp_path, vehicle):
    """A hostile vehicle name and file path: the XML parses and carries them (control characters spelled out)."""
    hostile = dataclasses.replace(vehicle, name=HOSTILE)
    block = plant_block(hostile)
    record = {"vehicle": {"name": HOSTILE, "path": HOSTILE}}
    when = datetime.datetime(2024, 1, 1, tzinfo=datetime.UTC)
    path = fmu_export.export_fmu(block, tmp_path, record, when).path
    root = _xml(path)
    expected = HOSTILE.replace("\x01", "\\u0001")
    assert expected in root.get("description")
    assert json.loads(root.find("VendorAnnotations/Tool/Provenance").get("record")) == record
    assert validate_fmu(str(path)) == []


class _Log:
    """FMI callbacks that keep the FMU's log messages."""

    def __init__(self):
        self.messages = []
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
        from fmpy.logging import addLoggerProxy
        addLoggerProxy(ctypes.byref(self.callbacks))

    def _log(self, env, name, status, category, message):
        self.messages.append((status, message.decode()))


def _started(path, log=None):
    fmu, variables = load(path, callbacks=log.callbacks if log else None)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu, variables


def test_misuse_is_an_error_through_the_logger(fmus):
    log = _Log()
    plant, pv = _started(fmus["plant"], log)
    with pytest.raises(FMICallException):
        plant.doStep(0.0, 0.015)                          # not a multiple of h = 0.01
    assert "not a whole multiple of the internal step h" in log.messages[-1][1] and log.messages[-1][0] == 3
    with pytest.raises(FMICallException):
        plant.setReal(refs(pv, ["z"]), [1.0])
    assert "z is an output" in log.messages[-1][1]
    with pytest.raises(FMICallException):
        plant.setReal(refs(pv, ["h"]), [0.02])
    assert "h is a fixed parameter" in log.messages[-1][1]
    with pytest.raises(FMICallException):
        plant.setReal(refs(pv, ["x_m_cmd"]), [float("nan")])
    assert "NaN given for x_m_cmd" in log.messages[-1][1]
    plant.doStep(0.0, 0.02)                               # still usable after refused calls
    with pytest.raises(FMICallException):
        plant.doStep(0.0, 0.01)                           # the FMU is at 0.02 s now
    assert "communication point" in log.messages[-1][1]
    plant.terminate()
    plant.freeInstance()


def test_wrong_guid_is_refused_with_a_message(fmus):
    log = _Log()
    md = fmpy.read_model_description(str(fmus["plant"]))
    slave = fmpy.fmi2.FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}",
                                unzipDirectory=fmpy.extract(str(fmus["plant"])),
                                modelIdentifier=md.coSimulation.modelIdentifier, instanceName="x")
    with pytest.raises(Exception, match="Failed to instantiate"):
        slave.instantiate(callbacks=log.callbacks)
    assert "GUID" in log.messages[-1][1]


def _drive(plant, pv, steps, dt=0.01):
    plant.setReal(refs(pv, ["x_m_cmd", "n_cmd"]), [0.05, 25.0])
    t0 = plant.getRealStatus(2)
    for k in range(steps):
        plant.doStep(t0 + k * dt, dt)
    return plant.getReal(refs(pv, ["z", "theta", "u", "x_G"]))


def test_fmu_state_get_and_set_repeats_the_run(fmus):
    plant, pv = _started(fmus["plant"])
    _drive(plant, pv, 100)
    saved = plant.getFMUstate()
    first = _drive(plant, pv, 300)
    plant.setFMUstate(saved)
    again = _drive(plant, pv, 300)
    assert first == again and first[2] > 0.3               # the vehicle moved, and the same way twice
    plant.freeFMUstate(saved)
    plant.terminate()
    plant.freeInstance()


def test_one_long_step_equals_many_short_ones(fmus):
    """fmi2DoStep over 50 h takes 50 internal steps: the same state as 50 calls of h."""
    a, av = _started(fmus["plant"])
    b, bv = _started(fmus["plant"])
    assert _drive(a, av, 50) == _drive(b, bv, 1, dt=0.5)
    for fmu in (a, b):
        fmu.terminate()
        fmu.freeInstance()


def test_two_fmus_share_a_process_and_connect(fmus):
    """The names the master links are exactly the plant's outputs the autopilot reads and the inputs it drives."""
    (plant, pv), (pilot, av) = load(fmus["plant"]), load(fmus[LAWS[0]])
    read, drive = links(pv, av)
    assert sorted(drive) == ["n_cmd", "x_m_cmd"] and len(read) == 10
    for fmu in (plant, pilot):
        fmu.freeInstance()


def test_blocks_build_for_every_exportable_law(vehicle):
    for law in controllers("embed"):
        block = autopilot_block(vehicle, law, PRESETS["composite"]())
        assert block.outputs.numel_out(0) == len(block.names("output"))
        assert np.isfinite(np.array(block.init(block.start_vector()))).all()


def test_sources_rebuild_the_shipped_binary(fmus, tmp_path):
    """sources/README.txt's compile line, run on the unzipped sources, gives the very binary of the FMU."""
    with zipfile.ZipFile(fmus["plant"]) as zf:
        zf.extractall(tmp_path)
    src = tmp_path / "sources"
    line = next(x.strip() for x in (src / "README.txt").read_text().splitlines() if x.strip().startswith("cc "))
    argv = shlex.split(line.replace("*.c", " ".join(sorted(p.name for p in src.glob("*.c")))))
    argv[0] = os.environ.get("CC") or "cc"                 # the compiler the build cache used
    subprocess.run(argv, cwd=src, check=True, capture_output=True)
    assert (src / "auvdepth_plant.so").read_bytes() == (tmp_path / "binaries/linux64/auvdepth_plant.so").read_bytes()
    strict = ["cc", "-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", "-c", "fmu_fmi2.c", "-o", "w.o"]
    assert subprocess.run(strict, cwd=src, capture_output=True, text=True).returncode == 0      # the wrapper is clean C99


def _pd_law(inputs):
    """A law registered by this test: x_G = Kp (theta - theta_d) with theta_d = -Kz e (no NDO)."""
    theta_d = -inputs.gains[1] * inputs.e
    return inputs.gains[0] * (inputs.x[IX["theta"]] - theta_d), ca.vertcat(0, 0), {"theta_d": theta_d}


@pytest.fixture
def registered_law():
    law = Law("test-fmu-pd", "PD of the FMU test", "test", (Gain("Kp", 0.5, "m/rad"), Gain("Kz", 0.1, "rad/m")),
              _pd_law, supports=frozenset({"embed"}))
    registry.LAWS.register(law)
    yield law.name
    registry.LAWS.unregister(law.name)


def test_a_registered_exportable_law_becomes_an_autopilot_fmu(registered_law, vehicle, tmp_path):
    """Nothing outside this test knows the law: its gains become parameters by name, with the registry's units."""
    block = autopilot_block(vehicle, registered_law, PRESETS["constant"]())
    kp = block.variable("Kp")
    assert (kp.unit, kp.causality, kp.variability, kp.start) == ("m/rad", "parameter", "tunable", 0.5)
    v = np.array(block.start_vector())
    names = [x.name for x in block.variables]
    v[names.index("z")], v[names.index("theta")] = 18.0, 0.1          # 2 m above the 20 m target
    s0 = block.init(v)
    y = dict(zip(block.names("output"), np.array(block.outputs(s0, v, 0.0)).ravel(), strict=True))
    assert math.isclose(y["theta_d"], -0.1 * (18.0 - 20.0)) and math.isclose(y["x_G_cmd"], 0.5 * (0.1 - 0.2))
    when = datetime.datetime(2024, 1, 1, tzinfo=datetime.UTC)
    assert validate_fmu(str(fmu_export.export_fmu(block, tmp_path, {"law": registered_law}, when).path)) == []
