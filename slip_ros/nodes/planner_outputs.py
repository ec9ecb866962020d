"""The planner node's outputs: the command per apex (/slip/touchdown_angle or
/slip/leg_command), the behaviour, the prediction of the next apex and /diagnostics
(a mixin of ``planner.Planner``, which creates the publishers).

Heights.  Every height the planner publishes or says is world z (m, the datum of the sim's
frame world: the flat ground's z = 0), and named so; over a known terrain the ground it is
measured from stands beside it ("0.3613 m world z (0.3413 m above the ground at +0.0200
m)"): a plan's heights are above the ground its stride lands on, an apex's above the ground
of the stance before it.  /slip/prediction is in frame world."""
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

    def _height_text(self, z: float, ground: float | None) -> str:
        """World z (m) named, over a terrain with the ground (m) it is above beside it."""
        if self._terrain is None:
            return f"{z:.4f} m world z"
        return f"{z:.4f} m world z ({z - ground:.4f} m above the ground at {ground:+.4f} m)"

    def _describe(self, plan, ground: float) -> str:
        """A plan's one line with its next apex height as world z (its heights are above
        ``ground``, m)."""
        return plan.describe(lambda h: self._height_text(h + ground, ground))

    def _datum_values(self, **grounds) -> dict:
        """The datum of a diagnostic's heights, and over a terrain the grounds (m) named."""
        if self._terrain is None:
            return {"height_datum": "world z (flat ground at z = 0)"}
        named = {k: f"{v:.9g}" for k, v in grounds.items() if v is not None}
        return {"height_datum": "world z", **named}

    def _apex_values(self, apex: Odometry) -> dict:
        return {"apex_speed": f"{apex.twist.twist.linear.x:.9g}",
                "apex_height": f"{apex.pose.pose.position.z:.9g}",
                **self._datum_values(apex_ground=self._stance_ground)}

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
