"""The SLIP simulator node ``sim``: the hopper, stride by stride, over ROS 2.

The node is the clock source: it publishes /clock and stamps everything with its own
sim time (s since start; do not set use_sim_time on it).  Frames follow REP-103: x
forward, z up, motion in the x-z plane of frame ``world`` (origin on the ground, x = 0
at the start apex).  Leg angle gamma: rad from the vertical, positive = foot ahead (+x).
The names below are those of the root namespace: in a namespace (-r __ns:=/robot1) every
topic and service of the table moves under it, /clock too (slip_ros.topics); another
publisher of its clock or apex topic is warned about (nodes.namespaces).

Message mapping (every header.stamp = sim time; Odometry covariances are unused, zero)

=======================  ===========================  =======================================
topic                    type                         content
=======================  ===========================  =======================================
/clock                   rosgraph_msgs/Clock          sim time, at every published instant
/slip/state              nav_msgs/Odometry            at state_rate Hz of sim time: frame_id
                                                      world, child_frame_id body;
                                                      pose.pose.position = (x, 0, z) m,
                                                      pose.pose.orientation = identity,
                                                      twist.twist.linear = (vx, 0, vz) m/s
/slip/apex               nav_msgs/Odometry            one per apex, same mapping as /slip/state
                                                      (vz = 0), orientation identity: the apex
                                                      as measured (with apex noise: noisy)
/slip/apex_true          nav_msgs/Odometry            with apex noise only: the true apex, just
                                                      before each /slip/apex (nodes.sim_world)
/slip/touchdown,         nav_msgs/Odometry            one per event, same mapping, and
/slip/liftoff                                         pose.pose.orientation = the leg frame:
                                                      rotation by gamma about -y, i.e.
                                                      q = (0, -sin(gamma/2), 0, cos(gamma/2));
                                                      its -z axis points from body to foot,
                                                      identity = leg vertical;
                                                      gamma = -2*atan2(q.y, q.w)
/slip/leg                sensor_msgs/JointState       with /slip/state: name = [leg_angle,
                                                      leg_length]; position = [gamma rad,
                                                      l m]; velocity = [dgamma/dt rad/s,
                                                      dl/dt m/s]; effort = [0, spring force N
                                                      (+ = compression)].  In flight the leg
                                                      holds its angle at rest length.
/slip/ground_force       geometry_msgs/WrenchStamped  with /slip/state, in stance only: frame
                                                      world, force = (horizontal, 0, normal) N
                                                      of the ground on the foot; torque zero
/slip/markers            visualization_msgs/          at marker_rate Hz of sim time, frame
                         MarkerArray                  world, ns slip: body sphere (id 0), leg
                                                      line (1), foot (2), ground (3), trail:
                                                      one segment per tick, ids 100-399 in
                                                      turn (see nodes.sim_stream)
/slip/terrain            nav_msgs/Path                latched (reliable, transient-local), at
                                                      start and after every reset once a
                                                      terrain is set: the ground profile,
                                                      poses (x, 0, z) m, a step as two poses
                                                      at its x (nodes.sim_world)
/diagnostics             diagnostic_msgs/             "sim: command": OK applied / WARN missing,
                         DiagnosticArray              late, NaN, infinite or out-of-range
                                                      command with the fallback applied;
                                                      "sim: stride": OK per-stride summary /
                                                      ERROR fault with the explaining values;
                                                      "sim: push": OK applied / WARN refused
=======================  ===========================  =======================================

Subscribes /slip/touchdown_angle (std_msgs/Float64, rad; thrust 0) and /slip/leg_command
(sensor_msgs/JointState: positions of leg_angle, rad, and leg_length, m = l0*(1 + thrust),
|thrust| <= max_thrust; see nodes.sim_commands).  A command belongs to the stride
whose apex was published last before it arrived.  Subscribes /sim/push
(geometry_msgs/Vector3Stamped: a velocity change; terrain, pushes and noise are described
in nodes.sim_world, all off by default).  Service /sim/reset (std_srvs/Trigger):
back to the start apex at x = 0, robot, start and world parameters re-read; sim time goes on
(the restart takes the next state tick), so /clock stays strictly increasing.

Timing.  real_time_factor = 0: as fast as possible, in lockstep: after each apex the sim
waits up to command_timeout wall seconds for the command.  real_time_factor > 0: sim time
is paced to wall time; during the descent the leg shows the angle in effect (the fallback
until a valid command arrives) and a command applies if it arrives (in sim time) before
the touchdown it would give; the stride is decided at touchdown.  The descent is paced
from the apex's publication, so a late apex does not shorten it (nodes.sim_commands).
Missing, late, NaN, infinite or out-of-range (outside (-90, 90) deg) commands are not
applied: the fallback is ("mirror": -liftoff angle of the previous stride; "hold": the
last applied angle; before the first stride both give the start touchdown_angle), and
/diagnostics says so.  Commands arriving after their stride was decided are reported
as late at the next apex.

Faults (outcome != OK: stumble, slip, fall, no liftoff, no apex, unloaded touchdown):
ERROR on /diagnostics with the values explaining them (friction_ratio vs cof, apex_height
vs leg_reach = l0*cos(gamma), over a terrain ground_height and, for a foot that meets
a step's face, step_x and step_height, fail_* position and velocity, ...); the stride's stream ends
at the failure.  on_fault = stop halts (ERROR repeated at 1 Hz wall, ``faulted`` set) until
/sim/reset; on_fault = reset restarts from the start apex (the stride count goes on); the
ERROR's message (and the log) ends with which of the two happens.
max_strides counts strides since start-up or the last /sim/reset, failed ones included.
"""
from __future__ import annotations

import functools
import importlib
import json
import math
import sys
import threading

import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..model.hopper import StrideTimeline
from ..model.robot import Robot
from ..topics import SERVICES, TOPICS, relative
from .common import ROBOT_PARAMS, StartGate
from .namespaces import PublisherWatch
from .sim_commands import CommandArbitration
from .sim_pacing import LockstepPacer
from .sim_params import ON_FAULT, SimParameters, check_command
from .sim_report import diagnostic_array, stride_status
from .sim_stream import StreamPublisher, schedule
from .sim_world import World

__all__ = ["SlipSim", "main", "ON_FAULT", "check_command", "robot_message"]

_PACED = ("/slip/state", "/slip/leg", "/clock", "/slip/ground_force", "/slip/markers")
RESET_QUIET = 0.1   # s of wall time between a reset and the next apex


@functools.lru_cache(maxsize=None)
def _type_class(type_string: str):
    package, kind, type_name = type_string.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), type_name)


def _msg_class(name: str, table: dict):
    """The message/service class of a topic or service named in slip_ros.topics."""
    return _type_class(table[name])


def robot_message(robot: Robot) -> str:
    """The /slip/robot JSON text: mass kg, stiffness N/m, leg_length m, gravity m/s^2, cof,
    max_thrust (fraction of l0)."""
    return json.dumps({name: float(getattr(robot, name)) for name in (*ROBOT_PARAMS, "max_thrust")})


class _Interrupted(Exception):
    """Stop or reset requested while the loop was publishing or waiting."""


# ----------------------------------------------------------------------------------------
class SlipSim(SimParameters, CommandArbitration, World, Node):
    """The simulator node.  Call start() to begin stepping (main() does), stop() to halt,
    close() to stop and destroy.  ``done`` is set when max_strides is reached; ``faulted``
    while halted after a fault (on_fault = stop); ``error`` holds an unexpected exception
    of the stepping thread (which then sets ``done`` too).

    The stepping runs in its own thread; the command subscription and the reset service
    only hand data to it, so the node works on any executor, in one process with the
    planner on a MultiThreadedExecutor too.
    """

    def __init__(self, **kwargs):
        super().__init__("sim", **kwargs)
        self.done = threading.Event()
        self.faulted = threading.Event()
        self.error: BaseException | None = None
        self._cv = threading.Condition()
        self._init_commands()
        self._stop_request = False
        self._reset_request: dict | None = None  # {"done": Event, "ok": bool, "message": str}
        self._thread: threading.Thread | None = None
        self._closed = False

        self._declare_parameters()

        reliable = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                              reliability=ReliabilityPolicy.RELIABLE)
        # relative names: a namespace moves the whole robot (slip_ros.topics)
        self._pubs = {name: self.create_publisher(_msg_class(name, TOPICS), relative(name),
                                                  reliable)
                      for name in ("/clock", "/slip/state", "/slip/apex", "/slip/touchdown",
                                   "/slip/liftoff", "/slip/leg", "/slip/ground_force",
                                   "/slip/markers", "/diagnostics", "/slip/apex_true")}
        self._robot_pub = self.create_publisher(
            _msg_class("/slip/robot", TOPICS), relative("/slip/robot"),
            QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self._pacer = LockstepPacer([self._pubs[name] for name in _PACED], report=self._pace_late)
        self._subscribe_commands()             # /slip/touchdown_angle, /slip/leg_command
        self._init_world(lambda name: _msg_class(name, TOPICS))   # /slip/terrain, /sim/push
        self._reset_srv = self.create_service(_msg_class("/sim/reset", SERVICES),
                                              relative("/sim/reset"), self._on_reset)

        wanted = self._p("wait_for_subscribers")
        self._gate = StartGate(self, {self._pubs["/slip/apex"]: wanted}) if wanted > 0 else None
        self._hopper = self._new_hopper(0.0)
        self._new_noise()
        self._stream: StreamPublisher | None = None
        self._new_run()
        self._publish_robot()
        self._publish_terrain()
        self.strides = 0                       # strides stepped since start/reset
        # a second sim in this namespace: warned about (nodes.namespaces)
        self._watch = PublisherWatch(self, [self._pubs["/clock"], self._pubs["/slip/apex"]],
                                     lambda level, message, values: self._diagnose(
                                         "sim: graph", level, message, values, 0.0))
        self.get_logger().info(
            f"sim ready: {self._hopper.robot.describe()}; start apex "
            f"{self._hopper.start_speed:g} m/s, {self._hopper.start_height:g} m, touchdown "
            f"{self._hopper.start_angle:.6f} rad ({math.degrees(self._hopper.start_angle):.4f} deg"
            f"{', 1st-order fixed point' if self._angle_auto else ''})")

    # -- callbacks (executor threads) -------------------------------------------------------
    def _on_reset(self, request, response):
        ok, message = self.reset(timeout=10.0)
        response.success, response.message = ok, message
        return response

    # -- public control -------------------------------------------------------------------
    def start(self) -> None:
        """Start (or resume) stepping in the node's own thread."""
        if self._thread is not None and self._thread.is_alive():
            return
        with self._cv:
            self._stop_request = False
        self._anchor = None                    # real-time pacing restarts from now
        self._thread = threading.Thread(target=self._run, name="slip_sim", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 10.0) -> None:
        """Stop stepping and join the thread (the state is kept; start() resumes)."""
        thread = self._thread
        if thread is None:
            return
        with self._cv:
            self._stop_request = True
            self._cv.notify_all()
        thread.join(timeout)
        if thread.is_alive():
            raise RuntimeError(f"the sim thread did not stop within {timeout} s")
        self._thread = None

    def close(self) -> None:
        """stop(), give subscribers up to 1 s to acknowledge what was published, destroy."""
        if self._closed:
            return
        self.stop()
        if rclpy.ok(context=self.context):
            LockstepPacer(self._pubs.values(), timeout=1.0).wait()
        self.destroy_node()

    def destroy_node(self) -> None:
        """Stops the stepping thread first."""
        self.stop()
        self._closed = True
        super().destroy_node()

    def reset(self, timeout: float = 10.0) -> tuple[bool, str]:
        """Back to the start apex (robot/start parameters re-read).  (success, message)."""
        thread = self._thread
        if thread is None or not thread.is_alive():
            return self._do_reset()
        request = {"done": threading.Event(), "ok": False, "message": ""}
        with self._cv:
            self._reset_request = request
            self._cv.notify_all()
        if not request["done"].wait(timeout):
            return False, f"the sim thread did not take the reset within {timeout} s"
        return request["ok"], request["message"]

    # -- the stepping thread --------------------------------------------------------------
    @property
    def _last_clock(self) -> float:
        """The last /clock published, s (-inf before the first)."""
        return self._stream.last_clock

    def _new_run(self) -> None:
        self._apex_published = False
        stream = StreamPublisher(self._pubs, self._hopper.robot.leg_length,  # new marker scale
                                 self._hopper.terrain)                     # and ground
        if self._stream is not None:
            stream.last_clock = self._stream.last_clock
        self._stream = stream
        self._anchor = None                    # (wall, sim) of the real-time pacing
        self._fault_diag: tuple | None = None
        self._pending = None                   # (timeline, source) stepped, not yet all published
        self._push_at: float | None = None     # the stream item a due push interrupted
        self._held = None                      # the fallback 'hold' holds the start angle again

    def _do_reset(self, keep_count: bool = False) -> tuple[bool, str]:
        t = self._hopper.time
        if math.isfinite(self._last_clock):
            # the restart takes the next state tick, so it comes strictly after all that was published
            rate = float(self._p("state_rate"))
            t = max(t, (math.floor(self._last_clock * rate + 1e-9) + 1) / rate)
        try:
            hopper = self._new_hopper(t)
        except ValueError as exc:
            message = f"reset refused: {exc}"
            self.get_logger().error(message)
            return False, message
        self._hopper = hopper
        if keep_count:
            self._renew_noise_deviations()     # an on_fault reset: the noise sequence goes on
        else:
            self._new_noise()
        self._new_run()
        self._publish_robot()
        self._publish_terrain()
        if not keep_count:
            self.strides = 0
            self.done.clear()
        self.faulted.clear()
        message = (f"reset to the start apex at t={t:.6f} s: {hopper.start_speed:g} m/s, "
                   f"{hopper.start_height:g} m, touchdown {hopper.start_angle:.6f} rad")
        self.get_logger().info(message)
        return True, message

    def _quiet_after_reset(self) -> None:
        """Commands are unstamped: one sent for the apex before the reset may still be on
        its way.  Wait RESET_QUIET wall seconds before the start apex is published, so
        that such a command is dropped (and reported) as stale instead of being applied
        to the first stride after the reset."""
        with self._cv:
            self._cv.wait_for(lambda: self._stop_request, RESET_QUIET)

    def _check_control(self) -> None:
        """Raise _Interrupted if a stop or reset is pending (call with or without the lock)."""
        if self._stop_request or self._reset_request is not None:
            raise _Interrupted

    def _run(self) -> None:
        try:
            while True:
                with self._cv:
                    if self._stop_request:
                        return
                    request, self._reset_request = self._reset_request, None
                if request is not None:
                    request["ok"], request["message"] = self._do_reset()
                    request["done"].set()
                    self._quiet_after_reset()
                    continue
                try:
                    self._iterate()
                except _Interrupted:
                    continue
        except BaseException as exc:       # noqa: BLE001 - reported, then the thread ends
            if not rclpy.ok(context=self.context):
                return                     # shutting down: publishing fails, nothing to report
            self.error = exc
            self.get_logger().fatal(f"sim thread failed: {exc!r}")
            try:
                self._diagnose("sim: stride", DiagnosticStatus.ERROR, f"sim thread failed: {exc!r}",
                               {}, self._hopper.time)
            finally:
                self.done.set()

    def _idle(self, timeout: float) -> None:
        with self._cv:
            self._check_control()
            self._cv.wait(timeout)
            self._check_control()

    def _open_start_gate(self) -> None:
        """Hold the start back until the expected subscribers matched (or the gate's timeout)."""
        gate = self._gate
        while True:
            with self._cv:
                self._check_control()
                outcome = gate.poll()
                if outcome is not None:
                    break
                self._cv.wait(0.01)
        self._gate = None
        apex = self._pubs["/slip/apex"]
        matched, wanted = gate.matched(apex), gate.wanted[apex]
        if outcome == "matched":
            self.get_logger().info(f"start: {matched} subscribers of {apex.topic_name} matched "
                                   f"after {gate.waited:.2f} s")
            return
        message = (f"start: {matched} of wait_for_subscribers={wanted} subscribers of "
                   f"{apex.topic_name} matched within {gate.timeout:g} s; starting anyway (what is "
                   "published before a subscriber matches does not reach it)")
        self.get_logger().warning(message)
        self._diagnose("sim: start", DiagnosticStatus.WARN, message,
                       {"wait_for_subscribers": wanted, "matched": matched,
                        "waited_s": gate.waited}, self._hopper.time)

    def _iterate(self) -> None:
        if self._gate is not None:
            self._open_start_gate()
        hop = self._hopper
        if self.faulted.is_set():
            self._drop_pushes("the sim is halted after a fault (/sim/reset restarts it)")
            self._idle(1.0)
            if self._fault_diag is not None:          # keep the fault visible while halted
                self._diagnose(*self._fault_diag)
            return
        if self.done.is_set():
            self._drop_pushes("the sim is done (max_strides reached)")
            self._idle(1.0)
            return
        if self._pending is not None:
            self._finish_stride(float(self._p("real_time_factor")))
            return
        max_strides = self._p("max_strides")
        finished = max_strides > 0 and self.strides >= max_strides
        if not self._apex_published:
            self._publish_apex(open_window=not finished)
        if finished:
            if float(self._p("real_time_factor")) == 0:
                self._pacer.wait()
            self.get_logger().info(f"max_strides={max_strides} reached at t={hop.time:.6f} s")
            self.done.set()
            return
        rtf = float(self._p("real_time_factor"))
        if rtf > 0:
            timeline, source = self._paced_descent(rtf)
        else:
            timeline, source = self._lockstep_command()
            self._anchor = None
        self._held = source["values"]["applied_angle"]
        self._pending = (hop.step(timeline.angle, timeline, timeline.thrust), source)
        self.strides += 1
        self._apex_published = False
        self._finish_stride(rtf)

    def _finish_stride(self, rtf: float) -> None:
        """Publish the rest of the stepped stride (resumed here after stop()/start()).

        In lock-step the previous stride's messages must be acknowledged first
        (nodes.sim_pacing): the wait overlaps the apex, the command and the stepping."""
        timeline, source = self._pending
        if rtf == 0:
            self._pacer.wait()
        while not self._play(timeline, self._last_clock, timeline.t_end, include_end=True, rtf=rtf):
            self._apply_pushes(self._push_at)             # a push due: the stride re-planned from it
            self._push_at = None
            timeline = self._hopper.current
            self._pending = (timeline, source)
        self._pending = None
        self._stride_report(timeline, source)

    def _pace_late(self, topics: list[str], waited: float) -> None:
        message = (f"lock-step: subscribers of {', '.join(topics)} did not acknowledge within "
                   f"{waited:.3g} s; going on (a subscriber that does not acknowledge may miss "
                   "messages)")
        self.get_logger().warn(message, throttle_duration_sec=5.0)
        self._diagnose("sim: pacing", DiagnosticStatus.WARN, message,
                       {"topics": " ".join(topics), "waited_s": waited,
                        "stride": self._hopper.index}, self._hopper.time)

    # -- publishing -------------------------------------------------------------------------
    def _diagnose(self, name: str, level: bytes, message: str, values: dict, t: float) -> None:
        """One status on /diagnostics, stamped t s of sim time (not before the last /clock)."""
        if math.isfinite(self._last_clock):
            t = max(t, self._last_clock)
        self._pubs["/diagnostics"].publish(diagnostic_array(name, level, message, values, t))

    def _stride_report(self, tl: StrideTimeline, source: dict) -> None:
        """OK summary of a stride, or ERROR for a fault (then on_fault)."""
        level, message, values, t = stride_status(tl, source)
        if level == DiagnosticStatus.OK:
            self._diagnose("sim: stride", level, message, values, t)
            return
        reset = self._p("on_fault") == "reset"
        message += (": on_fault=reset, restarting from the start apex" if reset else
                    f": the sim is halted (on_fault=stop); {self._reset_srv.service_name} "
                    "restarts it from the start apex")
        self.get_logger().error(message)
        self._fault_diag = ("sim: stride", level, message, values, t)
        self._diagnose(*self._fault_diag)
        if reset:
            ok, _ = self._do_reset(keep_count=True)
            if not ok:
                self.faulted.set()
        else:
            self.faulted.set()

    def _publish_robot(self) -> None:
        """The robot in force on /slip/robot (latched), at start and after every reset."""
        msg = _msg_class("/slip/robot", TOPICS)()
        msg.data = robot_message(self._hopper.robot)
        self._robot_pub.publish(msg)

    def _play(self, tl, t_from: float, t_to: float, include_end: bool,
              rtf: float, interrupt_on_command: bool = False) -> bool:
        """Publish a StrideTimeline's (or Descent's) stream over (t_from, t_to]; paced when rtf > 0.

        Returns False if interrupted by a command of the open window (paced descent only)
        or by a push due before the next item (``_push_at``: that item's time).
        """
        stream = schedule(tl, t_from, t_to, include_end, float(self._p("state_rate")),
                          float(self._p("marker_rate")))
        if rtf > 0:
            return self._stream.emit(stream, lambda t: self._wait_until(t, rtf, interrupt_on_command))
        return self._stream.emit(stream, self._unless_interrupted)

    def _unless_interrupted(self, t: float) -> bool:
        self._check_control()
        if self._push_due(t):
            self._push_at = t
            return False
        return True


# ----------------------------------------------------------------------------------------
def main(args=None, prog=None) -> int:
    """Run the sim node until max_strides (exit 0), SIGINT/SIGTERM (0) or an error (1/2)
    (nodes.sim_main)."""
    from .sim_main import main as run
    return run(args, prog)


if __name__ == "__main__":
    sys.exit(main())
