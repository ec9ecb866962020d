"""The planner node's outputs as ROS messages: the command per apex (/slip/touchdown_angle,
/slip/leg_command, or blind deadbeat's schedule on /slip/leg_trajectory), the behaviour,
the prediction of the next apex (frame world) and /diagnostics.  Heights are world z
(:mod:`.heights`)."""

from __future__ import annotations

from typing import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ...planning.behaviors import Command
from ..common import leg_quaternion
from .sequencer import ERROR, OK, WARN, Apex

__all__ = ["Outputs", "trajectory_message"]

_LEVELS = {OK: DiagnosticStatus.OK, WARN: DiagnosticStatus.WARN, ERROR: DiagnosticStatus.ERROR}


class Outputs:
    """The planner's messages, handed to the publish functions of its topics: ``angle``
    (Float64), ``leg`` (JointState), ``prediction`` (Odometry), ``behavior`` (String,
    latched), ``diagnostics`` (DiagnosticArray) and ``trajectory`` (JointTrajectory);
    ``leg_length``: l0 (m), the rest length a thrust is a fraction of."""

    def __init__(
        self,
        *,
        angle: Callable,
        leg: Callable,
        prediction: Callable,
        behavior: Callable,
        diagnostics: Callable,
        leg_length: float,
        trajectory: Callable | None = None,
    ):
        self._angle, self._leg, self._prediction = angle, leg, prediction
        self._trajectory = trajectory
        self._behavior, self._diagnostics = behavior, diagnostics
        self.leg_length = leg_length
        self.stamp = None  # sim time of the last apex
        self.published_behavior: str | None = None

    def at(self, stamp) -> None:
        """Stamp the leg commands and diagnostics from now on with this apex's sim time."""
        self.stamp = stamp

    def command(self, command: Command) -> None:
        """One command per apex: /slip/touchdown_angle, /slip/leg_command with a thrust,
        /slip/leg_trajectory with a schedule (points: leg_angle rad, leg_length m against
        the time since the apex; stamped with the apex's sim time)."""
        if command.schedule is not None:
            self._trajectory(trajectory_message(command.schedule, self.stamp))
            return
        if command.thrust == 0.0:
            self._angle(Float64(data=command.angle))
            return
        msg = JointState(
            name=["leg_angle", "leg_length"],
            position=[command.angle, self.leg_length * (1.0 + command.thrust)],
        )
        if self.stamp is not None:
            msg.header.stamp = self.stamp
        self._leg(msg)

    def behavior(self, label: str) -> None:
        """/slip/behavior when the behaviour changes."""
        if label != self.published_behavior:
            self._behavior(String(data=label))
            self.published_behavior = label

    def prediction(self, apex: Apex, angle: float, dx: float, speed: float, height: float) -> None:
        """/slip/prediction: the next apex (x + dx m, ``height`` m world z, ``speed`` m/s),
        stamped with the apex it was predicted at, its orientation the commanded leg."""
        p = Odometry()
        p.header.stamp = apex.stamp
        p.header.frame_id = apex.frame_id or "world"
        p.child_frame_id = "body"
        p.pose.pose.position.x = apex.x + dx
        p.pose.pose.position.z = height
        p.pose.pose.orientation = leg_quaternion(angle)
        p.twist.twist.linear.x = speed
        self._prediction(p)

    def diagnose(self, level: str, name: str, message: str, values: dict, behavior: str) -> None:
        """One status on /diagnostics, its first value the behaviour of the coming stride."""
        arr = DiagnosticArray()
        if self.stamp is not None:
            arr.header.stamp = self.stamp
        st = DiagnosticStatus(
            level=_LEVELS[level], name=name, hardware_id="slip_ros", message=message
        )
        st.values = [KeyValue(key="behavior", value=behavior)] + [
            KeyValue(key=k, value=v) for k, v in values.items()
        ]
        arr.status = [st]
        self._diagnostics(arr)


def trajectory_message(schedule, stamp=None) -> JointTrajectory:
    """The JointTrajectory of a model.flight.ScheduleSI (joints leg_angle, leg_length)."""
    msg = JointTrajectory(joint_names=["leg_angle", "leg_length"])
    if stamp is not None:
        msg.header.stamp = stamp
    for t, a, r in zip(schedule.time, schedule.angle, schedule.rest_length, strict=True):
        p = JointTrajectoryPoint(positions=[float(a), float(r)])
        ns = int(round(float(t) * 1e9))
        p.time_from_start.sec, p.time_from_start.nanosec = divmod(ns, 1_000_000_000)
        msg.points.append(p)
    return msg
