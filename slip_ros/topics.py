"""Names and types of every topic and service of the package (one place for nodes,
recorder, replay and analysis).  Types are given as rosbag2 spells them."""
from __future__ import annotations

__all__ = ["TOPICS", "LATCHED_TOPICS", "DEFAULT_RECORD_TOPICS", "SERVICES", "BEHAVIORS"]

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
    "/slip/behavior": "std_msgs/msg/String",
    "/slip/prediction": "nav_msgs/msg/Odometry",
    "/slip/robot": "std_msgs/msg/String",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    # the sim's world (nodes.sim_world): the true apex beside a noisy /slip/apex, the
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
BEHAVIORS = ("run", "jump", "clear_obstacle", "reverse", "shuttle", "passive", "target",
             "speed", "height", "hold_energy")
SERVICES.update({f"/planner/{b}": "std_srvs/srv/Trigger" for b in BEHAVIORS})
