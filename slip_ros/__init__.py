"""slip_ros: SLIP hopper simulation and 2nd-order fixed-point control for ROS 2."""

__version__ = "0.1.0"
