"""Issue 27: ``sim --log mcap`` writes the run as MCAP: ROS-named JSON channels, ns timestamps, the provenance."""

import json
import math
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from auvdepth.scripts.cli import main
from auvdepth.scripts.simulation.mcap_log import quaternion
from auvdepth.scripts.simulation.saved_run import read_run

mcap_reader = pytest.importorskip("mcap.reader")

pytestmark = pytest.mark.compiles


def _run(tmp_path, *extra):
    assert main(["sim", "composite", "--t-final", "20", "--out", str(tmp_path), "--name", "run", "--no-plot",
                 "--log", "mcap", *extra]) == 0
    with open(tmp_path / "run.mcap", "rb") as handle:
        reader = mcap_reader.make_reader(handle)
        messages = {}
        for schema, channel, message in reader.iter_messages():
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
            assert message.log_time == message.publish_time
            messages.setdefault(channel.topic, []).append((message.log_time, json.loads(message.data)))
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    return messages, metadata


def _csv(path):
    """The CSV's columns by name (header ``name [unit]``), and its provenance record."""
    lines = path.read_text().splitlines()
    record = json.loads(next(x for x in lines if x.startswith("# auvdepth-run: ")).split(": ", 1)[1])
    header = next(x for x in lines if not x.startswith("#"))
    names = [h.split(" [")[0] for h in header.split(",")]
    data = np.loadtxt(path, delimiter=",", comments="#", skiprows=lines.index(header) + 1)
    return dict(zip(names, data.T, strict=True)), record


def _same(mcap_values, csv_values):
    """The MCAP's doubles, rounded as the CSV writes them (%.10g), are the CSV's numbers."""
    rounded = np.array([float(f"{v:.10g}") for v in mcap_values])
    np.testing.assert_array_equal(rounded, csv_values)


def test_mcap_channels_equal_the_csv(tmp_path):
    messages, metadata = _run(tmp_path)
    cols, record = _csv(tmp_path / "run.csv")
    assert {"/pose", "/attitude", "/twist", "/depth_setpoint", "/actuator_commands",
            "/controller/diagnostics"} <= set(messages)
    n = len(cols["t"])
    assert all(len(v) == n for v in messages.values())
    stamps = [ns for ns, _ in messages["/pose"]]
    assert stamps == [round(t * 1e9) for t in cols["t"]] and stamps[1] - stamps[0] == 10_000_000   # ns, dt = 0.01 s
    pose = [m for _, m in messages["/pose"]]
    assert pose[5]["header"]["stamp"] == {"sec": 0, "nanosec": 50_000_000}
    for axis in "xyz":
        _same([m["pose"]["position"][axis] for m in pose], cols[axis])
    _same([m["pitch"] for _, m in messages["/attitude"]], cols["theta"])
    _same([m["twist"]["angular"]["y"] for _, m in messages["/twist"]], cols["q"])
    _same([m["twist"]["linear"]["x"] for _, m in messages["/twist"]], cols["u"])
    _same([m["z_d"] for _, m in messages["/depth_setpoint"]], cols["z_d"])
    _same([m["x_m"] for _, m in messages["/actuator_commands"]], cols["x_m"])
    _same([m["d_hat"] for _, m in messages["/controller/diagnostics"]], cols["d_hat"])
    k = n // 2                                                  # the quaternion is the Euler angles' (eq. 1, ZYX)
    q = pose[k]["pose"]["orientation"]
    assert math.isclose(math.asin(2 * (q["w"] * q["y"] - q["z"] * q["x"])), cols["theta"][k], abs_tol=1e-9)
    assert math.isclose(q["x"] ** 2 + q["y"] ** 2 + q["z"] ** 2 + q["w"] ** 2, 1.0)
    assert json.loads(metadata["auvdepth-run"]["record"]) == record
    assert read_run(tmp_path / "run.csv")[0].t.size == n        # the CSV beside it is still a readable run


def test_environment_run_has_the_sensor_channels(tmp_path):
    messages, _ = _run(tmp_path, "--environment", "realistic")
    cols, _ = _csv(tmp_path / "run.csv")
    assert {"/depth", "/imu", "/dvl", "/current"} <= set(messages)
    _same([m["z"] for _, m in messages["/depth"]], cols["z_meas"])
    _same([m["q"] for _, m in messages["/imu"]], cols["q_meas"])
    _same([m["u"] for _, m in messages["/dvl"]], cols["u_meas"])
    assert np.abs(cols["z_meas"] - cols["z"]).max() > 0.01          # measured, not the true depth


def test_quaternion_of_zero_and_of_a_pitch():
    assert quaternion(0.0, 0.0, 0.0) == (0.0, 0.0, 0.0, 1.0)
    x, y, z, w = quaternion(0.0, 0.5, 0.0)
    assert (x, z) == (0.0, 0.0) and math.isclose(y, math.sin(0.25)) and math.isclose(w, math.cos(0.25))


def test_an_interrupted_run_keeps_its_rows_in_the_mcap_too(tmp_path):
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "auvdepth", "sim", "constant", "--t-final", "200000",
                             "--decimate", "10000", "--no-plot", "--out", str(out), "--name", "long", "--log", "mcap"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(6.0)                                      # imports (and a compile), then inside the C run
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "(and its .mcap)" in err, err
    cols, _ = _csv(out / "long.csv")
    with open(out / "long.mcap", "rb") as handle:
        reader = mcap_reader.make_reader(handle)
        depth = [json.loads(m.data)["pose"]["position"]["z"] for _, c, m in reader.iter_messages(topics=["/pose"])]
    assert len(depth) == len(cols["t"]) >= 1
    _same(depth, cols["z"])
