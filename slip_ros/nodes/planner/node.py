"""The planner node ``planner``: one touchdown angle per apex, from the lookup table.

Subscribes /slip/apex and /slip/liftoff (the sim's events, nav_msgs/Odometry) and
publishes one /slip/touchdown_angle (std_msgs/Float64, rad) per apex, its prediction of
the next apex on /slip/prediction (nav_msgs/Odometry, stamped with the sim time of the
apex it was made at: position (x, 0, z) m, twist.linear.x m/s, pose orientation = the
commanded leg angle as on /slip/touchdown) and the behaviour on /slip/behavior
(std_msgs/String, reliable, transient-local) whenever it changes: published at the apex
where a stride of the new behaviour is commanded, just before that command, so in a bag
the last /slip/behavior before a stride's command names the behaviour of that stride.

Strides with a thrust (energy pumping and dumping: the behaviours speed, height,
hold_energy, and jump, reverse, shuttle with jump_height, reverse_speed, shuttle_speed
> 0) are commanded on /slip/leg_command instead (sensor_msgs/JointState: joints
leg_angle, rad, and leg_length, the rest length after the thrust, m = l0 (1 + u)); one
command per apex either way.  The thrust limit is the smaller of the parameter
``max_thrust`` and the sim's max_thrust on /slip/robot.  ``blind_policy`` deadbeat: the
run rule's strides without a known terrain are the time-based deadbeat policy's schedule
for the apex speed, on /slip/leg_trajectory (trajectory_msgs/JointTrajectory: leg_angle
rad and leg_length m against the time since the apex; its design is built once at start,
for max_thrust); the other behaviours plan their own strides from the table as with
blind_policy raibert (planning.behaviors).

Behaviours (slip_ros.planning.behaviors has the stride-by-stride rules) are switched by
the std_srvs/Trigger services /planner/<behavior> or by setting the parameter
``behavior``.  A request is planned at once for the next stride (the stride from the
apex the planner predicted last); the response says what that stride will do, or, with
success false, why it cannot (friction cone, ground clearance, outside the table, no
angle at this energy, no apex yet) -- the current behaviour then stays as it was.

* While a behaviour's opening strides are under way (jump, clear_obstacle: 2 strides;
  reverse, shuttle, target: 1; an energy behaviour: its planned strides), every request
  is refused (``busy``) with the strides still to come: ask again after them.  Nothing
  is queued.
* The parameter ``behavior`` always names the behaviour of the coming stride: it reads
  "jump" from the accepted request until the jump's mirror stride is commanded, then
  "run"; a shuttle stays "shuttle", passive "passive".
* ``behavior`` given at start (``-p behavior:=shuttle``) must be one of the behaviours
  (otherwise the planner exits with a one-line error) and is planned from the first apex
  it can be planned from; until then the planner runs, and says why on /diagnostics
  ("planner: command", WARN) and in the log.  Any accepted request replaces it.

The robot.  The sim publishes its robot on /slip/robot (std_msgs/String, JSON, latched)
at start and after every /sim/reset.  While that robot is not the lookup table's (to the
table's relative tolerance), the planner publishes no /slip/touchdown_angle, reports
"planner: robot" ERROR on /diagnostics at every apex naming both robots, and refuses
every request with that reason (``robot_mismatch``); a sequence under way is abandoned.
When the sim's robot matches again (another reset), it commands again from the next
apex.  Without any /slip/robot message (a replay of an older bag) it commands as usual.

Known terrain (``use_terrain``, the default: the sim's /slip/terrain).  Each stride is
decided as the robustness study decides it, by the same code (planning.on_terrain):
run is the study's ``table`` policy and hold_energy its ``table_thrust`` (reference: the
behaviour's first apex, its speed and its height above the ground of the stance before
it), the foot placed on a block's top clear of its edges (planning.foothold); every other
behaviour plans its own rule above the ground its foot lands on, placed the same way.
So the study's survival (docs/robustness.md, terrain known) is this planner's.

Heights.  Every height in an answer, a diagnostic or a topic is world z (m), named so;
over a terrain with the ground it is measured from beside it (nodes.planner.heights).  A
target_height is above the ground the stride lands on.

A new run.  The sim publishes its robot on /slip/robot after every /sim/reset: each such
message after the first (or, should the apex come first, an apex back at x = 0) starts a
new run: the planner drops what it had planned, takes up the behaviour given at start
(``-p behavior:=...``, run by default) from the run's first apex it can be planned from,
and says so in the log and on /diagnostics ("planner: reset", OK).  A request before the
run's first apex is refused ("no apex received from the sim yet since its reset").

The start.  With ``wait_for_subscribers`` N > 0 (integer, read-only; 0 = at once) the
planner subscribes to /slip/apex only once /slip/touchdown_angle has N matched
subscribers and /slip/prediction and /slip/behavior have N - 1 (the sim subscribes to
the command only, a recorder to every planner topic), and with blind deadbeat
/slip/leg_trajectory, its command, has N; subscribers of hidden nodes
(``ros2 topic echo``) do not count.  The sim's own start gate counts the subscribers of
/slip/apex, so it starts only after whoever records the planner has matched it.  After
30 s of wall time the planner warns (log and /diagnostics "planner: start") and
subscribes anyway.  It also waits until its stance kernel can plan (:mod:`.kernel`:
loaded in a thread from the start of the process, compiled there on the first start
after an install; meanwhile its interpreted code plans, the same numbers): with the gate,
while the subscribers match; without it (N = 0), before the node is built.  The log says
which, and how long the kernel took.

The planner plans one stride ahead: after each command it predicts the next apex from
the apex as it arrived (with the scalar stride map the sim integrates) and computes that
apex's command, so at the apex it only checks the apex against the prediction and
publishes.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import rclpy.parameter
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry, Path
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from ...model.robot import ROBOT_PARAMETERS, Robot
from ...planning.policies import Deadbeat
from ...planning.table import LookupTable
from ...resources import DEFAULT_TABLE, config_file
from ...topics import BEHAVIORS
from ..common import (
    StartGate,
    event_qos,
    leg_angle_from_quaternion,
    robot_parameter_error,
)
from ..namespaces import clock_remap_problem
from ..terrain_msg import terrain_from_message
from . import kernel
from .outputs import Outputs
from .params import BEHAVIOR_PARAMS, BLIND_POLICIES, declare_planner_parameters, parameter_error
from .plans import Plans
from .runs import Runs
from .sequencer import WARN, Apex, Sequencer
from .settings import Settings, robot_problem

__all__ = ["Planner"]


class Planner(Node):
    """Chooses each touchdown angle from the fixed-point lookup table.

    Its parts: the :class:`~.settings.Settings` (the parameters as a behaviour's state),
    the :class:`~.plans.Plans` (the table's commands over the known terrain), the
    :class:`~.runs.Runs` (when a reset begins a new run), the :class:`~.outputs.Outputs`
    (handed the publishers' publish functions) and the :class:`~.sequencer.Sequencer`
    that the callbacks hand every apex, request, robot and terrain.
    """

    def __init__(self, **kwargs):
        self._kernel = kernel.start()  # the compiled stance, loading beside the start
        super().__init__("planner", **kwargs)
        declare_planner_parameters(self)

        def value(name):
            return self.get_parameter(name).value

        if value("blind_policy") not in BLIND_POLICIES:
            raise ValueError(
                f"blind_policy {value('blind_policy')!r} is not one of {', '.join(BLIND_POLICIES)}"
            )
        start = value("behavior")
        if start not in BEHAVIORS:
            raise ValueError(
                f"behavior {start!r} is not a behaviour: one of {', '.join(BEHAVIORS)}"
            )

        robot = Robot(**{k: value(k) for k in ROBOT_PARAMETERS})
        path = value("table") or str(config_file(DEFAULT_TABLE))
        self.table = LookupTable.load(path)
        self.table.check_robot(robot)  # a table for another robot is refused here
        self.get_logger().info(f"table {path} for {robot.describe()}")
        self._settings = Settings(value, BEHAVIOR_PARAMS)
        self._setting_behavior = False
        deadbeat = None
        if value("blind_policy") == "deadbeat":  # built once: 1 to 5 s
            began = time.perf_counter()
            deadbeat = Deadbeat.for_robot(replace(robot, max_thrust=value("max_thrust")))
            self.get_logger().info(
                f"blind_policy deadbeat: the design of the nominal apex "
                f"({deadbeat.speed * robot.velocity_scale:.4f} m/s, "
                f"{deadbeat.height * robot.leg_length:.4f} m) built in "
                f"{time.perf_counter() - began:.2f} s"
            )

        latched = QoSProfile(
            depth=1,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
            history=HistoryPolicy.KEEP_LAST,
        )
        self._angle_pub = self.create_publisher(Float64, "slip/touchdown_angle", event_qos())
        self._leg_pub = self.create_publisher(JointState, "slip/leg_command", event_qos())
        self._trajectory_pub = self.create_publisher(
            JointTrajectory, "slip/leg_trajectory", event_qos()
        )
        self._prediction_pub = self.create_publisher(Odometry, "slip/prediction", event_qos())
        self._behavior_pub = self.create_publisher(String, "slip/behavior", latched)
        self._diag_pub = self.create_publisher(DiagnosticArray, "diagnostics", event_qos())
        self._outputs = Outputs(
            angle=self._angle_pub.publish,
            leg=self._leg_pub.publish,
            prediction=self._prediction_pub.publish,
            behavior=self._behavior_pub.publish,
            diagnostics=self._diag_pub.publish,
            leg_length=robot.leg_length,
            trajectory=self._trajectory_pub.publish,
        )
        self._sequencer = Sequencer(
            self._settings,
            Plans(self.table, robot, deadbeat),
            Runs(),
            self._outputs,
            self.get_logger(),
            follow=self._follow_behavior,
            start=start,
        )
        # created first: when the robot and an apex wait together, the robot is taken first
        self.create_subscription(String, "slip/robot", self._on_robot, latched)
        if value("use_terrain"):
            self.create_subscription(Path, "slip/terrain", self._on_terrain, latched)
        self.create_subscription(Odometry, "slip/liftoff", self._on_liftoff, event_qos())
        self._kernel.log_to(self._log_kernel)  # the start is not refused from here on
        wanted = value("wait_for_subscribers")
        self._gate = None
        self._gate_opened = None  # "matched" or "timeout" once the gate opened
        self._gate_opened_at = 0.0  # time.monotonic() then
        self._kernel_waited = False  # the gate opened before the kernel was ready
        if wanted > 0:
            counted = {
                self._angle_pub: wanted,
                self._prediction_pub: wanted - 1,
                self._behavior_pub: wanted - 1,
            }
            if value("blind_policy") == "deadbeat" and not value("use_terrain"):
                counted[self._trajectory_pub] = wanted  # its command: the sim's, a recorder's
            self._gate = StartGate(self, counted)
            # wall time: /clock may not run before the sim starts
            self._gate_timer = self.create_timer(
                0.05, self._poll_start_gate, clock=Clock(clock_type=ClockType.STEADY_TIME)
            )
        else:
            self._kernel.wait_usable()  # no gate: ready (the kernel can plan) when built
            self._subscribe_apex()
        for name in BEHAVIORS:
            self.create_service(
                Trigger, f"planner/{name}", lambda req, res, name=name: self._on_service(name, res)
            )
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._outputs.behavior(start)
        if clock_remap_problem(self):  # use_sim_time in a namespace, /clock not remapped
            self.get_logger().warning(clock_remap_problem(self))

    @property
    def max_thrust(self) -> float:
        """The thrust limit of the energy strides: the parameter, and the sim's if smaller."""
        return self._settings.max_thrust

    @property
    def latencies(self) -> list[float]:
        """s, apex received -> command published, one per command."""
        return self._sequencer.latencies

    @property
    def commands(self) -> int:
        """Commands published."""
        return self._sequencer.commands

    # --- the start ---------------------------------------------------------------------
    def _subscribe_apex(self) -> None:
        if self._kernel.interpret_meanwhile():
            self.get_logger().info(
                "start: the stance kernel's interpreted code plans until the compiled one "
                "is ready (the same numbers)"
            )
        self.create_subscription(Odometry, "slip/apex", self._on_apex, event_qos())

    def _log_kernel(self, level: str, text: str) -> None:
        if level == "warning":
            self.get_logger().warning(text)
        else:
            self.get_logger().info(text)

    def _poll_start_gate(self) -> None:
        """The gate's poll; /slip/apex is subscribed once it opened and the kernel is ready."""
        gate = self._gate
        if self._gate_opened is None:
            self._gate_opened = gate.poll()
            if self._gate_opened is None:
                return
            self._gate_opened_at = time.monotonic()
            self._report_gate(gate, self._kernel.usable.is_set())
        self._kernel.check()  # failed or overdue: refused
        if not self._kernel.usable.is_set():
            return
        self.destroy_timer(self._gate_timer)
        self._gate = None
        if self._kernel_waited:
            what = "ready" if self._kernel.ready.is_set() else "compiling"
            self.get_logger().info(
                f"start: the stance kernel {what} "
                f"{time.monotonic() - self._gate_opened_at:.2f} s later; subscribing to "
                f"{self.resolve_topic_name('slip/apex')}"
            )
        self._subscribe_apex()

    def _report_gate(self, gate, kernel_ready: bool) -> None:
        """The gate's opening in the log (a timeout also on /diagnostics)."""
        self._kernel_waited = not kernel_ready
        then = (
            f"subscribing to {self.resolve_topic_name('slip/apex')}"
            if kernel_ready
            else "waiting for the stance kernel"
        )
        if self._gate_opened == "matched":
            self.get_logger().info(
                f"start: subscribers matched after {gate.waited:.2f} s ({gate.describe()}); {then}"
            )
            return
        message = (
            f"start: wait_for_subscribers={gate.wanted[self._angle_pub]} not met within "
            f"{gate.timeout:g} s ({gate.describe()} matched); {then} anyway (what is "
            "published before a subscriber matches does not reach it)"
        )
        self.get_logger().warning(message)
        matched = {pub.topic_name: str(gate.matched(pub)) for pub in gate.wanted}
        self._sequencer.diagnose(
            WARN,
            "planner: start",
            message,
            {
                "wait_for_subscribers": str(gate.wanted[self._angle_pub]),
                **matched,
                "waited_s": f"{gate.waited:.3f}",
            },
        )

    # --- requests and the parameter behavior -------------------------------------------
    def request(self, behavior: str) -> tuple[bool, str]:
        """Switch behaviour for the next stride; (False, reason) leaves everything as it was."""
        return self._sequencer.request(behavior)

    def _on_service(self, behavior, response):
        response.success, response.message = self.request(behavior)
        # one call site per severity: rclpy refuses a severity change at the same call site
        if response.success:
            self.get_logger().info(response.message)
        else:
            self.get_logger().warning(response.message)
        return response

    def _follow_behavior(self, label: str) -> None:
        """The parameter ``behavior`` names the coming stride's behaviour (unless this is a
        set of the parameter, which gives it its value itself)."""
        if not self._setting_behavior and self.get_parameter("behavior").value != label:
            self._setting_behavior = True
            try:
                self.set_parameters([rclpy.parameter.Parameter("behavior", value=label)])
            finally:
                self._setting_behavior = False

    def _on_set_parameters(self, params) -> SetParametersResult:
        for p in params:
            if p.name in ROBOT_PARAMETERS:
                reason = robot_parameter_error(p.name, p.value) or (
                    None
                    if math.isclose(p.value, self.get_parameter(p.name).value)
                    else f"{p.name} is fixed at start: it must match the lookup table's robot"
                )
                if reason:
                    return SetParametersResult(successful=False, reason=reason)
            elif parameter_error(p.name, p.value):
                return SetParametersResult(
                    successful=False, reason=parameter_error(p.name, p.value)
                )
        for p in params:
            if p.name == "behavior" and not self._setting_behavior:
                self._setting_behavior = True  # this set itself gives the parameter its value
                try:
                    ok, message = self.request(p.value)
                finally:
                    self._setting_behavior = False
                if not ok:
                    return SetParametersResult(successful=False, reason=message)
        return SetParametersResult(successful=True)

    # --- the sim's topics --------------------------------------------------------------
    def _on_robot(self, msg: String) -> None:
        problem, limit = robot_problem(self.table.robot, msg.data)
        self._sequencer.on_robot(problem, limit, msg.data)

    def _on_terrain(self, msg: Path) -> None:
        try:
            terrain = terrain_from_message(msg)
        except ValueError as exc:
            self.get_logger().error(f"{exc}: planning as on flat ground")
            terrain = None
        kept = self._sequencer.on_terrain(terrain)
        if kept is not None:
            self.get_logger().info(
                f"terrain from /slip/terrain: {kept.edges.size} steps; "
                "each stride planned above the ground its foot lands on"
            )

    def _on_liftoff(self, msg: Odometry) -> None:
        self._sequencer.on_liftoff(leg_angle_from_quaternion(msg.pose.pose.orientation))

    def _on_apex(self, msg: Odometry) -> None:
        received = time.perf_counter()
        self._sequencer.on_apex(
            Apex(
                speed=msg.twist.twist.linear.x,
                height=msg.pose.pose.position.z,
                x=msg.pose.pose.position.x,
                stamp=msg.header.stamp,
                frame_id=msg.header.frame_id,
                received=received,
            )
        )
