"""Planner + sim over real DDS: behaviours measured on /slip/apex after real service calls.

In one process (the bringup's nodes, each on its executor thread) and as separate
processes (the installed `slip-ros` command).  Expected values are derived in the test
from energy conservation and the start apex, not from the planner's own predictions.
"""

import os
import signal
import subprocess
import sys
import threading
import time
from itertools import pairwise

import pytest

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from support.domains import quiet_domain_ids  # noqa: E402
from support.processes import ros_args  # noqa: E402

from slip_ros.nodes.common import SpinThread  # noqa: E402

pytestmark = pytest.mark.ros

G = 9.81
V0, Z0 = 1.0, 0.35
ENERGY_HEIGHT = Z0 + V0**2 / (2 * G)  # apex height with all energy in height, m


class Probe:
    """A test node: apex log, diagnostics, behaviour, service and parameter calls."""

    def __init__(self, node: Node):
        self.node = node
        self.cv = threading.Condition()
        self.apexes = []  # (t, x, speed, height)
        self.diagnostics = []  # (level, name, message)
        self.behaviors = []
        self.clients = {}
        node.create_subscription(Odometry, "/slip/apex", self._apex, 1000)
        node.create_subscription(DiagnosticArray, "/diagnostics", self._diag, 1000)
        node.create_subscription(
            String,
            "/slip/behavior",
            self._behavior,
            QoSProfile(
                depth=10,
                reliability=ReliabilityPolicy.RELIABLE,
                durability=DurabilityPolicy.TRANSIENT_LOCAL,
            ),
        )

    def _apex(self, m):
        with self.cv:
            self.apexes.append(
                (
                    m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec,
                    m.pose.pose.position.x,
                    m.twist.twist.linear.x,
                    m.pose.pose.position.z,
                )
            )
            self.cv.notify_all()

    def _diag(self, m):
        with self.cv:
            self.diagnostics += [(s.level, s.name, s.message) for s in m.status]
            self.cv.notify_all()

    def _behavior(self, m):
        with self.cv:
            self.behaviors.append(m.data)

    def wait_apexes(self, count, timeout=30.0):
        with self.cv:
            assert self.cv.wait_for(lambda: len(self.apexes) >= count, timeout), (
                f"only {len(self.apexes)} of {count} apexes within {timeout} s"
            )
            return list(self.apexes)

    def client(self, service, timeout=30.0):
        if service not in self.clients:
            self.clients[service] = self.node.create_client(Trigger, service)
        assert self.clients[service].wait_for_service(timeout_sec=timeout), (
            f"{service} not available"
        )
        return self.clients[service]

    def call(self, service, timeout=10.0):
        client = self.client(service)
        future = client.call_async(Trigger.Request())
        done = threading.Event()
        future.add_done_callback(lambda f: done.set())
        assert done.wait(timeout), f"{service} did not answer"
        return future.result()

    def set_param(self, node_name, name, value, timeout=10.0):
        client = self.node.create_client(SetParameters, f"/{node_name}/set_parameters")
        assert client.wait_for_service(timeout_sec=timeout)
        req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
        future = client.call_async(req)
        done = threading.Event()
        future.add_done_callback(lambda f: done.set())
        assert done.wait(timeout)
        return future.result().results[0]


def _strides_after(probe, service, n, first=None, within=12):
    """Call a behaviour service; return the apexes from the one its first stride starts at.

    The sim runs lock-stepped as fast as it can and this probe's callbacks may lag it by a
    few strides, so the stride the request applies to is found by its signature:
    ``first(previous, apex)`` recognises the end of that stride, which must come within
    ``within`` strides of the call.  Without it the stride after the call's apex is taken.
    """
    probe.client(service)  # the service is up: the call itself is quick
    deadline = time.monotonic() + 30.0
    while True:
        k = len(probe.apexes)
        reply = probe.call(service)
        # a planner whose apex subscription has not matched the sim yet (discovery under
        # load) says so: asked again, as the refusal says
        if reply.success or "no apex received" not in reply.message or time.monotonic() > deadline:
            break
        time.sleep(0.2)
    assert reply.success, reply.message
    if first is None:
        return reply, probe.wait_apexes(k + n + 3)[k + 1 : k + n + 2]
    start = max(k - 1, 0)
    for i in range(start, start + within):
        apexes = probe.wait_apexes(i + 2)
        if first(apexes[i], apexes[i + 1]):
            return reply, probe.wait_apexes(i + n + 1)[i : i + n + 1]
    raise AssertionError(
        f"{service} ({reply.message}): no stride like it within {within} strides: "
        f"{probe.apexes[start : start + within + 1]}; behaviours {probe.behaviors[-4:]}"
    )


@pytest.fixture(scope="module")
def bringup():
    from slip_ros.nodes.bringup import Bringup, ros_argv

    argv = [*ros_args(state_rate=20.0, marker_rate=0.0), "--log-level", "warn"]
    context = rclpy.Context()
    rclpy.init(args=ros_argv("test", argv), context=context)
    b = Bringup(context=context, record=False)
    probe = Probe(Node("probe", context=context))
    b.add_node(probe.node)
    b.start()
    probe.wait_apexes(3)
    yield b, probe
    b.close()
    rclpy.try_shutdown(context=context)


@pytest.fixture
def fresh(bringup):
    """Each behaviour test starts running at the start apex, with the default parameters."""
    b, probe = bringup
    assert probe.set_param("planner", "obstacle_height", 0.1).successful
    assert probe.set_param("planner", "target_speed", 1.5).successful
    assert probe.call("/sim/reset").success
    deadline = time.monotonic() + 30.0
    while not (
        reply := probe.call("/planner/run")
    ).success:  # a new run: planned from its first apex
        assert "no apex received" in reply.message and time.monotonic() < deadline, reply.message
        time.sleep(0.05)
    k = len(probe.apexes)
    apexes = probe.wait_apexes(k + 4)[k + 1 :]
    assert all(abs(a[2] - V0) < 1e-3 and abs(a[3] - Z0) < 1e-3 for a in apexes), apexes
    return bringup


def test_run_holds_speed_over_50_strides(fresh):
    b, probe = fresh
    _, apexes = _strides_after(probe, "/planner/run", 50)
    speeds = [a[2] for a in apexes]
    assert max(abs(v - V0) for v in speeds) < 1e-3
    assert max(abs(a[3] - Z0) for a in apexes) < 1e-3


def test_jump_then_mirror_back_then_run(fresh):
    b, probe = fresh
    reply, apexes = _strides_after(probe, "/planner/jump", 4, lambda a, b: abs(b[2]) < 0.01)
    start, top, back = apexes[0], apexes[1], apexes[2]
    assert abs(start[2] - V0) < 1e-3
    energy_height = start[3] + start[2] ** 2 / (2 * G)
    assert abs(top[2]) < 0.01  # all energy in height
    assert abs(top[3] - energy_height) < 1e-3
    assert abs(top[3] - ENERGY_HEIGHT) < 1e-3
    assert abs(back[2] - start[2]) < 1e-3 and abs(back[3] - start[3]) < 1e-3  # mirror stride back
    assert abs(apexes[3][2] - V0) < 1e-3 and abs(apexes[4][2] - V0) < 1e-3  # running on
    assert "jump" in reply.message and "mirror" in reply.message


def test_clear_obstacle_raises_toe_by_the_obstacle(fresh):
    b, probe = fresh
    _, apexes = _strides_after(probe, "/planner/clear_obstacle", 3, lambda a, b: b[3] > Z0 + 0.02)
    top = apexes[1]
    assert top[2] > 0  # still forwards
    assert top[3] > Z0 + 0.02  # higher than the run apex
    assert abs(apexes[2][2] - V0) < 1e-3  # mirror stride back to the start speed


def test_reverse_then_run_backwards_then_forwards_again(fresh):
    b, probe = fresh
    _, apexes = _strides_after(probe, "/planner/reverse", 6, lambda a, b: b[2] < 0)
    v0 = apexes[0][2]
    assert abs(apexes[1][2] + v0) < 1e-3  # next apex speed -v0
    assert all(abs(a[2] + v0) < 1e-3 for a in apexes[1:])  # and running continues backwards
    xs = [a[1] for a in apexes[1:]]
    assert all(x2 < x1 for x1, x2 in pairwise(xs))  # moving towards -x
    _, apexes = _strides_after(probe, "/planner/reverse", 3, lambda a, b: a[2] < 0 < b[2])
    assert abs(apexes[1][2] - V0) < 1e-3  # and back forwards


def test_shuttle_oscillates_between_two_places(fresh):
    b, probe = fresh
    _, apexes = _strides_after(probe, "/planner/shuttle", 8, lambda a, b: a[2] > 0 > b[2])
    speeds = [a[2] for a in apexes[1:]]
    assert all(abs(abs(v) - V0) < 1e-3 for v in speeds)
    assert all(v1 * v2 < 0 for v1, v2 in pairwise(speeds))  # alternating direction
    xs = [a[1] for a in apexes[1:]]
    assert max(xs) - min(xs) < 1.0  # bounded: it stays between two places
    assert abs(xs[0] - xs[2]) < 1e-6 and abs(xs[1] - xs[3]) < 1e-6
    probe.call("/planner/run")


def test_two_jumps_in_a_row_do_not_hop_in_place(fresh):
    """In lock-step the second call usually lands while the first jump is under way: it is
    refused (busy), and must never plan a jump from the 0 m/s top of the first."""
    b, probe = fresh
    probe.client("/planner/jump")
    k = len(probe.apexes)
    first, second = probe.call("/planner/jump"), probe.call("/planner/jump")
    assert first.success, first.message
    if second.success:  # only once the first had returned to run, from a running apex
        assert "from the next apex (+1.0000 m/s, 0.3500 m world z)" in second.message, (
            second.message
        )
    else:
        assert "refused (busy)" in second.message and "ask again" in second.message, second.message
    apexes = probe.wait_apexes(k + 14)[k:]
    still = [abs(a[2]) < 0.01 for a in apexes]
    assert not any(s1 and s2 for s1, s2 in pairwise(still)), apexes  # no hopping in place
    assert sum(still) == (2 if second.success else 1), apexes
    assert all(abs(a[2] - V0) < 1e-3 and abs(a[3] - Z0) < 1e-3 for a in apexes[-4:]), apexes
    assert b.planner.get_parameter("behavior").value == "run"


def test_target_speed(fresh):
    b, probe = fresh
    result = probe.set_param("planner", "target_speed", 1.25)
    assert result.successful, result.reason
    _, apexes = _strides_after(probe, "/planner/target", 3, lambda a, b: abs(b[2] - 1.25) < 1e-3)
    assert abs(apexes[1][2] - 1.25) < 1e-3
    energy = [a[3] + a[2] ** 2 / (2 * G) for a in apexes]
    assert max(energy) - min(energy) < 1e-6  # the same energy, reallocated
    assert abs(apexes[1][3] - (ENERGY_HEIGHT - 1.25**2 / (2 * G))) < 1e-3
    assert abs(apexes[3][2] - 1.25) < 1e-3  # then runs at the new speed
    probe.set_param("planner", "target_speed", 1.5)


def test_infeasible_requests_refused_and_nothing_changes(fresh):
    b, probe = fresh
    before = list(probe.behaviors)
    assert probe.set_param("planner", "target_speed", 9.0).successful  # beyond the energy
    reply = probe.call("/planner/target")
    assert not reply.success and "beyond_energy" in reply.message and "still run" in reply.message
    assert probe.set_param(
        "planner", "obstacle_height", 0.5
    ).successful  # higher than the energy allows
    reply = probe.call("/planner/clear_obstacle")
    assert not reply.success and "no_angle" in reply.message
    result = probe.set_param("planner", "behavior", "clear_obstacle")
    assert not result.successful and "no_angle" in result.reason
    result = probe.set_param("planner", "behavior", "fly")
    assert not result.successful and "unknown behaviour" in result.reason
    k = len(probe.apexes)
    apexes = probe.wait_apexes(k + 3)[k:]
    assert all(abs(a[2] - V0) < 1e-3 for a in apexes), (
        apexes,
        probe.behaviors[-5:],
        probe.diagnostics[-6:],
    )
    assert probe.behaviors == before
    assert probe.set_param("planner", "obstacle_height", 0.1).successful
    assert probe.set_param("planner", "target_speed", 1.5).successful


def test_parameters_out_of_range_refused_with_reason(bringup):
    b, probe = bringup
    r = probe.set_param("planner", "obstacle_height", -0.2)
    assert not r.successful and r.reason
    r = probe.set_param("planner", "mass", 5.0)
    assert not r.successful and "lookup table" in r.reason
    r = probe.set_param("sim", "state_rate", -5.0)
    assert not r.successful and r.reason
    r = probe.set_param("sim", "fallback", "guess")
    assert not r.successful and "fallback" in r.reason
    assert b.planner.get_parameter("obstacle_height").value == 0.1
    assert b.sim.get_parameter("fallback").value == "mirror"


def test_reset_mid_run(bringup):
    b, probe = bringup
    probe.call("/planner/run")
    probe.wait_apexes(len(probe.apexes) + 3)
    k = len(probe.apexes)
    x_before = probe.apexes[-1][1]
    reply = probe.call("/sim/reset")
    assert reply.success, reply.message
    apexes = probe.wait_apexes(k + 6)[k:]
    assert x_before > 0.5
    assert any(abs(a[1]) < 1e-9 for a in apexes[:4])  # back at the start apex, x = 0
    assert all(abs(a[2] - V0) < 1e-3 and abs(a[3] - Z0) < 1e-3 for a in apexes)


# ---------------------------------------------------------------- separate processes
def _spawn(*args):
    env = dict(os.environ, AMENT_PREFIX_PATH=sys.prefix, PYTHONUNBUFFERED="1")
    exe = os.path.join(os.path.dirname(sys.executable), "slip-ros")
    return subprocess.Popen(
        [exe, *args], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )


def _stop(proc):
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
    return proc.stdout.read()


def test_separate_processes_jump_and_planner_loss(domain, monkeypatch):
    (other,) = quiet_domain_ids(1, other_than=(domain,))  # not the in-process nodes' domain
    monkeypatch.setenv("ROS_DOMAIN_ID", str(other))
    sim = _spawn("sim", *ros_args(state_rate=20.0, command_timeout=0.3))
    planner = _spawn("planner")
    context = rclpy.Context()
    rclpy.init(context=context)
    node = Node("probe_proc", context=context)
    probe = Probe(node)
    from rclpy.executors import SingleThreadedExecutor

    ex = SingleThreadedExecutor(context=context)
    ex.add_node(node)
    spin = SpinThread(ex).start()
    try:
        probe.client("/planner/jump")  # the planner is up and commanding
        probe.wait_apexes(len(probe.apexes) + 3, timeout=40)
        _, apexes = _strides_after(probe, "/planner/jump", 3, lambda a, b: abs(b[2]) < 0.01)
        assert abs(apexes[1][2]) < 0.01 and abs(apexes[1][3] - ENERGY_HEIGHT) < 1e-3
        assert abs(apexes[2][2] - V0) < 1e-3
        # the planner stops mid-run: the sim falls back (mirror rule), says so, keeps running
        out = _stop(planner)
        k = len(probe.apexes)
        apexes = probe.wait_apexes(k + 4, timeout=30)[k:]
        assert all(abs(a[2] - V0) < 1e-3 for a in apexes)  # mirror of a fixed-point stride

        def fallback_reported():
            warns = [d for d in probe.diagnostics if d[0] == b"\x01" or d[0] == 1]
            return any("missing" in d[2] or "no command" in d[2] for d in warns)

        with probe.cv:
            assert probe.cv.wait_for(fallback_reported, 20), probe.diagnostics[-5:]
        assert sim.poll() is None, "the sim must keep running"
    finally:
        spin.stop()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        _stop(planner)
        sim_out = _stop(sim)
    assert "Traceback" not in sim_out, sim_out[-3000:]
    assert "Traceback" not in out, out[-3000:]


def test_planner_refuses_table_of_another_robot():
    proc = _spawn("planner", *ros_args(mass=5.0))
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert "lookup table is for m=4 kg" in out and "not for m=5 kg" in out
