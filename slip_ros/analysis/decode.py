"""The fields the analysis uses, per topic, from a bag's message batches.

Three decoders give the same columns:

- ``numpy`` (default): :mod:`.cdr` reads the fields of Odometry, WrenchStamped,
  JointState and Float64 straight from the CDR bytes with numpy, all messages of a
  batch at once, and walks the few String and DiagnosticArray messages with struct;
  a message it does not read (another encapsulation, a count past its end) is decoded
  with mcap_ros2.  No ROS install needed.
- ``rclpy``: every message through rclpy's deserializer (``rclpy.serialization``).
- ``mcap_ros2``: every message through mcap_ros2's dynamic decoder (the schemas embedded
  in the bag), one message object each: the reference, and the slowest.

Columns per message type (numpy arrays, one entry per message decoded):
Odometry sec, nanosec, x, z, qy, qw, vx, vz; WrenchStamped sec, nanosec, fx, fz;
JointState sec, nanosec, position, effort (of the ``leg_length`` joint; 0 where absent),
has (the message names it with a position and an effort), angle (position of the
``leg_angle`` joint; 0 where absent), has_length and has_angle (the joint is named and
has a position), names and positions (their counts; /slip/leg_command is checked with
them as the sim checks it); Float64 data; String data (str); DiagnosticArray sec, nanosec and
status (tuples level, name, message, ((key, value), ...))); Path sec, nanosec and
points (((x, z), ...) of its poses, m; a few messages a bag: decoded as objects);
JointTrajectory sec, nanosec, joints (its joint_names) and trajectory (((time_from_start
s, positions), ...); one message a stride: decoded as objects).  Every
topic also has
``log_time_ns`` and ``write_key`` ((file, chunk, record): the order messages were
written in).  Messages that no decoder can read are counted in ``failed``.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field

import numpy as np

from ..bag import BagMessage, BagReader
from . import cdr

__all__ = ["DECODERS", "COLUMNS", "TopicColumns", "decode_topics"]

DECODERS = ("numpy", "rclpy", "mcap_ros2")

#: message type -> column -> dtype
COLUMNS = {
    "nav_msgs/msg/Odometry": {
        "sec": np.int64,
        "nanosec": np.int64,
        "x": float,
        "z": float,
        "qy": float,
        "qw": float,
        "vx": float,
        "vz": float,
    },
    "geometry_msgs/msg/WrenchStamped": {
        "sec": np.int64,
        "nanosec": np.int64,
        "fx": float,
        "fz": float,
    },
    "sensor_msgs/msg/JointState": {
        "sec": np.int64,
        "nanosec": np.int64,
        "position": float,
        "effort": float,
        "has": bool,
        "angle": float,
        "has_angle": bool,
        "has_length": bool,
        "names": np.int64,
        "positions": np.int64,
    },
    "std_msgs/msg/Float64": {"data": float},
    "std_msgs/msg/String": {"data": object},
    "diagnostic_msgs/msg/DiagnosticArray": {"sec": np.int64, "nanosec": np.int64, "status": object},
    "nav_msgs/msg/Path": {"sec": np.int64, "nanosec": np.int64, "points": object},
    "trajectory_msgs/msg/JointTrajectory": {
        "sec": np.int64,
        "nanosec": np.int64,
        "joints": object,
        "trajectory": object,
    },
}
_JOINT = "leg_length"
_ANGLE_JOINT = "leg_angle"


@dataclass
class TopicColumns:
    """One topic's decoded messages, in write order."""

    topic: str
    type: str
    columns: dict
    log_time_ns: np.ndarray
    write_key: np.ndarray  # (n, 3) int64: file, chunk, record
    failed: int = 0
    first_error: str | None = None
    decoded_by: dict = field(default_factory=dict)  # decoder -> messages

    def __len__(self) -> int:
        return int(self.log_time_ns.size)


def _level(value) -> int:
    return int.from_bytes(value, "little") if isinstance(value, (bytes, bytearray)) else int(value)


def _row(type_name: str, msg) -> dict:
    """The columns of one decoded message object (rclpy's or mcap_ros2's: same fields)."""
    if type_name == "std_msgs/msg/Float64":
        return {"data": msg.data}
    if type_name == "std_msgs/msg/String":
        return {"data": str(msg.data)}
    stamp = msg.header.stamp
    row = {"sec": stamp.sec, "nanosec": stamp.nanosec}
    if type_name == "nav_msgs/msg/Odometry":
        p, q, v = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist.linear
        row.update(x=p.x, z=p.z, qy=q.y, qw=q.w, vx=v.x, vz=v.z)
    elif type_name == "geometry_msgs/msg/WrenchStamped":
        f = msg.wrench.force
        row.update(fx=f.x, fz=f.z)
    elif type_name == "sensor_msgs/msg/JointState":
        names, position, effort = list(msg.name), list(msg.position), list(msg.effort)
        i = names.index(_JOINT) if _JOINT in names else -1
        a = names.index(_ANGLE_JOINT) if _ANGLE_JOINT in names else -1
        has_length, has_angle = 0 <= i < len(position), 0 <= a < len(position)
        has = has_length and i < len(effort)
        row.update(
            position=float(position[i]) if has_length else 0.0,
            effort=float(effort[i]) if has else 0.0,
            has=has,
            angle=float(position[a]) if has_angle else 0.0,
            has_angle=has_angle,
            has_length=has_length,
            names=len(names),
            positions=len(position),
        )
    elif type_name == "trajectory_msgs/msg/JointTrajectory":
        row["joints"] = tuple(str(n) for n in msg.joint_names)
        row["trajectory"] = tuple(
            (
                int(p.time_from_start.sec) + int(p.time_from_start.nanosec) * 1e-9,
                tuple(float(x) for x in p.positions),
            )
            for p in msg.points
        )
    elif type_name == "nav_msgs/msg/Path":
        row["points"] = tuple(
            (float(p.pose.position.x), float(p.pose.position.z)) for p in msg.poses
        )
    elif type_name == "diagnostic_msgs/msg/DiagnosticArray":
        row["status"] = tuple(
            (
                _level(s.level),
                str(s.name),
                str(s.message),
                tuple((str(kv.key), str(kv.value)) for kv in s.values),
            )
            for s in msg.status
        )
    return row


class _ObjectDecoder:
    """bytes -> message object, by mcap_ros2 (the bag's schemas) or rclpy."""

    def __init__(self, reader: BagReader, kind: str):
        self.reader, self.kind, self._classes = reader, kind, {}
        if kind == "rclpy":
            try:
                from rclpy.serialization import deserialize_message
            except ImportError as exc:
                raise ValueError(f"decoder rclpy: rclpy is not importable ({exc})") from None
            self._deserialize = deserialize_message

    def __call__(self, type_name: str, data: bytes):
        if self.kind == "mcap_ros2":
            return self.reader.decode(BagMessage("", type_name, data, 0, 0, 0))
        cls = self._classes.get(type_name)
        if cls is None:
            package, _, name = type_name.split("/")
            try:
                cls = getattr(importlib.import_module(f"{package}.msg"), name)
            except (ImportError, AttributeError) as exc:
                raise ValueError(
                    f"decoder rclpy: no message class for {type_name} ({exc})"
                ) from None
            self._classes[type_name] = cls
        return self._deserialize(data, cls)


def decode_topics(reader: BagReader, topics: dict, decoder: str = "numpy") -> dict:
    """topic -> TopicColumns for ``topics`` (name -> type, a type of COLUMNS each)."""
    if decoder not in DECODERS:
        raise ValueError(f"decoder {decoder!r} is not one of {', '.join(DECODERS)}")
    objects = _ObjectDecoder(reader, "rclpy" if decoder == "rclpy" else "mcap_ros2")
    parts: dict[str, list] = {t: [] for t in topics}
    out: dict[str, TopicColumns] = {}
    for t, type_name in topics.items():
        out[t] = TopicColumns(t, type_name, {}, np.empty(0, np.int64), np.empty((0, 3), np.int64))
    for batch in reader.batches(list(topics)) if topics else ():
        type_name = topics[batch.topic]
        spec = COLUMNS[type_name]
        n = len(batch)
        tc = out[batch.topic]
        fast = cdr.READERS.get(type_name) if decoder == "numpy" else None
        if fast is not None:
            cols, ok = fast(batch)
            cols = {k: np.asarray(cols[k], dtype=spec[k]) for k in spec}
            tc.decoded_by["numpy"] = tc.decoded_by.get("numpy", 0) + int(ok.sum())
        else:
            cols = {
                k: (np.empty(n, dtype=object) if d is object else np.zeros(n, dtype=d))
                for k, d in spec.items()
            }
            ok = np.zeros(n, dtype=bool)
        for i in np.flatnonzero(~ok):
            try:
                row = _row(type_name, objects(type_name, batch.data(int(i))))
            except Exception as exc:  # noqa: BLE001 - a corrupt message: count it, keep the rest
                tc.failed += 1
                if tc.first_error is None:
                    tc.first_error = f"{type(exc).__name__}: {exc}"
                continue
            for k in spec:
                cols[k][i] = row[k]
            ok[i] = True
            tc.decoded_by[objects.kind] = tc.decoded_by.get(objects.kind, 0) + 1
        key = np.column_stack((np.full(n, batch.file), batch.chunk, batch.record))
        parts[batch.topic].append(
            ({k: v[ok] for k, v in cols.items()}, batch.log_time_ns[ok], key[ok])
        )
    for t, type_name in topics.items():
        tc = out[t]
        if parts[t]:
            tc.columns = {
                k: np.concatenate([p[0][k] for p in parts[t]]) for k in COLUMNS[type_name]
            }
            tc.log_time_ns = np.concatenate([p[1] for p in parts[t]])
            tc.write_key = np.concatenate([p[2] for p in parts[t]]).astype(np.int64)
        else:
            tc.columns = {k: np.empty(0, dtype=d) for k, d in COLUMNS[type_name].items()}
        order = np.lexsort(tc.write_key.T[::-1]) if len(tc) else np.empty(0, np.int64)
        tc.columns = {k: v[order] for k, v in tc.columns.items()}
        tc.log_time_ns, tc.write_key = tc.log_time_ns[order], tc.write_key[order]
    return out
