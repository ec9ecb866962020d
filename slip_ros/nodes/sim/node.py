"""The SLIP simulator node ``sim``: the hopper, stride by stride, over ROS 2.

The node is the clock source: it publishes /clock and stamps everything with its own
sim time (s since start; do not set use_sim_time on it).  Frames follow REP-103: x
forward, z up, motion in the x-z plane of frame ``world`` (origin on the ground, x = 0
at the start apex).  Leg angle gamma: rad from the vertical, positive = foot ahead (+x);
on /slip/touchdown and /slip/liftoff the leg frame q = (0, -sin(gamma/2), 0,
cos(gamma/2)), gamma = -2*atan2(q.y, q.w).  The topics, their types and content:
slip_ros.topics and docs/ros-interface.md.  In a namespace (-r __ns:=/robot1) every
topic and service moves under it, /clock too; another publisher of its clock or apex
topic is warned about (nodes.namespaces).

Subscribes /slip/touchdown_angle (std_msgs/Float64, rad; thrust 0) and /slip/leg_command
(sensor_msgs/JointState: positions of leg_angle, rad, and leg_length, m = l0*(1 + thrust),
|thrust| <= max_thrust) and /slip/leg_trajectory (trajectory_msgs/JointTrajectory: a leg
schedule against the time since the apex; nodes.sim.trajectory); see nodes.sim.commands.
A command belongs to the stride
whose apex was published last before it arrived.  Subscribes /sim/push
(geometry_msgs/Vector3Stamped: a velocity change; terrain, pushes and noise are
described in nodes.sim.world and nodes.sim.pushes, all off by default).  Service
/sim/reset (std_srvs/Trigger): back to the start apex at x = 0, robot, start and world
parameters re-read; sim time goes on (the restart takes the next state tick), so /clock
stays strictly increasing.

Timing.  real_time_factor = 0: as fast as possible, in lockstep: after each apex the sim
waits up to command_timeout wall seconds for the command.  real_time_factor > 0: sim time
is paced to wall time; during the descent the leg shows the angle in effect (the fallback
until a valid command arrives) and a command applies if it arrives (in sim time) before
the touchdown it would give; the stride is decided at touchdown.  The descent is paced
from the apex's publication, so a late apex does not shorten it (nodes.sim.realtime).
Missing, late, NaN, infinite or out-of-range (outside (-90, 90) deg) commands are not
applied: the fallback is ("mirror": -liftoff angle of the previous stride; "hold": the
last applied angle; before the first stride both give the start touchdown_angle), and
/diagnostics says so.  Commands arriving after their stride was decided are reported
as late at the next apex.

Faults (outcome != OK: stumble, slip, fall, no liftoff, no apex, unloaded touchdown):
ERROR on /diagnostics with the values explaining them (friction_ratio vs cof, apex_height
vs leg_reach = l0*cos(gamma), over a terrain ground_height and, for a foot that meets
a step's face, step_x and step_height, fail_* position and velocity, ...); the stride's
stream ends at the failure.  on_fault = stop halts (ERROR repeated at 1 Hz wall,
``faulted`` set) until /sim/reset; on_fault = reset restarts from the start apex (the
stride count goes on); the ERROR's message (and the log) ends with which of the two
happens.
max_strides counts strides since start-up or the last /sim/reset, failed ones included.

The node composes its parts (nodes.sim), each handed what it uses: NodeParameters,
Outputs, CommandArbiter, World, Pushes and the Stepper, whose thread steps the hopper.
"""

from __future__ import annotations

import math

import rclpy
from geometry_msgs.msg import Vector3Stamped
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory

from ...topics import SERVICES, relative
from ..common import StartGate
from ..namespaces import PublisherWatch
from .commands import CommandArbiter
from .control import Control
from .node_params import NodeParameters
from .outputs import Outputs, message_class
from .pacing import LockstepPacer
from .pushes import Pushes
from .stepping import Stepper
from .world import World

__all__ = ["SlipSim"]


class SlipSim(Node):
    """The simulator node.  Call start() to begin stepping (main() does), stop() to halt,
    close() to stop and destroy.  ``done`` is set when max_strides is reached; ``faulted``
    while halted after a fault (on_fault = stop); ``error`` holds an unexpected exception
    of the stepping thread (which then sets ``done`` too); ``strides`` counts the strides
    since start or the last reset.

    The stepping runs in its own thread; the subscriptions and the reset service only
    hand data to it, so the node works on any executor, in one process with the planner
    on a MultiThreadedExecutor too.
    """

    def __init__(self, **kwargs):
        super().__init__("sim", **kwargs)
        self._closed = False
        self.control = Control()
        self.parameters = NodeParameters(self)
        self.outputs = Outputs(self)
        self._pubs = self.outputs.pubs
        diagnose = self.outputs.diagnose
        self.arbiter = CommandArbiter(self.control, diagnose)
        commands = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self._command_sub = self.create_subscription(
            Float64, "slip/touchdown_angle", self.arbiter.on_command, commands
        )
        self._leg_command_sub = self.create_subscription(
            JointState, "slip/leg_command", self.arbiter.on_leg_command, commands
        )
        self._leg_trajectory_sub = self.create_subscription(
            JointTrajectory, "slip/leg_trajectory", self.arbiter.on_leg_trajectory, commands
        )
        self.world = World(self.outputs.publish_terrain)
        self.pushes = Pushes(self.control, diagnose)
        self._push_sub = self.create_subscription(
            Vector3Stamped,
            "sim/push",
            self.pushes.on_push,
            QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE),
        )
        self._reset_srv = self.create_service(
            message_class("/sim/reset", SERVICES), relative("/sim/reset"), self._on_reset
        )
        wanted = self.parameters.value("wait_for_subscribers")
        self._gate = StartGate(self, {self._pubs["/slip/apex"]: wanted}) if wanted > 0 else None
        self.stepper = Stepper(
            parameters=self.parameters,
            outputs=self.outputs,
            world=self.world,
            pushes=self.pushes,
            arbiter=self.arbiter,
            control=self.control,
            gate=self._gate,
            logger=self.get_logger(),
            reset_service=self._reset_srv.service_name,
            context_ok=lambda: rclpy.ok(context=self.context),
        )
        self.done, self.faulted = self.stepper.done, self.stepper.faulted
        # a second sim in this namespace: warned about (nodes.namespaces)
        self._watch = PublisherWatch(
            self,
            [self._pubs["/clock"], self._pubs["/slip/apex"]],
            lambda level, message, values: diagnose("sim: graph", level, message, values, 0.0),
        )
        hop = self.stepper.hopper
        self.get_logger().info(
            f"sim ready: {hop.robot.describe()}; start apex {hop.start_speed:g} m/s, "
            f"{hop.start_height:g} m, touchdown {hop.start_angle:.6f} rad "
            f"({math.degrees(hop.start_angle):.4f} deg"
            f"{', 1st-order fixed point' if self.parameters.angle_auto else ''})"
        )

    @property
    def error(self) -> BaseException | None:
        return self.stepper.error

    @property
    def strides(self) -> int:
        return self.stepper.strides

    def _on_reset(self, request, response):
        ok, message = self.reset(timeout=10.0)
        response.success, response.message = ok, message
        return response

    # -- public control -------------------------------------------------------------------
    def start(self) -> None:
        """Start (or resume) stepping in the node's own thread."""
        self.stepper.start()

    def stop(self, timeout: float = 10.0) -> None:
        """Stop stepping and join the thread (the state is kept; start() resumes)."""
        self.stepper.stop(timeout)

    def reset(self, timeout: float = 10.0) -> tuple[bool, str]:
        """Back to the start apex (robot/start parameters re-read).  (success, message)."""
        return self.stepper.reset(timeout)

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
