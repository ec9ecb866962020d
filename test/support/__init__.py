"""Helpers the tests share (test modules import these, never each other): the reference
strides, the robot and its fixed point, quiet ROS domains, nodes as processes and a probe,
the sim harness, recordings and bag checks, the ros2 CLI and colcon."""
