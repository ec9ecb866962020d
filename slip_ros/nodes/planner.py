"""The planner node ``planner``: one touchdown angle per apex, from the lookup table.

Subscribes /slip/apex and /slip/liftoff (the sim's events, nav_msgs/Odometry) and
publishes one /slip/touchdown_angle (std_msgs/Float64, rad) per apex, its prediction of
the next apex on /slip/prediction (nav_msgs/Odometry, stamped with the sim time of the
apex it was made at: position (x, 0, z) m, twist.linear.x m/s, pose orientation = the
commanded leg angle as on /slip/touchdown) and the behaviour on /slip/behavior
(std_msgs/String, reliable, transient-local) whenever it changes: published at the apex
where a stride of the new behaviour is commanded, just before that command, so in a bag
the last /slip/behavior before a stride's command names the behaviour of that stride.

Behaviours (slip_ros.planning.behaviors has the stride-by-stride rules) are switched by
the std_srvs/Trigger services /planner/<behavior> or by setting the parameter
``behavior``.  A request is planned at once for the next stride (the stride from the
apex the planner predicted last); the response says what that stride will do, or, with
success false, why it cannot (friction cone, ground clearance, outside the table, no
angle at this energy) -- the current behaviour then stays as it was.

The planner plans one stride ahead: after each command it predicts the next apex from
the apex as it arrived (with the scalar stride map the sim integrates) and computes that
apex's command, so at the apex it only checks the apex against the prediction and
publishes.
"""
from __future__ import annotations

import math
import sys
import threading
import time
from collections import OrderedDict

import rclpy
import rclpy.utilities
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64, String
from std_srvs.srv import Trigger

from ..model.robot import Robot
from ..model.stride import stride
from ..planning.behaviors import SEQUENCES, Command, SequencerState, describe_behavior, step
from ..planning.table import LookupTable, PlanError
from ..resources import DEFAULT_TABLE, config_file
from ..topics import BEHAVIORS
from .common import ROBOT_PARAMS, declare_robot_parameters, event_qos, leg_angle_from_quaternion, \
    leg_quaternion, robot_parameter_error

__all__ = ["Planner", "main"]

#: an apex this close to the prediction (m/s and m) gets the command planned ahead at once
SEND_TOLERANCE = 1e-6
#: commands are memoised on the apex quantised to this (m/s and m)
MEMO_QUANTUM = 1e-9


class Planner(Node):
    """Chooses each touchdown angle from the fixed-point lookup table."""

    def __init__(self, **kwargs):
        super().__init__("planner", **kwargs)
        declare_robot_parameters(self)
        self.declare_parameter("table", "", ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING, read_only=True,
            description=f"lookup table file ('' = the shipped {DEFAULT_TABLE})"))
        self.declare_parameter("behavior", "run", ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING, additional_constraints=" | ".join(BEHAVIORS),
            description="behaviour in force; setting it requests the behaviour like its service"))
        self.declare_parameter("obstacle_height", 0.1, ParameterDescriptor(
            type=ParameterType.PARAMETER_DOUBLE, description="obstacle height for clear_obstacle, m",
            floating_point_range=[FloatingPointRange(from_value=0.001, to_value=10.0)]))
        self.declare_parameter("target_speed", 0.0, ParameterDescriptor(
            type=ParameterType.PARAMETER_DOUBLE, description="next apex speed for target, m/s (signed)",
            floating_point_range=[FloatingPointRange(from_value=-100.0, to_value=100.0)]))

        robot = Robot(**{k: self.get_parameter(k).value for k in ROBOT_PARAMS})
        path = self.get_parameter("table").value or str(config_file(DEFAULT_TABLE))
        self.table = LookupTable.load(path)
        self.table.check_robot(robot)          # a table for another robot is refused here
        self._vs, self._l0 = robot.velocity_scale, robot.leg_length
        self.get_logger().info(f"table {path} for {robot.describe()}")

        self._lock = threading.RLock()
        self._state = SequencerState(obstacle_height=self.get_parameter("obstacle_height").value,
                                     target_speed=self.get_parameter("target_speed").value)
        self._published_behavior = None
        self._next = None           # (speed, height, liftoff angle) predicted for the next apex
        self._ahead = None          # (command, state after, apex) planned for self._next
        self._last_liftoff = None
        self._memo = OrderedDict()  # see _plan
        self._setting_behavior = False
        self.latencies = []         # s, apex received -> command published
        self.commands = 0

        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
        self._angle_pub = self.create_publisher(Float64, "/slip/touchdown_angle", event_qos())
        self._prediction_pub = self.create_publisher(Odometry, "/slip/prediction", event_qos())
        self._behavior_pub = self.create_publisher(String, "/slip/behavior", latched)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", event_qos())
        self.create_subscription(Odometry, "/slip/apex", self._on_apex, event_qos())
        self.create_subscription(Odometry, "/slip/liftoff", self._on_liftoff, event_qos())
        for name in BEHAVIORS:
            self.create_service(Trigger, f"/planner/{name}",
                                lambda req, res, name=name: self._on_service(name, res))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._publish_behavior(self._state.label)

    # --- requests ------------------------------------------------------------------------
    def request(self, behavior: str) -> tuple[bool, str]:
        """Switch behaviour for the next stride; (False, reason) leaves everything as it was."""
        if behavior not in SEQUENCES:
            return False, f"unknown behaviour {behavior!r}; one of {', '.join(BEHAVIORS)}"
        with self._lock:
            new = SequencerState(behavior, obstacle_height=self.get_parameter("obstacle_height").value,
                                 target_speed=self.get_parameter("target_speed").value)
            if self._next is None:
                return False, f"{behavior}: no apex received from the sim yet, nothing to plan from"
            speed, height, liftoff = self._next
            try:
                planned = self._plan(new, speed, height, liftoff)
            except PlanError as exc:
                return False, f"{behavior} refused ({exc.reason}): {exc}; still {self._state.label}"
            self._ahead = planned
            self._state = new
            plan = planned[0].plan
            return True, (f"{plan.describe()} [{describe_behavior(behavior)}] from the next apex "
                          f"({speed:+.4f} m/s, {height:.4f} m)")

    def _on_service(self, behavior, response):
        response.success, response.message = self.request(behavior)
        (self.get_logger().info if response.success else self.get_logger().warn)(response.message)
        if response.success:
            self._set_behavior_parameter(behavior)
        return response

    def _set_behavior_parameter(self, behavior):
        self._setting_behavior = True
        try:
            self.set_parameters([rclpy.parameter.Parameter("behavior", value=behavior)])
        finally:
            self._setting_behavior = False

    def _on_set_parameters(self, params) -> SetParametersResult:
        for p in params:
            if p.name in ROBOT_PARAMS:
                reason = robot_parameter_error(p.name, p.value) or (
                    None if math.isclose(p.value, self.get_parameter(p.name).value) else
                    f"{p.name} is fixed at start: it must match the lookup table's robot")
                if reason:
                    return SetParametersResult(successful=False, reason=reason)
            elif p.name in ("obstacle_height", "target_speed") and not math.isfinite(p.value):
                return SetParametersResult(successful=False, reason=f"{p.name} must be finite, got {p.value}")
        for p in params:
            if p.name == "behavior" and not self._setting_behavior:
                ok, message = self.request(p.value)
                if not ok:
                    return SetParametersResult(successful=False, reason=message)
        return SetParametersResult(successful=True)

    # --- the stride loop -----------------------------------------------------------------
    def _on_liftoff(self, msg: Odometry) -> None:
        with self._lock:
            self._last_liftoff = leg_angle_from_quaternion(msg.pose.pose.orientation)

    def _on_apex(self, msg: Odometry) -> None:
        received = time.perf_counter()
        speed = msg.twist.twist.linear.x
        height = msg.pose.pose.position.z
        with self._lock:
            ahead, self._ahead = self._ahead, None
            if ahead is not None and self._matches(speed, height):
                command, after, planned_for = ahead
            else:
                try:
                    command, after, planned_for = self._plan(self._state, speed, height, self._last_liftoff)
                except PlanError as exc:
                    self._report(msg, f"no command for this apex ({exc.reason}): {exc}")
                    self._next = None
                    return
            self._publish_behavior(command.behavior)
            self._angle_pub.publish(Float64(data=command.angle))
            self.latencies.append(time.perf_counter() - received)
            self.commands += 1
            self._state = after
            self._last_liftoff = None
            # Predict the next apex.  When this apex is where the command was planned for
            # (to MEMO_QUANTUM), the plan's own prediction holds; otherwise (a command
            # planned ahead for an apex up to SEND_TOLERANCE away, a reset, ...) predict it
            # from the apex as it is, with the scalar stride map the sim integrates.
            if abs(planned_for[0] - speed) <= MEMO_QUANTUM \
                    and abs(planned_for[1] - height) <= MEMO_QUANTUM:
                self._next = (command.plan.next_speed, command.plan.next_height, command.plan.liftoff_angle)
                dx = command.plan.next_x
            else:
                nxt = stride(speed / self._vs, height / self._l0, command.angle, self.table.robot.R)
                if not nxt.ok:
                    self._report(msg, f"the stride commanded at {math.degrees(command.angle):+.3f} deg "
                                 f"ends in {nxt.outcome.label}")
                    self._next = self._ahead = None
                    return
                self._next = (nxt.apex_speed * self._vs, nxt.apex_height * self._l0, nxt.liftoff_angle)
                dx = nxt.apex_x * self._l0
            self._publish_prediction(msg, command, dx)
            try:
                self._ahead = self._plan(after, *self._next)
            except PlanError:
                self._ahead = None                 # planned (and reported) at the apex itself

    def _plan(self, state: SequencerState, speed: float, height: float, liftoff):
        """behaviors.step -> (command, state after, the apex it was computed for), memoised
        on the apex quantised to MEMO_QUANTUM: in steady running (and shuttling) the same
        apexes recur, and so do their commands."""
        q = lambda x: None if x is None else round(x / MEMO_QUANTUM)  # noqa: E731
        key = (state, q(speed), q(height), q(liftoff) if state.rule() == "mirror" else None)
        if key in self._memo:
            self._memo.move_to_end(key)
            return self._memo[key]
        result = (*step(self.table, state, speed, height, liftoff), (speed, height))
        self._memo[key] = result
        if len(self._memo) > 256:
            self._memo.popitem(last=False)
        return result

    def _matches(self, speed, height) -> bool:
        return (self._next is not None and abs(speed - self._next[0]) <= SEND_TOLERANCE
                and abs(height - self._next[1]) <= SEND_TOLERANCE)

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

    def _report(self, apex: Odometry, message: str) -> None:
        self.get_logger().warn(message)
        arr = DiagnosticArray()
        arr.header.stamp = apex.header.stamp
        st = DiagnosticStatus(level=DiagnosticStatus.WARN, name="planner: command",
                              hardware_id="slip_ros", message=message)
        st.values = [KeyValue(key="behavior", value=self._state.label),
                     KeyValue(key="apex_speed", value=f"{apex.twist.twist.linear.x:.9g}"),
                     KeyValue(key="apex_height", value=f"{apex.pose.pose.position.z:.9g}")]
        arr.status = [st]
        self._diag_pub.publish(arr)


def main(args=None, prog=None) -> int:
    argv = list(sys.argv if args is None else ["planner"] + list(args))
    plain = rclpy.utilities.remove_ros_args(argv)[1:]
    if any(a in ("-h", "--help") for a in plain):
        print(f"usage: {prog or 'planner'} [--ros-args -p table:=FILE -p behavior:=run ...]\n\n"
              + (__doc__ or ""))
        return 0
    if plain:
        print(f"{prog or 'planner'}: unexpected arguments {plain}", file=sys.stderr)
        return 2
    rclpy.init(args=argv)
    node = None
    try:
        node = Planner()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # Ctrl-C / SIGTERM shuts the context down under a callback in progress: rclpy then
        # fails to take the message it was handed.  Not an error of this node.
        if rclpy.ok():
            raise
    except (ValueError, FileNotFoundError) as exc:
        print(f"{prog or 'planner'}: error: {exc}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
