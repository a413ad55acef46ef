"""A run's time series as an MCAP log (``sim --log mcap``, issue 27): what robotics viewers open.

One JSON-encoded channel per kind of signal, each with a JSON schema, named
like its ROS 2 counterpart, so Foxglove Studio (or a ROS 2 bag tool that reads
MCAP) plots the run beside a real vehicle's:

- ``/pose``: ``geometry_msgs/PoseStamped`` (NED position, attitude as a quaternion);
- ``/attitude``: roll, pitch, yaw in rad (the Euler angles the CSV holds);
- ``/twist``: ``geometry_msgs/TwistStamped`` in the body frame (u, v, w; p, q, r);
- ``/depth_setpoint``: z_d and its rate;
- ``/actuator_commands``: counterweight command and position, x_G (and the
  shifter and propeller of an environment run);
- ``/controller/diagnostics``: the law's internal signals (e, theta_d, d_hat, ...);
- an environment run's sensors: ``/depth`` (pressure sensor), ``/imu`` (AHRS
  attitude and rates), ``/dvl`` (velocities), and ``/current``.

Every message's log and publish time is the run's time in nanoseconds; the
header stamp holds the same time.  The provenance record (the CSV head's
``auvdepth-run`` JSON) is the MCAP metadata record ``auvdepth-run``.  Values
are the run's doubles (JSON keeps them exactly; the CSV rounds to 10 digits);
NaN and inf are null.  The file is written atomically.
"""

from __future__ import annotations

import json
import math

import numpy as np

from ... import __version__
from ...errors import InputError
from ...files import atomic_writer
from ...model.dynamics import STATE_NAMES
from .provenance import CSV_RECORD_KEY
from .result import SimResult, output_rows

#: Frames of the pose (earth, north-east-down) and of the twist (body).
EARTH_FRAME, BODY_FRAME = "ned", "base_link"
#: Actuator and diagnostic signals by channel, as far as the run has them (output names of the run).
ACTUATORS = ("x_G_cmd", "x_m_cmd", "x_m", "x_G", "saturated", "x_m_ctrl", "v_m", "n")
DIAGNOSTICS = ("e", "e_meas", "theta_d", "theta_d_dot", "alpha", "beta", "q_d", "q_d_dot", "f_q", "g_q", "d_hat",
               "guard", "d", "fail")
#: Sensor channels of an environment run: topic -> measured channels.
SENSORS = {"/depth": ("z",), "/imu": ("phi", "theta", "psi", "p", "q", "r"), "/dvl": ("u", "v", "w")}


def _number_schema(names) -> dict:
    return {name: {"type": ["number", "null"]} for name in names}


def _vector(*axes) -> dict:
    return {"type": "object", "properties": _number_schema(axes), "required": list(axes)}


_STAMPED = {"header": {"type": "object", "properties": {
    "stamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nanosec": {"type": "integer"}}},
    "frame_id": {"type": "string"}}}}


def _schema(title: str, properties: dict) -> bytes:
    return json.dumps({"title": title, "type": "object", "properties": {**_STAMPED, **properties}},
                      sort_keys=True).encode()


def quaternion(phi, theta, psi) -> tuple:
    """``(x, y, z, w)`` of the ZYX Euler angles (roll phi, pitch theta, yaw psi; eq. 1's convention)."""
    cr, sr = math.cos(phi / 2), math.sin(phi / 2)
    cp, sp = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy)


def _channels(result: SimResult) -> dict:
    """topic -> (schema title, schema properties, message builder of a row's named values)."""
    names = set(result.output_names)
    have = lambda group: tuple(n for n in group if n in names)
    out = {
        "/pose": ("geometry_msgs/PoseStamped", {"pose": {"type": "object", "properties": {
            "position": _vector("x", "y", "z"), "orientation": _vector("x", "y", "z", "w")}}},
            lambda r: {"pose": {"position": {"x": r["x"], "y": r["y"], "z": r["z"]},
                                "orientation": dict(zip("xyzw", quaternion(r["phi"], r["theta"], r["psi"]),
                                                        strict=True))}}),
        "/attitude": ("auvdepth/Attitude (rad)", _number_schema(("roll", "pitch", "yaw")),
                      lambda r: {"roll": r["phi"], "pitch": r["theta"], "yaw": r["psi"]}),
        "/twist": ("geometry_msgs/TwistStamped", {"twist": {"type": "object", "properties": {
            "linear": _vector("x", "y", "z"), "angular": _vector("x", "y", "z")}}},
            lambda r: {"twist": {"linear": {"x": r["u"], "y": r["v"], "z": r["w"]},
                                 "angular": {"x": r["p"], "y": r["q"], "z": r["r"]}}}),
        "/depth_setpoint": ("auvdepth/DepthSetpoint (m, m/s)", _number_schema(("z_d", "z_d_dot")),
                            lambda r: {"z_d": r["z_d"], "z_d_dot": r["z_d_dot"]}),
    }
    for topic, group, title in (("/actuator_commands", have(ACTUATORS), "auvdepth/ActuatorCommands (SI)"),
                                ("/controller/diagnostics", have(DIAGNOSTICS), "auvdepth/ControllerDiagnostics (SI)")):
        out[topic] = (title, _number_schema(group), lambda r, g=group: {n: r[n] for n in g})
    if "z_meas" in names:                                                      # an environment run
        for topic, channels in SENSORS.items():
            out[topic] = (f"auvdepth/Sensor{topic[1:].upper()} (SI, measured)", _number_schema(channels),
                          lambda r, c=channels: {n: r[f"{n}_meas"] for n in c})
        axes = ("north", "east", "down")
        out["/current"] = ("auvdepth/Current (m/s, earth frame)", _number_schema(axes),
                           lambda r: {a: r[f"current_{a}"] for a in axes})
    return out


def _finite(value):
    """JSON-safe: floats as they are, NaN and inf as null (nested dicts too)."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    return value if math.isfinite(value) else None


def write_mcap(result: SimResult, path, record: dict, every: int = 1) -> int:
    """Write ``result`` as an MCAP file at ``path``; return the number of messages.

    Parameters
    ----------
    result : SimResult
    path : path-like
    record : dict
        The run's provenance (:func:`.provenance.run_record`): the metadata record ``auvdepth-run``.
    every : int
        Write the rows the CSV writes (:meth:`.result.SimResult.write_csv`): every ``every``-th and the last.

    Raises
    ------
    InputError
        If the ``mcap`` package is not installed (``pip install mcap``).
    OutputError
        If the file cannot be written (nothing is left under ``path``).
    """
    try:
        from mcap.writer import Writer  # optional dependency: mcap (pip install mcap)
    except ImportError:
        raise InputError("sim --log mcap needs the mcap package: pip install mcap (or pip install "
                         "'auvdepth[test]')") from None
    rows = output_rows(len(result.t), every)
    columns = {n: result.x[rows, i] for i, n in enumerate(STATE_NAMES)}
    columns.update({n: result.y[rows, i] for i, n in enumerate(result.output_names)})
    stamps = np.rint(np.asarray(result.t)[rows] * 1e9).astype(np.int64)
    channels = _channels(result)
    count = 0
    with atomic_writer(path, "wb") as handle:
        writer = Writer(handle)
        writer.start(profile="", library=f"auvdepth {__version__}")
        ids = {}
        for topic, (title, props, _) in channels.items():
            schema = writer.register_schema(name=title, encoding="jsonschema", data=_schema(title, props))
            ids[topic] = writer.register_channel(topic=topic, message_encoding="json", schema_id=schema)
        for k, ns in enumerate(stamps.tolist()):
            row = {n: float(c[k]) for n, c in columns.items()}
            frame = {"/pose": EARTH_FRAME, "/twist": BODY_FRAME}
            for topic, (_, _, build) in channels.items():
                msg = {"header": {"stamp": {"sec": ns // 10**9, "nanosec": ns % 10**9},
                                  "frame_id": frame.get(topic, EARTH_FRAME)}, **_finite(build(row))}
                writer.add_message(ids[topic], log_time=ns, data=json.dumps(msg).encode(), publish_time=ns)
                count += 1
        writer.add_metadata(CSV_RECORD_KEY, {"record": json.dumps(record, separators=(",", ":"))})
        writer.finish()
    return count
