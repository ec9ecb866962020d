"""Sim, planner and recorder as separate processes, with config/slip.yaml.

    ros2 launch slip_ros slip.launch.py [params_file:=FILE] [record:=false] [output:=BAG]
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    default_params = os.path.join(get_package_share_directory("slip_ros"), "config", "slip.yaml")
    params = LaunchConfiguration("params_file")
    record = LaunchConfiguration("record")
    output = LaunchConfiguration("output")
    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value=default_params,
                              description="ROS 2 parameter file for sim, planner and recorder"),
        DeclareLaunchArgument("record", default_value="true", description="record an MCAP bag"),
        DeclareLaunchArgument("output", default_value="",
                              description="bag directory ('' = ./slip_YYYY_MM_DD-HH_MM_SS)"),
        Node(package="slip_ros", executable="sim", name="sim", output="screen",
             parameters=[params]),
        Node(package="slip_ros", executable="planner", name="planner", output="screen",
             parameters=[params]),
        Node(package="slip_ros", executable="recorder", name="recorder", output="screen",
             parameters=[params, {"output": output}], condition=IfCondition(record)),
    ])
