"""The planner's requests, stride by stride, against a stand-in sim in this test that it
drives over DDS: the test publishes each apex (and the liftoff before it), waits for the
planner's /slip/touchdown_angle and steps the stride map with it, so every request lands
at a known point of a sequence.  The robot on /slip/robot is published by the test too.

Expected apexes come from energy conservation and the start apex, not from the planner.
"""

import json
import math
import queue
import threading

import pytest

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from std_msgs.msg import Float64, String  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from support.closing import closing_all  # noqa: E402
from support.domains import ros_context  # noqa: E402
from support.messages import LATCHED  # noqa: E402

from slip_ros.model.robot import Robot  # noqa: E402
from slip_ros.model.stride import stride  # noqa: E402
from slip_ros.nodes.common import SpinThread, leg_quaternion  # noqa: E402
from slip_ros.topics import BEHAVIORS  # noqa: E402

pytestmark = pytest.mark.ros

G = 9.81
V0, Z0 = 1.0, 0.35
ENERGY_HEIGHT = Z0 + V0**2 / (2 * G)
PAPER = Robot()


def robot_json(robot: Robot) -> str:
    return json.dumps(
        {k: getattr(robot, k) for k in ("mass", "stiffness", "leg_length", "gravity", "cof")}
    )


@pytest.fixture(scope="module")
def context(domain):
    """An rclpy context on the module's quiet domain (conftest.py)."""
    with ros_context(domain) as ctx:
        yield ctx


class StandIn:
    """The sim's side of the planner's interface, one stride at a time, and a client."""

    def __init__(self, context, **parameters):
        from slip_ros.nodes.planner import Planner

        self.planner = Planner(
            context=context,
            parameter_overrides=[Parameter(k, value=v) for k, v in parameters.items()],
        )
        self.node = rclpy.create_node("stand_in", context=context)
        self.commands = queue.Queue()
        self.diagnostics = []
        self.lock = threading.Lock()
        self.apex_pub = self.node.create_publisher(Odometry, "/slip/apex", 100)
        self.liftoff_pub = self.node.create_publisher(Odometry, "/slip/liftoff", 100)
        self.robot_pub = self.node.create_publisher(String, "/slip/robot", LATCHED)
        self.node.create_subscription(
            Float64, "/slip/touchdown_angle", lambda m: self.commands.put(m.data), 100
        )
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._diag, 100)
        self.clients = {b: self.node.create_client(Trigger, f"/planner/{b}") for b in BEHAVIORS}
        self.executors = []
        for node in (self.planner, self.node):
            ex = SingleThreadedExecutor(context=context)
            ex.add_node(node)
            self.executors.append(SpinThread(ex).start())
        self.speed, self.height, self.x, self.t = V0, Z0, 0.0, 0.0
        self.pending = None  # the command for the apex published last
        for _ in range(200):  # discovery within this process: the planner's subscriptions
            if (
                self.apex_pub.get_subscription_count()
                and self.liftoff_pub.get_subscription_count()
                and self.node.count_subscribers("/slip/robot")
            ):
                break
            threading.Event().wait(0.05)

    def _diag(self, msg):
        with self.lock:
            self.diagnostics += [(ord(s.level), s.name, s.message) for s in msg.status]

    def statuses(self, name, level):
        with self.lock:
            return [m for lv, n, m in self.diagnostics if n == name and lv == level]

    def apex(self, commanded=True):
        """Publish the current apex and wait for the planner's command (kept in
        ``pending``), or with commanded=False check that none comes."""
        msg = Odometry()
        sec = math.floor(self.t)
        msg.header.stamp.sec, msg.header.stamp.nanosec = int(sec), int((self.t - sec) * 1e9)
        msg.header.frame_id, msg.child_frame_id = "world", "body"
        msg.pose.pose.position.x, msg.pose.pose.position.z = self.x, self.height
        msg.twist.twist.linear.x = self.speed
        self.apex_pub.publish(msg)
        try:
            angle = self.commands.get(timeout=5.0 if commanded else 1.0)
        except queue.Empty:
            angle = None
        if commanded:
            assert angle is not None, f"no command for the apex ({self.speed}, {self.height})"
            self.pending = angle
        else:
            assert angle is None, f"a command ({angle}) for the apex ({self.speed}, {self.height})"

    def strides(self, n):
        """n strides, each with the command for its apex: the apexes reached."""
        vs, l0 = PAPER.velocity_scale, PAPER.leg_length
        out = []
        for _ in range(n):
            s = stride(self.speed / vs, self.height / l0, self.pending, PAPER.R)
            assert s.ok, s.outcome
            lo = Odometry()
            lo.pose.pose.orientation = leg_quaternion(s.liftoff_angle)
            self.liftoff_pub.publish(lo)
            self.speed, self.height = s.apex_speed * vs, s.apex_height * l0
            self.x += s.apex_x * l0
            self.t += 0.4
            self.apex()
            out.append((self.speed, self.height))
        return out

    def call(self, behavior, timeout=10.0):
        client = self.clients[behavior]
        assert client.wait_for_service(timeout_sec=10.0)
        future = client.call_async(Trigger.Request())
        done = threading.Event()
        future.add_done_callback(lambda f: done.set())
        assert done.wait(timeout), f"/planner/{behavior} did not answer"
        return future.result()

    def behavior(self):
        return self.planner.get_parameter("behavior").value

    def close(self):
        for spin in self.executors:
            spin.stop()
        self.planner.destroy_node()
        self.node.destroy_node()


@pytest.fixture
def stand_in(context):
    """make(**parameters) -> a StandIn on the context; each closed after the test."""
    with closing_all(lambda **parameters: StandIn(context, **parameters)) as make:
        yield make


def test_second_jump_during_the_first_is_refused_and_the_hopper_runs_on(stand_in):
    s = stand_in()
    s.apex()  # running at the start apex
    first, second = s.call("jump"), s.call("jump")  # planned from the next apex
    assert first.success, first.message
    assert not second.success and "busy" in second.message and "2 more strides" in second.message
    apexes = s.strides(8)
    top = apexes[1]
    assert (
        abs(top[0]) < 1e-3 and abs(top[1] - ENERGY_HEIGHT) < 1e-3
    )  # one jump, all energy in height
    rest = apexes[:1] + apexes[2:]
    assert all(abs(v - V0) < 1e-3 and abs(z - Z0) < 1e-3 for v, z in rest), (
        apexes
    )  # and back, running
    assert s.call("jump").success  # after the sequence: a jump again
    assert abs(s.strides(2)[1][0]) < 1e-3


@pytest.mark.parametrize(
    "behavior, strides",
    [("jump", 2), ("clear_obstacle", 2), ("reverse", 1), ("shuttle", 1), ("target", 1)],
)
def test_every_request_refused_while_a_sequence_is_under_way(stand_in, behavior, strides):
    s = stand_in(target_speed=1.25)
    s.apex()
    assert s.call(behavior).success
    for done in range(strides):
        assert s.behavior() == behavior
        for other in BEHAVIORS:
            reply = s.call(other)
            assert not reply.success, (other, reply.message)
            left = strides - done
            assert (
                f"refused (busy): the {behavior} sequence is under way: {left} more stride"
                in reply.message
            )
            assert "ask again" in reply.message
        s.strides(1)
    settled = "shuttle" if behavior == "shuttle" else "run"
    assert s.behavior() == settled  # the parameter names the behaviour in force
    s.strides(2)
    assert s.behavior() == settled
    assert s.call("passive").success and s.behavior() == "passive"
    s.strides(2)
    assert s.behavior() == "passive"


def test_behavior_at_start_planned_from_the_first_apex_it_can_be(stand_in):
    """passive needs the liftoff angle of the stride before: not at the first apex."""
    s = stand_in(behavior="passive")
    assert s.behavior() == "passive"
    s.apex()
    first = s.pending  # run meanwhile
    warned = [m for m in s.statuses("planner: command", 1) if "set at start" in m]
    assert warned and "passive" in warned[0] and "liftoff angle" in warned[0], s.diagnostics
    assert s.behavior() == "run"
    vs, l0 = PAPER.velocity_scale, PAPER.leg_length
    liftoff = stride(V0 / vs, Z0 / l0, first, PAPER.R).liftoff_angle
    s.strides(1)
    assert s.pending == pytest.approx(-liftoff, abs=1e-12)  # the mirror rule: passive in force
    assert s.behavior() == "passive"


def test_robot_mismatch_stops_commands_until_the_robot_matches(stand_in):
    s = stand_in()
    s.robot_pub.publish(String(data=robot_json(PAPER)))
    s.apex()
    s.strides(2)
    heavy = Robot(mass=8.0)
    s.robot_pub.publish(String(data=robot_json(heavy)))
    for _ in range(50):  # the robot reaches the planner
        if s.statuses("planner: robot", 2):
            break
        threading.Event().wait(0.05)
    errors = s.statuses("planner: robot", 2)
    assert errors and "m=8 kg" in errors[0] and "m=4 kg" in errors[0], s.diagnostics
    for _ in range(3):  # no command for the 8 kg robot's apexes
        s.apex(commanded=False)
    assert len(s.statuses("planner: robot", 2)) >= 4  # one ERROR per apex as well
    for behavior in BEHAVIORS:
        reply = s.call(behavior)
        assert not reply.success and "robot_mismatch" in reply.message and "m=8 kg" in reply.message
    result = s.planner.set_parameters([Parameter("behavior", value="jump")])[0]
    assert not result.successful and "robot_mismatch" in result.reason

    s.robot_pub.publish(String(data='{"mass": 4.0}'))  # unreadable: still no commands
    threading.Event().wait(0.3)
    s.apex(commanded=False)
    assert any("cannot be read" in m for m in s.statuses("planner: robot", 2))

    ok = len(s.statuses("planner: robot", 0))
    s.robot_pub.publish(String(data=robot_json(PAPER)))  # matches again: commands resume
    for _ in range(50):
        if len(s.statuses("planner: robot", 0)) > ok:
            break
        threading.Event().wait(0.05)
    s.apex()
    apexes = s.strides(3)
    assert all(abs(v - V0) < 1e-3 and abs(z - Z0) < 1e-3 for v, z in apexes), apexes
    assert s.call("jump").success


def test_robot_mismatch_abandons_a_sequence_under_way(stand_in):
    s = stand_in()
    s.apex()
    assert s.call("jump").success
    s.robot_pub.publish(String(data=robot_json(Robot(stiffness=15000.0))))
    for _ in range(50):
        if s.statuses("planner: robot", 2):
            break
        threading.Event().wait(0.05)
    assert "k=15000 N/m" in s.statuses("planner: robot", 2)[0]
    assert s.behavior() == "run"
    s.robot_pub.publish(String(data=robot_json(PAPER)))
    for _ in range(50):
        if s.statuses("planner: robot", 0):
            break
        threading.Event().wait(0.05)
    s.apex()
    apexes = s.strides(2)  # running: the jump was not kept for later
    assert all(abs(v - V0) < 1e-3 for v, _ in apexes), apexes
