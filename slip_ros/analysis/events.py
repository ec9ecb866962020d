"""Read what the analysis needs from a bag, in one pass, into time-ordered arrays.

Times are sim time in s: the header stamp of stamped messages (Odometry, WrenchStamped,
JointState, DiagnosticArray), the MCAP log time of the others (Float64 commands, String
behaviours), which the slip_ros recorder takes from /clock at receipt.  Leg angles are
rad from the vertical (+ = foot ahead in +x), recovered from the event orientation
q = (0, -sin(g/2), 0, cos(g/2)) as g = -2 atan2(q.y, q.w) (see slip_ros.nodes.sim).

Messages that fail to decode, and topics recorded with an unexpected type, are skipped
and reported in :attr:`BagEvents.warnings`; nothing is guessed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..bag import BagReader
from ..topics import TOPICS

__all__ = ["Track", "Status", "BagEvents", "read_events", "EVENT_TOPICS", "leg_angle"]

#: the topics a stride table cannot be made without
EVENT_TOPICS = ("/slip/apex", "/slip/touchdown", "/slip/liftoff")
_ODOMETRY = ("/slip/apex", "/slip/touchdown", "/slip/liftoff", "/slip/state", "/slip/prediction")
_READ = _ODOMETRY + ("/slip/ground_force", "/slip/leg", "/slip/touchdown_angle",
                     "/slip/behavior", "/diagnostics")


def leg_angle(q) -> float:
    """Leg angle (rad) of a leg-frame quaternion as the sim publishes it (rotation about -y)."""
    return -2.0 * math.atan2(q.y, q.w)


def _stamp(header) -> float:
    return (header.stamp.sec * 1_000_000_000 + header.stamp.nanosec) / 1e9


@dataclass
class Track:
    """Body states at times t (s): x, z (m), vx, vz (m/s) and leg angle (rad; NaN where
    the message carries none).  Columns are numpy arrays of equal length."""

    t: np.ndarray
    x: np.ndarray
    z: np.ndarray
    vx: np.ndarray
    vz: np.ndarray
    angle: np.ndarray

    def __len__(self) -> int:
        return int(self.t.size)

    @classmethod
    def of(cls, rows: list[tuple]) -> "Track":
        a = np.array(rows, dtype=float).reshape(-1, 6)
        order = np.argsort(a[:, 0], kind="stable")
        return cls(*(a[order, i] for i in range(6)))


@dataclass(frozen=True)
class Status:
    """One diagnostic_msgs/DiagnosticStatus: time (s), level (0 OK, 1 WARN, 2 ERROR,
    3 STALE), name, message and its key/value pairs."""

    t: float
    level: int
    name: str
    message: str
    values: dict

    def number(self, key: str) -> float:
        """A value as float (NaN if absent or not a number)."""
        try:
            return float(self.values[key])
        except (KeyError, ValueError):
            return math.nan


@dataclass
class BagEvents:
    """Everything read from one bag.  ``counts`` are the bag's per-topic message counts
    (all topics), ``types`` the recorded type of each topic."""

    path: str
    counts: dict
    types: dict
    truncated: bool
    reason: str | None
    start: float                      # s, first / last log time of the bag
    end: float
    apex: Track
    touchdown: Track
    liftoff: Track
    state: Track
    prediction: Track                 # apex it was made at (t), predicted next apex (x, z, vx)
    force_t: np.ndarray               # /slip/ground_force: s, N (horizontal, normal)
    force_x: np.ndarray
    force_z: np.ndarray
    leg_t: np.ndarray                 # /slip/leg: s, leg length m, spring force N
    leg_length: np.ndarray
    spring_force: np.ndarray
    command_t: np.ndarray             # /slip/touchdown_angle: s, rad
    command: np.ndarray
    behaviors: list = field(default_factory=list)   # (t s, label)
    statuses: list = field(default_factory=list)    # Status, time order
    warnings: list = field(default_factory=list)

    def has(self, topic: str) -> bool:
        return self.counts.get(topic, 0) > 0


def read_events(reader: BagReader) -> BagEvents:
    """Decode the event, state, force, leg, command, behaviour and diagnostics topics."""
    warnings: list[str] = []
    types = {name: info.type for name, info in reader.topics.items()}
    wanted = []
    for topic in _READ:
        if topic not in types:
            continue
        if types[topic] != TOPICS[topic]:
            warnings.append(f"topic {topic} has type {types[topic]}, expected {TOPICS[topic]}: "
                            "ignored")
            continue
        wanted.append(topic)
    rows: dict[str, list] = {t: [] for t in _READ}
    behaviors, statuses = [], []
    failed: dict[str, int] = {}
    first_error: dict[str, str] = {}
    for m in (reader.messages(wanted) if wanted else ()):
        try:
            msg = reader.decode(m)
            topic = m.topic
            if topic in _ODOMETRY:
                p, v = msg.pose.pose, msg.twist.twist.linear
                angle = leg_angle(p.orientation) if topic in ("/slip/touchdown", "/slip/liftoff",
                                                              "/slip/prediction") else math.nan
                rows[topic].append((_stamp(msg.header), p.position.x, p.position.z, v.x, v.z, angle))
            elif topic == "/slip/ground_force":
                f = msg.wrench.force
                rows[topic].append((_stamp(msg.header), f.x, f.z))
            elif topic == "/slip/leg":
                names = list(msg.name)
                if "leg_length" in names:
                    i = names.index("leg_length")
                    rows[topic].append((_stamp(msg.header), msg.position[i], msg.effort[i]))
            elif topic == "/slip/touchdown_angle":
                rows[topic].append((m.log_time_ns / 1e9, msg.data))
            elif topic == "/slip/behavior":
                behaviors.append((m.log_time_ns / 1e9, str(msg.data)))
            elif topic == "/diagnostics":
                t = _stamp(msg.header)
                for s in msg.status:
                    level = s.level if isinstance(s.level, int) else int.from_bytes(s.level, "little")
                    statuses.append(Status(t, int(level), s.name, s.message,
                                           {kv.key: kv.value for kv in s.values}))
        except Exception as exc:  # a corrupt message: count it, keep the rest
            failed[m.topic] = failed.get(m.topic, 0) + 1
            first_error.setdefault(m.topic, f"{type(exc).__name__}: {exc}")
    for topic, n in failed.items():
        warnings.append(f"{n} message(s) on {topic} could not be decoded "
                        f"(first: {first_error[topic]}): skipped")

    def cols(topic, n):
        a = np.array(rows[topic], dtype=float).reshape(-1, n)
        a = a[np.argsort(a[:, 0], kind="stable")]
        return tuple(a[:, i] for i in range(n))

    force = cols("/slip/ground_force", 3)
    leg = cols("/slip/leg", 3)
    command = cols("/slip/touchdown_angle", 2)
    behaviors.sort(key=lambda b: b[0])
    statuses.sort(key=lambda s: s.t)
    counts = dict(reader.message_counts)
    return BagEvents(
        path=str(reader.path), counts=counts, types=types, truncated=reader.truncated,
        reason=reader.reason, start=reader.start_ns / 1e9, end=reader.end_ns / 1e9,
        apex=Track.of(rows["/slip/apex"]), touchdown=Track.of(rows["/slip/touchdown"]),
        liftoff=Track.of(rows["/slip/liftoff"]), state=Track.of(rows["/slip/state"]),
        prediction=Track.of(rows["/slip/prediction"]),
        force_t=force[0], force_x=force[1], force_z=force[2],
        leg_t=leg[0], leg_length=leg[1], spring_force=leg[2],
        command_t=command[0], command=command[1],
        behaviors=behaviors, statuses=statuses, warnings=warnings)
