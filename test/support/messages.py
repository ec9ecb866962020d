"""What the ROS tests read off messages (stamps, the leg angle) and the QoS they
subscribe with."""

import math

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: every message kept, delivered reliably
KEEP_ALL = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
#: the last message kept for late subscribers (/slip/robot, /slip/terrain, /slip/behavior)
LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)


def stamp(msg) -> float:
    """The header stamp (s)."""
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def stamp_clock(msg) -> float:
    """A /clock message's time (s)."""
    return msg.clock.sec + 1e-9 * msg.clock.nanosec


def statuses(arrays, name=None, level=None) -> list:
    """The statuses of the DiagnosticArray messages ARRAYS, in order, those named NAME and
    of LEVEL where given."""
    return [
        s
        for a in arrays
        for s in a.status
        if (name is None or s.name == name) and (level is None or s.level == level)
    ]


def status_values(status) -> dict:
    """A status's key-value pairs."""
    return {kv.key: kv.value for kv in status.values}


def leg_angle(q) -> float:
    """The leg angle (rad from the vertical, + = foot ahead) of an orientation that turns
    by it about -y, as on /slip/touchdown."""
    return -2.0 * math.atan2(q.y, q.w)
