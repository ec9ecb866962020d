"""Names and types of every topic and service of the package (one place for nodes,
recorder, replay and analysis).  Types are given as rosbag2 spells them.

Namespaces.  The names below are those of a robot in the root namespace (the default).
The nodes create their topics and services with the :func:`relative` names
(``slip/apex``, ``planner/jump``, ``clock``, ``diagnostics``, ...), so that a namespace
(``--ros-args -r __ns:=/robot1``, or the launch file's ``namespace:=/robot1``) moves a
whole robot: /robot1/slip/apex, /robot1/planner/jump, /robot1/clock (each lock-step sim
has its own sim time), /robot1/diagnostics (a robot's statuses stay with the robot; a
global aggregator takes them with ``-r diagnostics:=/diagnostics``).  A bag of a
namespaced robot holds the namespaced names; :func:`split_namespace` and
:func:`robot_namespaces` take them apart.
"""

from __future__ import annotations

__all__ = [
    "TOPICS",
    "LATCHED_TOPICS",
    "DEFAULT_RECORD_TOPICS",
    "SERVICES",
    "BEHAVIORS",
    "ROOT",
    "relative",
    "in_namespace",
    "split_namespace",
    "base_name",
    "robot_namespaces",
]

#: topic -> message type
TOPICS = {
    "/clock": "rosgraph_msgs/msg/Clock",
    "/slip/state": "nav_msgs/msg/Odometry",
    "/slip/apex": "nav_msgs/msg/Odometry",
    "/slip/touchdown": "nav_msgs/msg/Odometry",
    "/slip/liftoff": "nav_msgs/msg/Odometry",
    "/slip/leg": "sensor_msgs/msg/JointState",
    "/slip/ground_force": "geometry_msgs/msg/WrenchStamped",
    "/slip/markers": "visualization_msgs/msg/MarkerArray",
    "/slip/touchdown_angle": "std_msgs/msg/Float64",
    "/slip/leg_command": "sensor_msgs/msg/JointState",
    "/slip/leg_trajectory": "trajectory_msgs/msg/JointTrajectory",
    "/slip/behavior": "std_msgs/msg/String",
    "/slip/prediction": "nav_msgs/msg/Odometry",
    "/slip/robot": "std_msgs/msg/String",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    # the sim's world (nodes.sim.world): the true apex beside a noisy /slip/apex, the
    # terrain, and the pushes it is given
    "/slip/apex_true": "nav_msgs/msg/Odometry",
    "/slip/terrain": "nav_msgs/msg/Path",
    "/sim/push": "geometry_msgs/msg/Vector3Stamped",
}

#: topics published transient-local (late joiners get the last message)
LATCHED_TOPICS = ("/slip/behavior", "/slip/robot", "/slip/terrain")

#: what the recorder records by default: everything the sim and planner publish
DEFAULT_RECORD_TOPICS = tuple(TOPICS)

#: service -> type
SERVICES = {
    "/sim/reset": "std_srvs/srv/Trigger",
    "/recorder/stop": "std_srvs/srv/Trigger",
}

#: the planner's behaviours, each with its service /planner/<behavior> (the last three
#: use the thrust: energy pumping and dumping)
BEHAVIORS = (
    "run",
    "jump",
    "clear_obstacle",
    "reverse",
    "shuttle",
    "passive",
    "target",
    "speed",
    "height",
    "hold_energy",
)
SERVICES.update({f"/planner/{b}": "std_srvs/srv/Trigger" for b in BEHAVIORS})


#: the root namespace
ROOT = "/"


def relative(name: str) -> str:
    """The name a node creates for a topic or service of the tables above:
    ``"/slip/apex"`` -> ``"slip/apex"``, resolved in the node's namespace."""
    if name not in TOPICS and name not in SERVICES:
        raise ValueError(f"{name!r} is not a slip_ros topic or service")
    return name[1:]


def in_namespace(name: str, namespace: str) -> str:
    """A table name in ``namespace``: ``("/slip/apex", "/robot1")`` -> ``"/robot1/slip/apex"``
    (``"/"``: the name itself)."""
    return name if namespace == ROOT else namespace.rstrip("/") + name


#: the table names, longest first (a namespace is what is left in front of one)
_BASES = sorted({*TOPICS, *SERVICES}, key=len, reverse=True)


def split_namespace(name: str) -> tuple[str, str] | None:
    """``"/robot1/slip/apex"`` -> ``("/robot1", "/slip/apex")``, ``"/slip/apex"`` ->
    ``("/", "/slip/apex")``; None for a name that is no topic or service of the tables
    in any namespace."""
    for base in _BASES:
        if name == base:
            return ROOT, base
        if name.endswith(base) and name.startswith("/") and len(name) > len(base) + 1:
            return name[: -len(base)], base
    return None


def base_name(name: str) -> str:
    """The table name of ``name`` in any namespace (``"/robot1/clock"`` -> ``"/clock"``);
    ``name`` itself when it is none."""
    split = split_namespace(name)
    return name if split is None else split[1]


def robot_namespaces(names) -> list[str]:
    """The namespaces of the robots among topic ``names`` (a bag's, the graph's), sorted:
    those holding a /slip/ topic of :data:`TOPICS` ("/" for the root namespace)."""
    found = set()
    for name in names:
        split = split_namespace(name)
        if split is not None and split[1].startswith("/slip/") and split[1] in TOPICS:
            found.add(split[0])
    return sorted(found)
