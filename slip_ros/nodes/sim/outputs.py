"""The sim's publishers: the stride's stream (a StreamPublisher per run), /diagnostics,
the latched /slip/robot and /slip/terrain.  Every name is relative, so a namespace moves
the whole robot (slip_ros.topics)."""

from __future__ import annotations

import functools
import importlib
import json
import math

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ...model.robot import ROBOT_PARAMETERS, Robot
from ...model.terrain import Terrain
from ...topics import TOPICS, relative
from .report import diagnostic_array
from .stream import StreamPublisher

__all__ = ["Outputs", "message_class", "robot_message", "PACED", "STREAM"]

#: the topics of ``Outputs.pubs`` (reliable, keep-last 1000)
STREAM = (
    "/clock",
    "/slip/state",
    "/slip/apex",
    "/slip/touchdown",
    "/slip/liftoff",
    "/slip/leg",
    "/slip/ground_force",
    "/slip/markers",
    "/diagnostics",
    "/slip/apex_true",
)
#: the topics whose acknowledgements the lock-step pacing waits for (nodes.sim.pacing)
PACED = ("/slip/state", "/slip/leg", "/clock", "/slip/ground_force", "/slip/markers")


@functools.lru_cache(maxsize=None)
def _type_class(type_string: str):
    package, kind, type_name = type_string.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), type_name)


def message_class(name: str, table: dict):
    """The message/service class of a topic or service named in slip_ros.topics
    (``table``: TOPICS or SERVICES)."""
    return _type_class(table[name])


def robot_message(robot: Robot) -> str:
    """The /slip/robot JSON text: mass kg, stiffness N/m, leg_length m, gravity m/s^2, cof,
    max_thrust (fraction of l0)."""
    return json.dumps(
        {name: float(getattr(robot, name)) for name in (*ROBOT_PARAMETERS, "max_thrust")}
    )


class Outputs:
    """The publishers of ``node`` (``pubs``: topic -> publisher of STREAM) and the stream
    of the current run (``stream``, from :meth:`new_stream`)."""

    def __init__(self, node):
        reliable = QoSProfile(
            depth=1000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE
        )
        latched = QoSProfile(
            depth=1,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        self.pubs = {
            name: node.create_publisher(message_class(name, TOPICS), relative(name), reliable)
            for name in STREAM
        }
        self._robot_pub = node.create_publisher(
            message_class("/slip/robot", TOPICS), relative("/slip/robot"), latched
        )
        self._terrain_pub = node.create_publisher(
            message_class("/slip/terrain", TOPICS), relative("/slip/terrain"), latched
        )
        self.stream: StreamPublisher | None = None

    @property
    def paced(self) -> list:
        """The publishers of PACED."""
        return [self.pubs[name] for name in PACED]

    @property
    def last_clock(self) -> float:
        """The last /clock published, s (-inf before the first)."""
        return -math.inf if self.stream is None else self.stream.last_clock

    def new_stream(self, leg_length: float, terrain: Terrain | None) -> StreamPublisher:
        """The stream of a new run: markers of a robot of ``leg_length`` (m) over
        ``terrain``; /clock goes on from the last one."""
        stream = StreamPublisher(self.pubs, leg_length, terrain)
        if self.stream is not None:
            stream.last_clock = self.stream.last_clock
        self.stream = stream
        return stream

    def diagnose(self, name: str, level: bytes, message: str, values: dict, t: float) -> None:
        """One status on /diagnostics, stamped t s of sim time (not before the last /clock)."""
        last = self.last_clock
        if math.isfinite(last):
            t = max(t, last)
        self.pubs["/diagnostics"].publish(diagnostic_array(name, level, message, values, t))

    def publish_robot(self, robot: Robot) -> None:
        """The robot in force on /slip/robot (latched)."""
        msg = message_class("/slip/robot", TOPICS)()
        msg.data = robot_message(robot)
        self._robot_pub.publish(msg)

    def publish_terrain(self, msg) -> None:
        """A /slip/terrain message (nav_msgs/Path, latched)."""
        self._terrain_pub.publish(msg)
