"""Sim, planner and recorder as separate processes, with config/slip.yaml.

    ros2 launch slip_ros slip.launch.py [params_file:=FILE] [record:=false] [output:=BAG]
        [real_time_factor:=1.0] [speed:=1.0] [height:=0.35] [state_rate:=200.0]
        [behavior:=run] [target_speed:=1.5]

The parameters given as launch arguments are set on top of the parameter file; those
left out keep the file's values (real_time_factor excepted: 1.0, real time, unless
given; 0 = as fast as possible, lock-stepped with the planner).
`ros2 launch slip_ros slip.launch.py --show-args` lists the arguments.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

#: launch argument -> (node parameter type, nodes that take it, description); default "" =
#: the parameter file's value
PARAMETER_ARGUMENTS = {
    "real_time_factor": (float, ("sim",), "sim time / wall time; 0 = as fast as possible, "
                                          "lock-stepped with the planner"),
    "speed": (float, ("sim",), "start apex horizontal speed, m/s"),
    "height": (float, ("sim",), "start apex height, m"),
    "state_rate": (float, ("sim",), "/slip/state, /slip/leg, /slip/ground_force rate, Hz of sim time"),
    "behavior": (str, ("planner",), "behaviour at start: run | jump | clear_obstacle | reverse | "
                                    "shuttle | passive | target"),
    "target_speed": (float, ("planner",), "next apex speed for target, m/s (signed)"),
}
DEFAULTS = {"real_time_factor": "1.0"}


def _typed(name, kind, text):
    if kind is float:
        try:
            return float(text)
        except ValueError:
            raise ValueError(f"launch argument {name}:={text!r} is not a number") from None
    return text


def _nodes(context):
    params = LaunchConfiguration("params_file").perform(context)
    overrides = {"sim": {}, "planner": {}}
    for name, (kind, nodes, _) in PARAMETER_ARGUMENTS.items():
        text = LaunchConfiguration(name).perform(context)
        if text != "":
            for node in nodes:
                overrides[node][name] = _typed(name, kind, text)
    output = LaunchConfiguration("output").perform(context)
    return [
        Node(package="slip_ros", executable="sim", name="sim", output="screen",
             parameters=[params, overrides["sim"]]),
        Node(package="slip_ros", executable="planner", name="planner", output="screen",
             parameters=[params, overrides["planner"]]),
        Node(package="slip_ros", executable="recorder", name="recorder", output="screen",
             parameters=[params, {"output": output}],
             condition=IfCondition(LaunchConfiguration("record"))),
    ]


def generate_launch_description():
    default_params = os.path.join(get_package_share_directory("slip_ros"), "config", "slip.yaml")
    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value=default_params,
                              description="ROS 2 parameter file for sim, planner and recorder"),
        DeclareLaunchArgument("record", default_value="true", description="record an MCAP bag"),
        DeclareLaunchArgument("output", default_value="",
                              description="bag directory ('' = ./slip_YYYY_MM_DD-HH_MM_SS)"),
        *[DeclareLaunchArgument(name, default_value=DEFAULTS.get(name, ""),
                                description=f"{text}" + ("" if name in DEFAULTS else
                                                         " ('' = the parameter file's value)"))
          for name, (_, _, text) in PARAMETER_ARGUMENTS.items()],
        OpaqueFunction(function=_nodes),
    ])
