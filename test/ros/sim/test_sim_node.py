"""The sim node over real DDS: commands in lockstep and real time, fallbacks, refused
commands and parameters, reset, faults, and the standalone process."""

import math
import os
import signal
import subprocess
import threading
import time
from itertools import pairwise

import pytest

rclpy = pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from support.messages import KEEP_ALL, LATCHED, leg_angle, stamp, stamp_clock  # noqa: E402
from support.processes import node_command, ros_args  # noqa: E402
from support.robot import ROBOT, fixed_point  # noqa: E402
from support.sim_harness import Collector, Commander  # noqa: E402
from support.waiting import wait_for  # noqa: E402
from visualization_msgs.msg import Marker  # noqa: E402

from slip_ros.nodes.sim import SlipSim  # noqa: E402

pytestmark = pytest.mark.ros

L0, K = ROBOT.leg_length, ROBOT.stiffness


# ----------------------------------------------------------------------------------------
def test_lockstep_fixed_point_run(harness):
    gamma = fixed_point()
    n = 25
    h = harness({"max_strides": n, "command_timeout": 5.0}, policy=lambda i, m: gamma)
    t0 = time.monotonic()
    h.run()
    wall = time.monotonic() - t0
    h.settle("/slip/apex", n + 1)
    h.settle("/diagnostics", 2 * n)
    h.drain()
    r = h.rec
    apex, td, lo = r.msgs["/slip/apex"], r.msgs["/slip/touchdown"], r.msgs["/slip/liftoff"]
    assert (len(apex), len(td), len(lo)) == (n + 1, n, n)
    assert h.sim.strides == n and h.sim.done.is_set()
    # event order: apex, touchdown, liftoff, apex, ...
    rank = {"/slip/apex": 0, "/slip/touchdown": 1, "/slip/liftoff": 2}
    events = [t for _, t in sorted((stamp(m), t) for t, m in r.log if t in rank)]
    assert events == ["/slip/apex", "/slip/touchdown", "/slip/liftoff"] * n + ["/slip/apex"]
    for a in apex:
        assert (
            abs(a.twist.twist.linear.x - 1.0) < 1e-3 and abs(a.pose.pose.position.z - 0.35) < 1e-6
        )
        assert a.twist.twist.linear.z == 0.0 and a.pose.pose.orientation.w == 1.0
        assert a.header.frame_id == "world" and a.child_frame_id == "body"
        assert a.pose.pose.position.y == 0.0 and a.twist.twist.linear.y == 0.0
    # the touchdown carries the commanded angle, at the height l0*cos(gamma); liftoff mirrors it
    for down, up in zip(td, lo, strict=True):
        assert leg_angle(down.pose.pose.orientation) == pytest.approx(gamma, abs=1e-9)
        assert down.pose.pose.position.z == pytest.approx(L0 * math.cos(gamma), abs=1e-9)
        assert leg_angle(up.pose.pose.orientation) == pytest.approx(-gamma, abs=1e-6)
        assert down.twist.twist.linear.z < 0 < up.twist.twist.linear.z
    # period: the closed-form flight time plus the stance time
    t_td = math.sqrt(2 * (0.35 - L0 * math.cos(gamma)) / ROBOT.gravity)
    assert stamp(td[0]) == pytest.approx(t_td, abs=1e-9)
    assert stamp(apex[1]) == pytest.approx(2 * t_td + stamp(lo[0]) - stamp(td[0]), abs=1e-8)
    # /clock strictly increasing, ends at the last apex
    clock = [c.clock.sec + 1e-9 * c.clock.nanosec for c in r.msgs["/clock"]]
    assert all(b > a for a, b in pairwise(clock)) and clock[-1] == pytest.approx(stamp(apex[-1]))
    # state stream at 200 Hz of sim time
    states = r.msgs["/slip/state"]
    ts = [stamp(s) for s in states]
    assert len(states) == pytest.approx(200 * stamp(apex[-1]), abs=2)
    assert all(abs(b - a - 0.005) < 1e-6 for a, b in pairwise(ts))
    for s in states[:20]:  # first descent: free fall from the apex
        t = stamp(s)
        if t < t_td:
            assert s.pose.pose.position.z == pytest.approx(
                0.35 - 0.5 * ROBOT.gravity * t * t, abs=1e-9
            )
            assert s.pose.pose.position.x == pytest.approx(t, abs=1e-9)
    # leg joint state: spring force = k (l0 - l); ground force only in stance and upward
    legs = r.msgs["/slip/leg"]
    assert len(legs) == len(states) and legs[0].name == ["leg_angle", "leg_length"]
    stance = [j for j in legs if j.position[1] < L0 - 1e-9]
    assert stance and all(
        j.effort[1] == pytest.approx(K * (L0 - j.position[1]), rel=1e-9) for j in stance
    )
    forces = r.msgs["/slip/ground_force"]
    assert len(forces) == len(stance) and all(f.wrench.force.z > 0 for f in forces)
    assert forces[0].header.frame_id == "world"
    # markers: a DELETEALL first, then arrays of constant size (body, leg, foot, ground and
    # one trail segment from the previous body position); the foot is on the ground in stance
    arrays = r.msgs["/slip/markers"]
    assert len(arrays) == pytest.approx(30 * stamp(apex[-1]), abs=2)
    assert arrays[0].markers[0].action == Marker.DELETEALL
    assert all(len(a.markers) == 5 for a in arrays)
    previous = None
    for k, a in enumerate(arrays):
        by_id = {m.id: m for m in a.markers if m.action == Marker.ADD}
        assert all(m.header.frame_id == "world" and m.ns == "slip" for m in a.markers)
        body, foot = by_id[0].pose.position, by_id[2].pose.position
        assert list(by_id[1].points) == [by_id[1].points[0], by_id[1].points[1]]
        assert (by_id[1].points[0].x, by_id[1].points[1].z) == (body.x, foot.z)
        red = by_id[2].color.r > 0.8
        assert (abs(foot.z) < 1e-9) == red  # stance <=> foot on the ground
        if previous is not None:
            seg = by_id[100 + (k - 1) % 300]
            assert (seg.points[0].x, seg.points[0].z) == previous
            assert (seg.points[1].x, seg.points[1].z) == (body.x, body.z)
        previous = (body.x, body.z)
    # diagnostics: every stride OK, every command applied, nothing else
    assert len(r.statuses("sim: stride", DiagnosticStatus.OK)) == n
    assert len(r.statuses("sim: command", DiagnosticStatus.OK)) == n
    assert not [s for s in r.statuses() if s.level != DiagnosticStatus.OK]
    print(
        f"\nlockstep, 200 Hz state: {n / wall:.1f} strides/s, "
        f"{sum(map(len, r.msgs.values())) / wall:.0f} msgs/s"
    )


def test_refused_and_missing_commands_fall_back(harness):
    gamma = fixed_point()
    bad = {1: float("nan"), 2: float("inf"), 3: 2.0, 4: None, 5: -math.pi / 2}
    # each bad command must arrive inside its window: 1-25 ms after its apex on a quiet
    # machine; 2 s is generous beside a loaded one (0.3 s once let one miss it in CI)
    h = harness(
        {"max_strides": 8, "command_timeout": 2.0, "fallback": "mirror"},
        policy=lambda i, m: bad.get(i, gamma) if i in bad else gamma,
    )
    h.run(timeout=40)
    h.settle("/slip/apex", 9)
    r = h.rec
    warn = [
        s
        for s in r.statuses("sim: command", DiagnosticStatus.WARN)
        if s.message.startswith("fallback")
    ]
    refused = [
        s
        for s in r.statuses("sim: command", DiagnosticStatus.WARN)
        if s.message.startswith("command refused")
    ]
    assert len(warn) == 5 and len(refused) == 4
    reasons = [r.values(s)["reason"] for s in warn]
    assert reasons[0].startswith("NaN") and reasons[1].startswith("infinite")
    assert reasons[2].startswith("out of range") and reasons[3].startswith("missing")
    assert reasons[4].startswith("out of range")
    assert [r.values(s)["reason"] for s in refused] == [
        reasons[i].split(" (no valid")[0] for i in (0, 1, 2, 4)
    ]
    for s in warn:
        v = r.values(s)
        assert v["fallback"] == "mirror"
        # mirror of a fixed-point stride is the fixed point again
        assert float(v["applied_angle"]) == pytest.approx(gamma, abs=1e-9)
    assert [r.values(s)["stride"] for s in warn] == ["1", "2", "3", "4", "5"]
    assert float(r.values(warn[2])["value"]) == 2.0 and r.values(warn[0])["value"] == "nan"
    assert len(r.statuses("sim: stride", DiagnosticStatus.OK)) == 8
    assert all(abs(a.twist.twist.linear.x - 1.0) < 1e-6 for a in r.msgs["/slip/apex"])


def test_invalid_command_first_in_a_burst_is_ignored_and_the_valid_one_applies(harness, ctx):
    """A burst per apex: NaN, inf, out of range, then the valid angle.  Every stride applies
    the valid one; each invalid one is reported once; no fallback."""
    gamma = fixed_point()
    n = 10
    h = harness({"max_strides": n, "command_timeout": 5.0})
    pub = h.extra_node("burst").create_publisher(Float64, "/slip/touchdown_angle", KEEP_ALL)

    def burst(i, m):
        for value in (float("nan"), float("inf"), 2.0, gamma):
            pub.publish(Float64(data=value))
        return None

    h.cmd = Commander(ctx, burst)
    h.ex.add_node(h.cmd)
    wait_for(
        lambda: (
            h.sim._command_sub.get_publisher_count() >= 2
            and h.sim._pubs["/slip/apex"].get_subscription_count() >= 2
        ),
        10.0,
        "burst discovery",
    )
    t0 = time.monotonic()
    h.run(timeout=20)
    assert time.monotonic() - t0 < 0.5 * n * 5.0  # no stride waited for its timeout
    h.settle("/diagnostics", 5 * n)
    r = h.rec
    applied = r.statuses("sim: command", DiagnosticStatus.OK)
    assert len(applied) == n and all(float(r.values(s)["applied_angle"]) == gamma for s in applied)
    warn = r.statuses("sim: command", DiagnosticStatus.WARN)
    assert not [s for s in warn if not s.message.startswith("command refused")], [
        s.message for s in warn
    ]
    reasons = [r.values(s)["reason"].split(":")[0].split(" ")[0] for s in warn]
    assert reasons == ["NaN", "infinite", "out"] * n
    assert [int(r.values(s)["stride"]) for s in warn] == [i for i in range(n) for _ in range(3)]
    tds = [leg_angle(m.pose.pose.orientation) for m in r.msgs["/slip/touchdown"]]
    assert tds == pytest.approx([gamma] * n, abs=1e-12)
    h.cmd.destroy_node()
    h.cmd = None


def test_robot_latched_at_start_and_after_reset(harness, ctx):
    import json

    from std_msgs.msg import String

    h = harness({"command_timeout": 0.05, "state_rate": 20.0})
    got = []
    late = h.extra_node("late_robot_listener")
    late.create_subscription(
        String, "/slip/robot", lambda m: got.append(json.loads(m.data)), LATCHED
    )
    wait_for(lambda: got, 10.0, "latched /slip/robot")  # joined after it was published
    assert got[0] == {
        "mass": 4.0,
        "stiffness": 12000.0,
        "leg_length": 0.275,
        "gravity": 9.81,
        "cof": 0.7,
        "max_thrust": 0.05,
    }
    h.run(until=lambda: len(h.rec.msgs["/slip/apex"]) >= 2)
    assert h.sim.set_parameters([Parameter("mass", value=8.0)])[0].successful
    time.sleep(0.3)
    assert len(got) == 1  # takes effect at the reset
    ok, message = h.sim.reset()
    assert ok, message
    wait_for(lambda: len(got) >= 2, 10.0, "/slip/robot after reset")
    assert got[1] == {**got[0], "mass": 8.0}


def test_integer_literal_set_over_dds(harness):
    """``ros2 param set /sim speed 2`` sends an INTEGER: taken as 2.0."""
    from rclpy.parameter_client import AsyncParameterClient

    h = harness({"max_strides": 1})
    client = AsyncParameterClient(h.extra_node("int_param_client"), "sim")
    assert client.wait_for_services(10.0)
    future = client.set_parameters(
        [Parameter("speed", value=2), Parameter("state_rate", value=100)]
    )
    wait_for(future.done, 10.0, "set_parameters over DDS")
    assert all(r.successful for r in future.result().results), future.result().results
    assert (
        h.sim.get_parameter("speed").value == 2.0
        and h.sim.get_parameter("speed").type_ == Parameter.Type.DOUBLE
    )
    assert h.sim.get_parameter("state_rate").value == 100.0


def test_default_is_real_time(ctx):
    sim = SlipSim(context=ctx)
    try:
        assert sim.get_parameter("real_time_factor").value == 1.0
    finally:
        sim.destroy_node()


def test_start_gate_holds_the_start_until_the_subscribers_matched(harness):
    """wait_for_subscribers=2 with one subscriber: nothing is published; a second
    subscriber of /slip/apex starts the run, and it gets the run from its first apex."""
    h = harness({"max_strides": 3, "command_timeout": 0.05, "wait_for_subscribers": 2})
    h.sim.start()
    time.sleep(1.0)
    assert not h.rec.msgs["/clock"] and not h.rec.msgs["/slip/apex"], (
        "published before the gate opened"
    )
    late = []
    h.extra_node("late").create_subscription(Odometry, "/slip/apex", late.append, KEEP_ALL)
    wait_for(h.sim.done.is_set, 20.0, "the run after the second subscriber matched")
    h.drain()
    wait_for(lambda: len(late) == 4, 5.0, "4 apexes at the late subscriber")
    assert [stamp(m) for m in late] == [stamp(m) for m in h.rec.msgs["/slip/apex"]]
    assert stamp(late[0]) == 0.0 and stamp_clock(h.rec.msgs["/clock"][0]) == 0.0
    assert not h.rec.statuses("sim: start")


def test_start_gate_gives_up_after_its_timeout_with_a_warning(harness):
    h = harness({"max_strides": 2, "command_timeout": 0.05, "wait_for_subscribers": 5})
    h.sim._gate.timeout = 0.5  # START_TIMEOUT (30 s) for the test
    started = time.monotonic()
    h.run(timeout=20)
    assert time.monotonic() - started >= 0.5
    h.drain()
    warn = h.rec.statuses("sim: start", DiagnosticStatus.WARN)
    assert len(warn) == 1 and "1 of wait_for_subscribers=5" in warn[0].message, warn
    values = h.rec.values(warn[0])
    assert (values["matched"], values["wait_for_subscribers"]) == ("1", "5")
    assert float(values["waited_s"]) >= 0.5
    assert len(h.rec.msgs["/slip/apex"]) == 3  # then ran as usual


def test_hold_fallback_and_no_commander(harness):
    h = harness(
        {"max_strides": 3, "command_timeout": 0.05, "fallback": "hold", "touchdown_angle": 0.15}
    )
    h.run(timeout=10)
    h.settle("/slip/touchdown", 3)
    tds = [leg_angle(m.pose.pose.orientation) for m in h.rec.msgs["/slip/touchdown"]]
    assert tds == pytest.approx([0.15] * 3, abs=1e-12)
    assert len(h.rec.statuses("sim: command", DiagnosticStatus.WARN)) == 3


def test_parameters_refused_with_reason(ctx, harness):
    h = harness({"max_strides": 1})
    sim = h.sim
    before = {
        p: sim.get_parameter(p).value for p in ("mass", "state_rate", "fallback", "touchdown_angle")
    }
    cases = [
        ("mass", -1.0, "out of range"),
        ("mass", 0.0, "positive"),
        ("state_rate", 0.0, "positive"),
        ("fallback", "bogus", "mirror|hold"),
        ("on_fault", "explode", "stop|reset"),
        ("touchdown_angle", math.pi / 2, "outside (-90, 90)"),
        ("touchdown_angle", 2.0, "out of range"),
        ("max_strides", -1, "out of range"),
        ("real_time_factor", -0.5, "out of range"),
        ("mass", "heavy", "type"),
    ]
    for name, value, why in cases:
        result = sim.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful and why in result.reason, (name, value, result.reason)
    # over DDS with a parameter client
    from rclpy.parameter_client import AsyncParameterClient

    client = AsyncParameterClient(h.extra_node("param_client"), "sim")
    assert client.wait_for_services(10.0)
    future = client.set_parameters(
        [Parameter("cof", value=float("nan")), Parameter("command_timeout", value=-2.0)]
    )
    wait_for(future.done, 10.0, "set_parameters over DDS")
    results = future.result().results
    assert not results[0].successful and "cof out of range" in results[0].reason
    assert not results[1].successful and "out of range" in results[1].reason
    future = client.set_parameters([Parameter("fallback", value="hold")])
    wait_for(future.done, 10.0, "set_parameters over DDS")
    assert future.result().results[0].successful
    after = {p: sim.get_parameter(p).value for p in before}
    assert after == {**before, "fallback": "hold"}


def test_reset_mid_run_with_new_start(harness, ctx):
    gamma = fixed_point()
    h = harness(
        {"command_timeout": 5.0, "state_rate": 50.0}, policy=lambda i, m: None
    )  # replaced below: answers with the current fixed point
    angle = {"value": gamma}
    h.cmd.policy = lambda i, m: angle["value"]
    h.run(until=lambda: len(h.rec.msgs["/slip/apex"]) >= 6)
    gamma2 = fixed_point(1.3, 0.35)
    assert h.sim.set_parameters([Parameter("speed", value=1.3)])[0].successful
    angle["value"] = gamma2
    client = h.extra_node("reset_client").create_client(Trigger, "/sim/reset")
    assert client.wait_for_service(10.0)
    future = client.call_async(Trigger.Request())
    wait_for(future.done, 10.0, "reset service")
    assert future.result().success, future.result().message
    assert h.sim.get_parameter("touchdown_angle").value == pytest.approx(gamma2, abs=1e-9)
    wait_for(
        lambda: any(abs(a.twist.twist.linear.x - 1.3) < 1e-3 for a in h.rec.msgs["/slip/apex"]),
        10,
        "new start",
    )
    wait_for(lambda: len(h.rec.msgs["/slip/apex"]) >= 12, 20, "strides after reset")
    h.sim.stop()
    apex = h.rec.msgs["/slip/apex"]
    first_new = next(i for i, a in enumerate(apex) if abs(a.twist.twist.linear.x - 1.3) < 1e-3)
    assert apex[first_new].pose.pose.position.x == 0.0
    assert all(abs(a.twist.twist.linear.x - 1.0) < 1e-6 for a in apex[:first_new])
    assert all(abs(a.twist.twist.linear.x - 1.3) < 1e-6 for a in apex[first_new:])
    assert all(stamp(b) > stamp(a) for a, b in pairwise(apex))
    assert stamp(apex[first_new]) - stamp(apex[first_new - 1]) < 0.3105 + 0.02  # within a stride
    clock = [c.clock.sec + 1e-9 * c.clock.nanosec for c in h.rec.msgs["/clock"]]
    assert all(b > a for a, b in pairwise(clock))


def test_slip_fault_stop_then_reset(harness):
    gamma = fixed_point()
    h = harness(
        {"command_timeout": 5.0, "on_fault": "stop"}, policy=lambda i, m: 0.6 if i == 2 else gamma
    )
    h.run(until=h.sim.faulted.is_set, timeout=20)
    wait_for(lambda: h.rec.statuses("sim: stride", DiagnosticStatus.ERROR), 5, "ERROR")
    err = h.rec.statuses("sim: stride", DiagnosticStatus.ERROR)[0]
    v = h.rec.values(err)
    assert v["outcome"] == "slip" and float(v["friction_ratio"]) > float(v["cof"]) == 0.7
    assert v["stride"] == "2" and "slip" in err.message
    time.sleep(0.3)
    n_apex = len(h.rec.msgs["/slip/apex"])
    assert n_apex == 3 and h.sim.strides == 3  # halted at the fault
    ok, message = h.sim.reset()
    assert ok and not h.sim.faulted.is_set(), message
    wait_for(lambda: len(h.rec.msgs["/slip/apex"]) >= n_apex + 2, 10, "strides after reset")
    assert h.rec.msgs["/slip/apex"][n_apex].pose.pose.position.x == 0.0


def test_fall_fault_on_fault_reset(harness):
    gamma = fixed_point()
    h = harness(
        {"command_timeout": 5.0, "on_fault": "reset", "max_strides": 6},
        policy=lambda i, m: 1.3 if i == 1 else gamma,
    )
    h.run(timeout=20)
    h.settle("/slip/apex", 7)
    errors = h.rec.statuses("sim: stride", DiagnosticStatus.ERROR)
    assert len(errors) == 1 and h.rec.values(errors[0])["outcome"] == "fall"
    assert float(h.rec.values(errors[0])["fail_z"]) == pytest.approx(0.0, abs=1e-9)
    apex = h.rec.msgs["/slip/apex"]
    # stride 0 ok, stride 1 falls, then a fresh start apex at x = 0, four more strides
    assert (
        len(apex) == 7 and apex[2].pose.pose.position.x == 0.0 and apex[1].pose.pose.position.x > 0
    )
    assert len(h.rec.msgs["/slip/touchdown"]) == 6 and len(h.rec.msgs["/slip/liftoff"]) == 5


def test_stumble_fault(harness):
    h = harness(
        {"height": 0.25, "touchdown_angle": 0.1, "command_timeout": 0.05, "on_fault": "stop"}
    )
    h.run(until=h.sim.faulted.is_set, timeout=10)
    wait_for(lambda: h.rec.statuses("sim: stride", DiagnosticStatus.ERROR), 5, "ERROR")
    v = h.rec.values(h.rec.statuses("sim: stride", DiagnosticStatus.ERROR)[0])
    assert v["outcome"] == "stumble" and float(v["apex_height"]) == 0.25
    assert float(v["leg_reach"]) == pytest.approx(L0 * math.cos(0.1), rel=1e-9)


def test_real_time_pacing_and_late_command(harness):
    gamma = fixed_point()
    h = harness(
        {"real_time_factor": 1.0, "max_strides": 6, "state_rate": 100.0},
        policy=lambda i, m: gamma,
        delay=0.0,
    )
    late = 3  # stride 3's command is sent once its touchdown is seen
    policy = h.cmd.policy

    def send_after_touchdown():
        wait_for(lambda: len(h.rec.msgs["/slip/touchdown"]) > late, 10.0, "touchdown of stride 3")
        h.cmd.pub.publish(Float64(data=gamma))  # after its touchdown, ~0.19 s before the next apex

    def delayed(i, m):
        if i == late:
            threading.Thread(target=send_after_touchdown, daemon=True).start()
            return None
        return policy(i, m)

    h.cmd.policy = delayed
    h.run(timeout=20)
    h.settle("/slip/apex", 7)
    sim_t = stamp(h.rec.msgs["/slip/apex"][-1])
    assert sim_t == pytest.approx(6 * 0.3105, abs=0.01)
    # paced at real time: the wall time between the first and the last apex (the start-up
    # before the first apex is not pacing) is their sim time apart
    with h.rec.lock:
        wall = h.rec.arrived["/slip/apex"][-1] - h.rec.arrived["/slip/apex"][0]
        span = sim_t - stamp(h.rec.msgs["/slip/apex"][0])
    assert wall == pytest.approx(span, abs=0.15)
    warn = h.rec.statuses("sim: command", DiagnosticStatus.WARN)
    msgs = [s.message for s in warn]
    assert any("missing: no command before touchdown" in m for m in msgs), msgs
    assert any(m == "late command ignored" for m in msgs), msgs
    # every stride either applied its command or reported why not; under load another
    # command than stride 3's may miss its touchdown in real time, and is reported so
    missing = sum("missing: no command before touchdown" in m for m in msgs)
    assert len(h.rec.statuses("sim: command", DiagnosticStatus.OK)) + missing == 6
    assert all(abs(a.twist.twist.linear.x - 1.0) < 1e-6 for a in h.rec.msgs["/slip/apex"])


def test_standalone_process_falls_back_and_exits(domains):
    domain = domains[1]
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    listener = Collector(context)
    ex = SingleThreadedExecutor(context=context)
    ex.add_node(listener)
    try:
        proc = subprocess.Popen(
            node_command(
                "sim",
                *ros_args(
                    max_strides=12,
                    real_time_factor=0.0,
                    command_timeout=0.25,
                    wait_for_subscribers=1,
                ),
            ),
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        deadline = time.monotonic() + 60
        while proc.poll() is None and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        for _ in range(20):
            ex.spin_once(timeout_sec=0.05)
        out = proc.communicate(timeout=10)[0]
        assert proc.returncode == 0, out
        assert "max_strides=12 reached" in out
        warn = listener.statuses("sim: command", DiagnosticStatus.WARN)
        assert warn, out
        assert all(
            listener.values(s)["fallback"] == "mirror" and "missing" in s.message for s in warn
        )
        assert "Traceback" not in out and "Failed to publish" not in out, out
        ok = listener.statuses("sim: stride", DiagnosticStatus.OK)  # all, from the first
        assert [listener.values(s)["stride"] for s in ok] == [str(i) for i in range(12)], out
        assert listener.values(warn[-1])["stride"] == "11"
    finally:
        if proc.poll() is None:
            proc.kill()
        ex.shutdown()
        listener.destroy_node()
        rclpy.try_shutdown(context=context)


@pytest.mark.parametrize("gap", [0.0, 0.02, 0.2])
def test_repeated_ctrl_c_stops_cleanly(domains, gap):
    """SIGINT twice (as under ros2 launch: the terminal's to the group, then launch's):
    exit 0, no traceback, nothing logged after the shutdown."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domains[1]))
    proc = subprocess.Popen(
        node_command("sim", *ros_args(real_time_factor=0.0, command_timeout=0.05)),
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        out = ""
        deadline = time.monotonic() + 60
        while "sim ready" not in out:  # stepping from here on (lock-step, no planner)
            line = proc.stdout.readline()
            assert line and time.monotonic() < deadline, out
            out += line
        for _ in range(2):
            proc.send_signal(signal.SIGINT)
            time.sleep(gap)
        out += proc.communicate(timeout=20)[0]
        assert proc.returncode == 0, out
        assert "Traceback" not in out and "KeyboardInterrupt" not in out, out
        assert "Failed to publish log message" not in out, out
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_real_time_low_apex_stumbles_unless_commanded(harness):
    low = {"height": 0.25, "touchdown_angle": 0.1, "real_time_factor": 1.0, "on_fault": "stop"}
    # without a command the leg stays at 0.1 rad, below the ground at this apex: stumble
    h = harness({**low})
    t0 = time.monotonic()
    h.run(until=h.sim.faulted.is_set, timeout=10)
    waited = time.monotonic() - t0
    assert waited == pytest.approx(math.sqrt(2 * 0.25 / ROBOT.gravity), abs=0.1)  # the whole fall
    wait_for(lambda: h.rec.statuses("sim: stride", DiagnosticStatus.ERROR), 5, "ERROR")
    assert (
        h.rec.values(h.rec.statuses("sim: stride", DiagnosticStatus.ERROR)[0])["outcome"]
        == "stumble"
    )
    h.close()
    # a command in time (touchdown at 0.5 rad comes 0.042 s after the apex) saves the stride
    h2 = harness({**low, "max_strides": 1}, policy=lambda i, m: 0.5)
    h2.run(timeout=10)
    h2.settle("/slip/apex", 2)
    assert not h2.rec.statuses(level=DiagnosticStatus.ERROR)
    assert len(h2.rec.statuses("sim: command", DiagnosticStatus.OK)) == 1
    td = h2.rec.msgs["/slip/touchdown"][0]
    assert leg_angle(td.pose.pose.orientation) == pytest.approx(0.5, abs=1e-12)
    assert stamp(td) == pytest.approx(
        math.sqrt(2 * (0.25 - L0 * math.cos(0.5)) / ROBOT.gravity), abs=1e-8
    )


def test_stop_and_resume_keeps_the_stream_whole(harness):
    gamma = fixed_point()
    h = harness(
        {"max_strides": 10, "command_timeout": 5.0, "state_rate": 50.0, "marker_rate": 0.0},
        policy=lambda i, m: gamma,
    )
    h.run(until=lambda: len(h.rec.msgs["/slip/liftoff"]) >= 3)
    h.sim.stop()
    time.sleep(0.3)
    h.sim.start()
    wait_for(h.sim.done.is_set, 30, "done")
    h.settle("/slip/apex", 11)
    h.drain()
    rank = {"/slip/apex": 0, "/slip/touchdown": 1, "/slip/liftoff": 2}
    events = [t for _, t in sorted((stamp(m), t) for t, m in h.rec.log if t in rank)]
    assert events == ["/slip/apex", "/slip/touchdown", "/slip/liftoff"] * 10 + ["/slip/apex"]
    ts = [stamp(s) for s in h.rec.msgs["/slip/state"]]
    assert all(abs(b - a - 0.02) < 1e-6 for a, b in pairwise(ts))  # no gap, no repeat
