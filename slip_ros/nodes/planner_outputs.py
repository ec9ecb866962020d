"""The planner node's outputs: the command per apex (/slip/touchdown_angle or
/slip/leg_command), the behaviour, the prediction of the next apex and /diagnostics
(a mixin of ``planner.Planner``, which creates the publishers)."""
from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String

from ..planning.behaviors import Command
from .common import leg_quaternion

__all__ = ["PlannerOutputs"]


class PlannerOutputs:
    """Publishing helpers; the node provides _angle_pub, _leg_pub, _behavior_pub,
    _prediction_pub, _diag_pub, _l0, _next, _last_stamp, _state, _published_behavior."""

    def _publish_command(self, command: Command) -> None:
        """One command per apex: /slip/touchdown_angle, or /slip/leg_command with a thrust."""
        if command.thrust == 0.0:
            self._angle_pub.publish(Float64(data=command.angle))
            return
        msg = JointState(name=["leg_angle", "leg_length"],
                         position=[command.angle, self._l0 * (1.0 + command.thrust)])
        if self._last_stamp is not None:
            msg.header.stamp = self._last_stamp
        self._leg_pub.publish(msg)

    def _publish_behavior(self, label: str) -> None:
        if label != self._published_behavior:
            self._behavior_pub.publish(String(data=label))
            self._published_behavior = label

    def _publish_prediction(self, apex: Odometry, command: Command, dx: float) -> None:
        p = Odometry()
        p.header.stamp = apex.header.stamp
        p.header.frame_id = apex.header.frame_id or "world"
        p.child_frame_id = "body"
        p.pose.pose.position.x = apex.pose.pose.position.x + dx
        p.pose.pose.position.z = self._next[1]
        p.pose.pose.orientation = leg_quaternion(command.angle)
        p.twist.twist.linear.x = self._next[0]
        self._prediction_pub.publish(p)

    @staticmethod
    def _apex_values(apex: Odometry) -> dict:
        return {"apex_speed": f"{apex.twist.twist.linear.x:.9g}",
                "apex_height": f"{apex.pose.pose.position.z:.9g}"}

    def _report(self, apex: Odometry, message: str) -> None:
        """A stride without its planned command: WARN in the log and on /diagnostics."""
        self.get_logger().warning(message)
        self._diagnose(DiagnosticStatus.WARN, "planner: command", message, self._apex_values(apex))

    def _diagnose(self, level, name: str, message: str, values: dict) -> None:
        arr = DiagnosticArray()
        if self._last_stamp is not None:
            arr.header.stamp = self._last_stamp
        st = DiagnosticStatus(level=level, name=name, hardware_id="slip_ros", message=message)
        st.values = [KeyValue(key="behavior", value=self._state.label)] + \
            [KeyValue(key=k, value=v) for k, v in values.items()]
        arr.status = [st]
        self._diag_pub.publish(arr)
