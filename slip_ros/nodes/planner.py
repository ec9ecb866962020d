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
``max_thrust`` and the sim's max_thrust on /slip/robot.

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
So the study's survival (README, robustness study, terrain known) is this planner's.

Heights.  Every height in an answer, a diagnostic or a topic is world z (m), named so;
over a terrain with the ground it is measured from beside it (planner_outputs).  A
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
the command only, a recorder to every planner topic); subscribers of hidden nodes
(``ros2 topic echo``) do not count.  The sim's own start gate counts the subscribers of
/slip/apex, so it starts only after whoever records the planner has matched it.  After
30 s of wall time the planner warns (log and /diagnostics "planner: start") and
subscribes anyway.

The planner plans one stride ahead: after each command it predicts the next apex from
the apex as it arrived (with the scalar stride map the sim integrates) and computes that
apex's command, so at the apex it only checks the apex against the prediction and
publishes.
"""
from __future__ import annotations

import math
import os
from dataclasses import replace
import sys
import threading
import time
from collections import OrderedDict

import rclpy
import rclpy.utilities
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry, Path
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String
from std_srvs.srv import Trigger

from ..model.robot import Robot
from ..model.stance_jit import warm_up
from ..model.stride import stride
from ..planning.behaviors import SEQUENCES, SequencerState, busy_reason, describe_behavior, step
from ..planning.foothold import TerrainGround
from ..planning.on_terrain import step_on_terrain
from ..planning.table import LookupTable, PlanError
from ..resources import DEFAULT_TABLE, config_file
from ..topics import BEHAVIORS
from .common import ROBOT_PARAMS, StartGate, event_qos, ignore_interrupts, leg_angle_from_quaternion, \
    robot_parameter_error, split_ros_args, stop_on_signals
from .namespaces import clock_remap_problem
from .planner_outputs import PlannerOutputs
from .planner_runs import PlannerRuns
from .planner_params import BEHAVIOR_PARAMS, declare_planner_parameters, parameter_error, robot_problem
from .dds_profile import use_sim_profile
from .terrain_msg import terrain_from_message

__all__ = ["Planner", "main"]

#: an apex this close to the prediction (m/s and m) gets the command planned ahead at once
SEND_TOLERANCE = 1e-6
#: commands are memoised on the apex quantised to this (m/s and m)
MEMO_QUANTUM = 1e-9


class Planner(PlannerRuns, PlannerOutputs, Node):
    """Chooses each touchdown angle from the fixed-point lookup table."""

    def __init__(self, **kwargs):
        super().__init__("planner", **kwargs)
        declare_planner_parameters(self)
        self._sim_max_thrust = None  # the sim's actuator limit (/slip/robot), fraction of l0
        if self.get_parameter("blind_policy").value not in ("table", "raibert"):
            raise ValueError(f"blind_policy {self.get_parameter('blind_policy').value!r} is not one of table, raibert")
        start = self.get_parameter("behavior").value
        if start not in BEHAVIORS:
            raise ValueError(f"behavior {start!r} is not a behaviour: one of {', '.join(BEHAVIORS)}")

        robot = Robot(**{k: self.get_parameter(k).value for k in ROBOT_PARAMS})
        path = self.get_parameter("table").value or str(config_file(DEFAULT_TABLE))
        self.table = LookupTable.load(path)
        self.table.check_robot(robot)          # a table for another robot is refused here
        warm_up()                              # the compiled stance: loaded now, not at the first request
        self._vs, self._l0 = robot.velocity_scale, robot.leg_length
        self.get_logger().info(f"table {path} for {robot.describe()}")

        self._lock = threading.RLock()
        self._state = self._new_state("run")
        self._start_behavior = start   # given at start: every new run (a reset) begins with it
        self._start_request = None if start == "run" else start   # planned at the first apex it can be
        self._start_refusal = None  # the last reason the start request could not be planned
        self._robot_problem = None  # why nothing is commanded: the sim's robot is not the table's
        self._published_behavior = None
        self._next = None           # the next apex: (speed, height, liftoff angle, x, stance ground)
        self._terrain = None        # model.terrain.Terrain (m) from /slip/terrain; None: flat at 0
        self._ground = None         # the terrain as planning.foothold.TerrainGround (l0)
        self._stance_ground = 0.0   # m: the ground of the stance before the coming apex (None: ?)
        self._robots = 0            # /slip/robot messages received (after the first: a new run)
        self._last_x = None         # x of the last apex (m): an apex back at x = 0 is a new run
        self._fresh_run = True      # no apex yet in this run
        self._stream_restart = False  # this run was noticed on the apex stream before /slip/robot
        self._ahead = None          # (command, state after, apex) planned for self._next
        self._last_liftoff = None
        self._last_stamp = None     # sim time of the last apex
        self._memo = OrderedDict()  # see _plan
        self._setting_behavior = False
        self.latencies = []         # s, apex received -> command published
        self.commands = 0

        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
        self._angle_pub = self.create_publisher(Float64, "slip/touchdown_angle", event_qos())
        self._leg_pub = self.create_publisher(JointState, "slip/leg_command", event_qos())
        self._prediction_pub = self.create_publisher(Odometry, "slip/prediction", event_qos())
        self._behavior_pub = self.create_publisher(String, "slip/behavior", latched)
        self._diag_pub = self.create_publisher(DiagnosticArray, "diagnostics", event_qos())
        # created first: when the robot and an apex wait together, the robot is taken first
        self.create_subscription(String, "slip/robot", self._on_robot, latched)
        if self.get_parameter("use_terrain").value:
            self.create_subscription(Path, "slip/terrain", self._on_terrain, latched)
        self.create_subscription(Odometry, "slip/liftoff", self._on_liftoff, event_qos())
        wanted = self.get_parameter("wait_for_subscribers").value
        self._gate = None
        if wanted > 0:
            self._gate = StartGate(self, {self._angle_pub: wanted, self._prediction_pub: wanted - 1,
                                          self._behavior_pub: wanted - 1})
            # wall time: /clock may not run before the sim starts
            self._gate_timer = self.create_timer(0.05, self._poll_start_gate,
                                                 clock=Clock(clock_type=ClockType.STEADY_TIME))
        else:
            self._subscribe_apex()
        for name in BEHAVIORS:
            self.create_service(Trigger, f"planner/{name}",
                                lambda req, res, name=name: self._on_service(name, res))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._publish_behavior(start)
        if clock_remap_problem(self):          # use_sim_time in a namespace, /clock not remapped
            self.get_logger().warning(clock_remap_problem(self))

    # --- the start ---------------------------------------------------------------------
    def _subscribe_apex(self) -> None:
        self.create_subscription(Odometry, "slip/apex", self._on_apex, event_qos())

    def _poll_start_gate(self) -> None:
        gate = self._gate
        outcome = gate.poll()
        if outcome is None:
            return
        self.destroy_timer(self._gate_timer)
        self._gate = None
        if outcome == "matched":
            self.get_logger().info(f"start: subscribers matched after {gate.waited:.2f} s "
                                   f"({gate.describe()}); subscribing to "
                                   f"{self.resolve_topic_name('slip/apex')}")
        else:
            message = (f"start: wait_for_subscribers={gate.wanted[self._angle_pub]} not met within "
                       f"{gate.timeout:g} s ({gate.describe()} matched); subscribing to "
                       f"{self.resolve_topic_name('slip/apex')} "
                       "anyway (what is published before a subscriber matches does not reach it)")
            self.get_logger().warning(message)
            self._diagnose(DiagnosticStatus.WARN, "planner: start", message,
                           {"wait_for_subscribers": str(gate.wanted[self._angle_pub]),
                            **{pub.topic_name: str(gate.matched(pub)) for pub in gate.wanted},
                            "waited_s": f"{gate.waited:.3f}"})
        self._subscribe_apex()

    def _new_state(self, behavior: str) -> SequencerState:
        values = {name: self.get_parameter(name).value for name in BEHAVIOR_PARAMS if name != "max_thrust"}
        raibert = self.get_parameter("blind_policy").value == "raibert"
        return SequencerState(behavior, **values, u_max=self.max_thrust,
                              max_strides=self.get_parameter("max_transition_strides").value,
                              raibert_gain=math.radians(self.get_parameter("raibert_gain").value) if raibert else 0.0)

    @property
    def max_thrust(self) -> float:
        """The thrust limit of the energy strides: the parameter, and the sim's if smaller."""
        own = self.get_parameter("max_thrust").value
        return own if self._sim_max_thrust is None else min(own, self._sim_max_thrust)

    def _set_state(self, state: SequencerState) -> None:
        """The state of the coming stride; the parameter ``behavior`` follows it."""
        self._state = state
        if not self._setting_behavior and self.get_parameter("behavior").value != state.label:
            self._set_behavior_parameter(state.label)

    # --- requests ------------------------------------------------------------------------
    def request(self, behavior: str) -> tuple[bool, str]:
        """Switch behaviour for the next stride; (False, reason) leaves everything as it was."""
        if behavior not in SEQUENCES:
            return False, f"unknown behaviour {behavior!r}; one of {', '.join(BEHAVIORS)}"
        with self._lock:
            if self._robot_problem is not None:
                return False, f"{behavior} refused (robot_mismatch): {self._robot_problem}"
            if self._next is None:
                since = " since its reset" if self._robots > 1 and self._fresh_run else ""
                return False, (f"{behavior}: no apex received from the sim yet{since}, nothing to "
                               "plan from")
            busy = busy_reason(self._state)
            if busy is not None:
                return False, f"{behavior} refused (busy): {busy}; still {self._state.label}"
            new = self._new_state(behavior)
            speed, height, liftoff, x, stance = self._next
            try:
                planned = self._plan(new, speed, height, liftoff, x, stance)
            except PlanError as exc:
                return False, f"{behavior} refused ({exc.reason}): {exc}; still {self._state.label}"
            self._ahead = planned
            self._start_request = None
            self._set_state(new)
            command, after, ground = planned[0], planned[1], planned[3]
            form = describe_behavior(behavior)
            final, n = command.plan, 1
            if new.energy_form:              # the whole plan: this stride and the ones after it
                rest = after.plan if after.behavior == new.behavior else ()
                n, final = 1 + len(rest), (rest[-1] if rest else command.plan)
                form = (f"{n} energy stride{'s' if n > 1 else ''}, then {after.steady_label}"
                        if behavior != "hold_energy" else "hold_energy every stride")
            message = (f"{self._describe(command.plan, ground)} [{form}] from the next apex "
                       f"({speed:+.4f} m/s, {self._height_text(height, stance)})")
            # recorded with the run: what was asked, and the apex the plan ends on (world z)
            self._diagnose(DiagnosticStatus.OK, "planner: request", message, {
                "request": behavior, "strides": str(n), "from_speed": f"{speed:.9g}", "from_height": f"{height:.9g}",
                "target_speed": f"{final.next_speed:.9g}",
                "target_height": f"{final.next_height + ground:.9g}", "max_thrust": f"{new.u_max:.9g}",
                **self._datum_values(from_ground=stance, target_ground=ground)})
            return True, message

    def _on_service(self, behavior, response):
        response.success, response.message = self.request(behavior)
        # one call site per severity: rclpy refuses a severity change at the same call site
        if response.success:
            self.get_logger().info(response.message)
        else:
            self.get_logger().warning(response.message)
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
            elif parameter_error(p.name, p.value):
                return SetParametersResult(successful=False, reason=parameter_error(p.name, p.value))
        for p in params:
            if p.name == "behavior" and not self._setting_behavior:
                self._setting_behavior = True      # this set itself gives the parameter its value
                try:
                    ok, message = self.request(p.value)
                finally:
                    self._setting_behavior = False
                if not ok:
                    return SetParametersResult(successful=False, reason=message)
        return SetParametersResult(successful=True)

    # --- the sim's robot -------------------------------------------------------------------
    def _on_robot(self, msg: String) -> None:
        problem, limit = robot_problem(self.table.robot, msg.data)
        with self._lock:
            self._robots += 1
            if self._robots > 1:                   # the sim publishes its robot after every reset
                if self._stream_restart:           # already begun at this run's first apex
                    self._stream_restart = False
                else:
                    self._new_run("the sim was reset: a new /slip/robot")
            if limit is not None or problem is None:
                self._sim_max_thrust = limit       # the sim's actuator limit (None: not given)
            before, self._robot_problem = self._robot_problem, problem
            if problem is None:
                if before is not None:
                    self.get_logger().info("the sim's robot matches the lookup table again: "
                                           "commanding from the next apex")
                self._diagnose(DiagnosticStatus.OK, "planner: robot",
                               f"the sim's robot is the lookup table's: {self.table.robot.describe()}",
                               {"sim_robot": msg.data})
                return
            self._next = self._ahead = None
            if self._state.in_sequence:            # planned for apexes that will not come
                self._set_state(self._new_state("run"))
            if problem != before:
                self.get_logger().error(problem)
            self._diagnose(DiagnosticStatus.ERROR, "planner: robot", problem, {"sim_robot": msg.data})

    def _on_terrain(self, msg: Path) -> None:
        try:
            terrain = terrain_from_message(msg)
        except ValueError as exc:
            self.get_logger().error(f"{exc}: planning as on flat ground")
            terrain = None
        with self._lock:
            self._terrain = None if terrain is None or terrain.is_flat and terrain.base == 0.0 else terrain
            self._ground = (None if self._terrain is None
                            else TerrainGround(self._terrain.scaled(1.0 / self._l0)))
            self._ahead = None                     # planned for the ground as it was
            self._memo.clear()
        if self._terrain is not None:
            self.get_logger().info(f"terrain from /slip/terrain: {self._terrain.edges.size} steps; "
                                   "each stride planned above the ground its foot lands on")

    # --- the stride loop -----------------------------------------------------------------
    def _on_liftoff(self, msg: Odometry) -> None:
        with self._lock:
            self._last_liftoff = leg_angle_from_quaternion(msg.pose.pose.orientation)

    def _on_apex(self, msg: Odometry) -> None:
        received = time.perf_counter()
        speed = msg.twist.twist.linear.x
        height = msg.pose.pose.position.z
        x = msg.pose.pose.position.x
        with self._lock:
            self._notice_restart(x)
            self._last_stamp = msg.header.stamp
            ahead, self._ahead = self._ahead, None
            if self._robot_problem is not None:
                self._next = None
                self._diagnose(DiagnosticStatus.ERROR, "planner: robot", self._robot_problem,
                               self._apex_values(msg))
                return
            stance = self._stance(x)
            planned = None
            if self._start_request is not None:
                planned = self._plan_start(msg, speed, height, x, stance)
            if planned is None and ahead is not None and self._matches(speed, height):
                planned = ahead
            if planned is None:
                try:
                    planned = self._plan(self._state, speed, height, self._last_liftoff, x, stance)
                except PlanError as exc:
                    message = f"no command for this apex ({exc.reason}): {exc}"
                    if self._state.in_sequence:    # nothing left to plan it from: back to run
                        message += f"; the {self._state.label} sequence is abandoned, back to run"
                        self._set_state(self._new_state("run"))
                    self._report(msg, message)
                    self._next = None
                    self._stance_ground = None     # the sim's fallback lands where it lands
                    return
            command, after, planned_for, ground = planned
            self._publish_behavior(command.behavior)
            self._publish_command(command)
            self.latencies.append(time.perf_counter() - received)
            self.commands += 1
            self._set_state(after)
            self._last_liftoff = None
            self._stance_ground = ground
            # Predict the next apex.  When this apex is where the command was planned for
            # (to MEMO_QUANTUM), the plan's own prediction holds; otherwise (a command
            # planned ahead for an apex up to SEND_TOLERANCE away, a reset, ...) predict it
            # from the apex as it is, with the scalar stride map the sim integrates.
            # Heights of a plan are above the ground its foot lands on (0 without terrain).
            if abs(planned_for[0] - speed) <= MEMO_QUANTUM \
                    and abs(planned_for[1] - height) <= MEMO_QUANTUM \
                    and (self._terrain is None or abs(planned_for[2] - x) <= MEMO_QUANTUM):
                dx = command.plan.next_x
                self._next = (command.plan.next_speed, command.plan.next_height + ground,
                              command.plan.liftoff_angle, x + dx, ground)
            else:
                nxt = stride(speed / self._vs, height / self._l0, command.angle, self.table.robot.R,
                             thrust=command.thrust, ground=ground / self._l0)
                if not nxt.ok:
                    self._report(msg, f"the stride commanded at {math.degrees(command.angle):+.3f} deg "
                                 f"ends in {nxt.outcome.label}")
                    self._next = self._ahead = None
                    return
                dx = nxt.apex_x * self._l0
                self._next = (nxt.apex_speed * self._vs, nxt.apex_height * self._l0,
                              nxt.liftoff_angle, x + dx, ground)
            self._publish_prediction(msg, command, dx)
            try:
                self._ahead = self._plan(after, *self._next)
            except PlanError:
                self._ahead = None                 # planned (and reported) at the apex itself

    def _plan_start(self, apex: Odometry, speed: float, height: float, x: float, stance: float):
        """The start-up behaviour planned from this apex, or None (reported) if it cannot be."""
        behavior = self._start_request
        try:
            planned = self._plan(self._new_state(behavior), speed, height, self._last_liftoff, x,
                                 stance)
        except PlanError as exc:
            if exc.reason != self._start_refusal:
                self._start_refusal = exc.reason
                self._report(apex, f"behavior {behavior} (set at start) cannot be planned from this apex "
                             f"({exc.reason}): {exc}; running {self._state.label}, trying again at each apex")
            return None
        self._start_request = None
        self.get_logger().info(f"behavior {behavior} (set at start) from the apex ({speed:+.4f} m/s, "
                               f"{self._height_text(height, stance)}): "
                               f"{self._describe(planned[0].plan, planned[3])}")
        return planned

    def _plan(self, state: SequencerState, speed: float, height: float, liftoff, x: float = 0.0,
              stance: float = 0.0):
        """behaviors.step (over the known terrain: on_terrain.step_on_terrain, the stance
        ground m the datum of a behaviour's reference apex) -> (command, state after, the
        apex (speed, height, x) it was computed for, the ground height m its foot lands
        on), memoised on the apex quantised to MEMO_QUANTUM: in steady running (and
        shuttling) the same apexes recur, and so do their commands."""
        q = lambda v: None if v is None else round(v / MEMO_QUANTUM)  # noqa: E731
        terrain = self._terrain
        key = (state, q(speed), q(height), q(liftoff) if state.rule() == "mirror" else None,
               None if terrain is None else (id(terrain), q(x), q(stance)))
        if key in self._memo:
            self._memo.move_to_end(key)
            return self._memo[key]
        if terrain is None:
            result = (*step(self.table, state, speed, height, liftoff), (speed, height, x), 0.0)
        else:
            known = replace(state, raibert_gain=0.0)      # the terrain known: the table's angles
            command, after, ground = step_on_terrain(self.table, known, speed, height, x, liftoff,
                                                     self._ground, stance)
            result = (command, after, (speed, height, x), ground)
        self._memo[key] = result
        if len(self._memo) > 256:
            self._memo.popitem(last=False)
        return result

    def _matches(self, speed, height) -> bool:
        return (self._next is not None and abs(speed - self._next[0]) <= SEND_TOLERANCE
                and abs(height - self._next[1]) <= SEND_TOLERANCE)


def main(args=None, prog=None) -> int:
    """Run the planner until SIGINT/SIGTERM (exit 0) or a bad start (2)."""
    prog = prog or "planner"
    argv = list(sys.argv) if args is None else [prog, *args]
    # Ctrl-C and SIGTERM only end the spin loop: a second Ctrl-C during the shutdown (ros2
    # launch sends SIGINT, and the terminal's own reaches the process group too) finds
    # nothing to interrupt.
    stop = threading.Event()
    stop_on_signals(stop)
    plain, error = split_ros_args(argv, prog)
    if error:
        print(error, file=sys.stderr)
        return 2
    if any(a in ("-h", "--help") for a in plain):
        print(f"usage: {prog} [--ros-args -p table:=FILE -p behavior:=run ...]\n\n" + (__doc__ or ""))
        return 0
    if plain:
        print(f"{prog}: error: unrecognized arguments {plain} (parameters go after --ros-args)",
              file=sys.stderr)
        return 2
    # the sim's Fast DDS profile: no shared memory, whose locks other processes could hold
    # the command up with (nodes.sim_pacing)
    profile, warning = use_sim_profile(os.environ)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        node = Planner()
        (node.get_logger().warning if warning else node.get_logger().info)(profile)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while rclpy.ok() and not stop.is_set():
            executor.spin_once(timeout_sec=0.1)
    except ExternalShutdownException:
        pass
    except (ValueError, FileNotFoundError, ParameterException) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    finally:
        ignore_interrupts()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
