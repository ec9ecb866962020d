"""Sim, planner and recorder as separate processes, with config/slip.yaml.

    ros2 launch slip_ros slip.launch.py [params_file:=FILE] [record:=false] [output:=BAG]
        [real_time_factor:=R] [speed:=V] [height:=H] [state_rate:=HZ] [max_strides:=N]
        [behavior:=B] [target_speed:=V] [target_height:=H] [max_thrust:=U] [on_fault:=F]
        [terrain:=T] [apex_noise_speed:=S] [apex_noise_height:=S] [angle_noise:=S]
        [noise_seed:=N] [use_terrain:=B] [blind_policy:=P] [namespace:=/robot1]

The parameters given as launch arguments are set on top of the parameter file; those
left out keep the file's values (config/slip.yaml: real time, 1.0 m/s, 0.35 m, flat
ground, no noise, ...).  A params_file that does not exist or is not YAML, and an
argument of the wrong type, end the launch with one line before any node starts; a value
a node refuses (e.g. a terrain beyond its bounds) ends that node, with one line.
`ros2 launch slip_ros slip.launch.py --show-args` lists the arguments.

The sim holds its first /clock and apex back until the planner and, with record:=true,
the recorder have subscribed to /slip/apex, and the planner subscribes to /slip/apex only
once the sim and the recorder have subscribed to its topics (both nodes' parameter
wait_for_subscribers), so the bag has every topic from the first stride.  When the sim
exits (max_strides reached, an error) the launch shuts down: the planner stops and the
recorder closes the bag.

namespace:=/robot1 puts the three nodes in /robot1: every topic and service moves with
them (/robot1/slip/apex, /robot1/planner/jump, /robot1/clock, ...; the bag records those),
so robots launched under different namespaces in one domain do not disturb each other.
/clock is remapped to /robot1/clock for the three nodes (rclpy's time source subscribes
the absolute /clock).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, OpaqueFunction, RegisterEventHandler, Shutdown
from launch.conditions import IfCondition
from launch.event_handlers import OnProcessExit
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription

#: launch argument -> (node parameter type, nodes that take it, description); default "" =
#: the parameter file's value
PARAMETER_ARGUMENTS = {
    "real_time_factor": (
        float,
        ("sim",),
        "sim time / wall time; 0 = as fast as possible, lock-stepped with the planner",
    ),
    "speed": (float, ("sim",), "start apex horizontal speed, m/s"),
    "height": (float, ("sim",), "start apex height, m"),
    "state_rate": (
        float,
        ("sim",),
        "/slip/state, /slip/leg, /slip/ground_force rate, Hz of sim time",
    ),
    "max_strides": (
        int,
        ("sim",),
        "the sim stops after this many strides (0 = unlimited), and the launch with it",
    ),
    "behavior": (
        str,
        ("planner",),
        "behaviour at start: run | jump | clear_obstacle | reverse | "
        "shuttle | passive | target | speed | height | hold_energy",
    ),
    "target_speed": (float, ("planner",), "next apex speed for target and speed, m/s (signed)"),
    "target_height": (float, ("planner",), "apex height for height, m"),
    "max_thrust": (float, ("sim", "planner"), "|thrust| limit, fraction of the leg length"),
    "on_fault": (
        str,
        ("sim",),
        "after a failed stride: stop (halt until /sim/reset) | reset (restart from the start apex)",
    ),
    "terrain": (
        str,
        ("sim",),
        "the ground: a YAML file steps: [[x, height], ...] (m) or "
        "random:AMPLITUDE,BLOCK_LENGTH,SEED[,LENGTH[,START]] (m, m, "
        "integer, m, m); the file's '' = flat",
    ),
    "apex_noise_speed": (float, ("sim",), "std of the noise on the speed of /slip/apex, m/s"),
    "apex_noise_height": (float, ("sim",), "std of the noise on the height of /slip/apex, m"),
    "angle_noise": (
        float,
        ("sim",),
        "std of the noise on the touchdown angle the sim applies, rad",
    ),
    "noise_seed": (int, ("sim",), "seed of the noise (numpy default_rng), restarted at each reset"),
    "use_terrain": (
        bool,
        ("planner",),
        "plan above the ground from /slip/terrain: true | false (blind)",
    ),
    "blind_policy": (str, ("planner",), "without a known terrain: table | raibert"),
}
_BOOLEANS = {"true": True, "false": False}


def _typed(name, kind, text):
    if kind is bool:
        if text.strip().lower() not in _BOOLEANS:
            raise ValueError(f"launch argument {name}:={text!r} is not true or false")
        return _BOOLEANS[text.strip().lower()]
    if kind in (float, int):
        try:
            return kind(text)
        except ValueError:
            what = "a number" if kind is float else "an integer"
            raise ValueError(f"launch argument {name}:={text!r} is not {what}") from None
    return text


def _namespace(text):
    """The launch argument namespace: "" or "/" -> "/", "robot1" -> "/robot1"."""
    from rclpy.validate_namespace import validate_namespace

    namespace = "/" + text.strip().strip("/")
    try:
        validate_namespace(namespace)
    except Exception as exc:  # rclpy's InvalidNamespaceException
        why = str(exc).splitlines()[0].removeprefix("Invalid namespace: ").rstrip(":")
        raise ValueError(
            f"launch argument namespace:={text!r} is not a ROS namespace ({why})"
        ) from None
    return namespace


def _params_file(path):
    """The launch argument params_file: a readable YAML file (else ValueError, one line)."""
    import yaml

    try:
        with open(path) as f:
            doc = yaml.safe_load(f)
    except OSError as exc:
        raise ValueError(f"launch argument params_file:={path!r}: {exc.strerror or exc}") from None
    except yaml.YAMLError as exc:
        raise ValueError(
            f"launch argument params_file:={path!r} is not YAML ({' '.join(str(exc).split())})"
        ) from None
    if not isinstance(doc, dict):
        raise ValueError(
            f"launch argument params_file:={path!r} is not a ROS 2 parameter file "
            "(a mapping of node names to ros__parameters)"
        )
    return path


def _nodes(context):
    params = _params_file(LaunchConfiguration("params_file").perform(context))
    namespace = _namespace(LaunchConfiguration("namespace").perform(context))
    # the whole robot in the namespace, its sim time too (the sim publishes it there)
    where = (
        {}
        if namespace == "/"
        else {"namespace": namespace, "remappings": [("/clock", f"{namespace}/clock")]}
    )
    overrides = {"sim": {}, "planner": {}}
    for name, (kind, nodes, _) in PARAMETER_ARGUMENTS.items():
        text = LaunchConfiguration(name).perform(context)
        if text != "":
            for node in nodes:
                overrides[node][name] = _typed(name, kind, text)
    output = LaunchConfiguration("output").perform(context)
    record = IfCondition(LaunchConfiguration("record")).evaluate(context)
    # the sim starts once the planner (and the recorder) subscribed to /slip/apex; the
    # planner subscribes to it once the sim (and the recorder) subscribed to its topics
    overrides["sim"]["wait_for_subscribers"] = 2 if record else 1
    overrides["planner"]["wait_for_subscribers"] = 2 if record else 1
    sim = Node(
        package="slip_ros",
        executable="sim",
        name="sim",
        output="screen",
        parameters=[params, overrides["sim"]],
        **where,
    )
    nodes = [
        sim,
        Node(
            package="slip_ros",
            executable="planner",
            name="planner",
            output="screen",
            parameters=[params, overrides["planner"]],
            **where,
        ),
        # the sim's exit ends the launch: the others get SIGINT, the recorder closes its bag
        RegisterEventHandler(
            OnProcessExit(target_action=sim, on_exit=[Shutdown(reason="the sim exited")])
        ),
    ]
    if record:
        nodes.append(
            Node(
                package="slip_ros",
                executable="recorder",
                name="recorder",
                output="screen",
                parameters=[params, {"output": output}],
                **where,
            )
        )
    return nodes


def generate_launch_description():
    from slip_ros.nodes.launch_signals import signal_without_reaping

    signal_without_reaping()  # a node exiting cleanly is never reported as died (255)
    default_params = os.path.join(get_package_share_directory("slip_ros"), "config", "slip.yaml")
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                "params_file",
                default_value=default_params,
                description="ROS 2 parameter file for sim, planner and recorder",
            ),
            DeclareLaunchArgument("record", default_value="true", description="record an MCAP bag"),
            DeclareLaunchArgument(
                "output",
                default_value="",
                description="bag directory ('' = ./slip_YYYY_MM_DD-HH_MM_SS)",
            ),
            DeclareLaunchArgument(
                "namespace",
                default_value="",
                description="ROS namespace of the robot: sim, planner, recorder "
                "and all their topics and services ('' = none)",
            ),
            *[
                DeclareLaunchArgument(
                    name, default_value="", description=f"{text} ('' = the parameter file's value)"
                )
                for name, (_, _, text) in PARAMETER_ARGUMENTS.items()
            ],
            OpaqueFunction(function=_nodes),
        ]
    )
