"""What the nodes share: robot parameters, QoS, the leg-angle quaternion convention and
the stop-on-signal main loop of the nodes that close their work before rclpy shuts down."""
from __future__ import annotations

import math
import signal
import threading
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException

from geometry_msgs.msg import Quaternion
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, ParameterType
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ["ROBOT_PARAMS", "ROBOT_DEFAULTS", "declare_robot_parameters", "robot_parameter_error",
           "event_qos", "leg_quaternion", "leg_angle_from_quaternion", "stop_on_signals",
           "spin_until"]

ROBOT_PARAMS = ("mass", "stiffness", "leg_length", "gravity", "cof")
#: name -> (default, unit, lower bound inclusive?)  (the paper's robot)
ROBOT_DEFAULTS = {"mass": (4.0, "kg"), "stiffness": (12000.0, "N/m"), "leg_length": (0.275, "m"),
                  "gravity": (9.81, "m/s^2"), "cof": (0.7, "")}
_UPPER = {"mass": 1e4, "stiffness": 1e9, "leg_length": 100.0, "gravity": 1000.0, "cof": 1e6}


def declare_robot_parameters(node, note: str = "") -> None:
    """Declare mass, stiffness, leg_length, gravity, cof with descriptors and ranges."""
    for name in ROBOT_PARAMS:
        default, unit = ROBOT_DEFAULTS[name]
        node.declare_parameter(name, default, ParameterDescriptor(
            type=ParameterType.PARAMETER_DOUBLE,
            description=f"robot {name.replace('_', ' ')}{', ' + unit if unit else ''}{note}",
            additional_constraints=">= 0" if name == "cof" else "> 0",
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=_UPPER[name])]))


def robot_parameter_error(name: str, value) -> str | None:
    """Why a robot parameter value is refused, or None."""
    if name == "cof":
        return None if (math.isfinite(value) and value >= 0) else f"cof must be >= 0 and finite, got {value!r}"
    return None if (math.isfinite(value) and value > 0) else f"{name} must be positive and finite, got {value!r}"


def event_qos(depth: int = 1000) -> QoSProfile:
    """Reliable keep-last QoS for events and commands (one message per stride)."""
    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)


def leg_quaternion(angle: float) -> Quaternion:
    """The leg frame as on /slip/touchdown: rotation by the leg angle about -y."""
    return Quaternion(x=0.0, y=-math.sin(0.5 * angle), z=0.0, w=math.cos(0.5 * angle))


def leg_angle_from_quaternion(q) -> float:
    """Inverse of leg_quaternion: the leg angle (rad from the vertical, + = foot ahead)."""
    return -2.0 * math.atan2(q.y, q.w)


def stop_on_signals(stop: threading.Event) -> None:
    """SIGINT and SIGTERM set ``stop`` (with rclpy's own signal handlers off, so the main
    loop can close its work, e.g. a bag, before rclpy shuts down)."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stop.set())


def spin_until(node, done: Callable[[], bool], period: float = 0.1) -> None:
    """Spin ``node`` until ``done()`` or rclpy shuts down (period: s of wall time)."""
    try:
        while rclpy.ok(context=node.context) and not done():
            rclpy.spin_once(node, timeout_sec=period)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
