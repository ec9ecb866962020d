"""The planner as a process of its own (`python -m slip_ros.nodes.planner`) beside the sim
in another, as `ros2 run` / `ros2 launch` start them, driven over DDS from this process:
service calls with successes and refusals interleaved, parameters with integer literals,
the start-up ``behavior``, bad arguments, repeated Ctrl-C, the sim's robot, and the start
gate (``wait_for_subscribers``).

The sim runs in real time here (real_time_factor 1.0), so the pace of the strides does
not depend on how the subscribers in this process acknowledge.
"""

import math
import os
import time
from itertools import pairwise

import pytest

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rcl_interfaces.msg import ParameterType  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from std_msgs.msg import Float64, String  # noqa: E402
from support.domains import quiet_domain_ids, ros_context  # noqa: E402
from support.probe import Probe  # noqa: E402
from support.processes import Process, check_exits, ros_args, stop_all  # noqa: E402
from support.waiting import wait_for  # noqa: E402

pytestmark = pytest.mark.ros

V0, Z0 = 1.0, 0.35  # the sim's start apex, m/s and m
SIM_ARGS = ("-p", "real_time_factor:=1.0", "-p", "state_rate:=20.0", "-p", "marker_rate:=0.0")


@pytest.fixture(scope="module")
def probe():
    p = Probe()
    yield p
    p.close()


@pytest.fixture(scope="module")
def sim(tmp_path_factory, probe):
    proc = Process(tmp_path_factory.mktemp("sim"), "sim", "--ros-args", *SIM_ARGS)
    try:
        probe.wait_apexes(len(probe.apexes) + 2, timeout=60)
        yield proc
    finally:
        check_exits(stop_all([proc]))


@pytest.fixture
def planner(tmp_path, probe):
    """Start a planner process with the given --ros-args; stopped (Ctrl-C) at the end,
    and it must have exited 0 without a traceback."""
    started = []

    def start(*args):
        proc = Process(tmp_path, "planner", "--ros-args", *args)
        started.append(proc)
        proc.wait_output("[planner]: table ")
        return proc

    yield start
    check_exits(stop_all(started))


def _reset_and_wait_for_a_command(probe, timeout=30.0):
    """Back to the start apex, then until the planner has planned from an apex."""
    assert probe.call("/sim/reset").success
    deadline = time.monotonic() + timeout
    while not (reply := probe.call("/planner/run")).success:
        assert "no apex" in reply.message, reply.message
        assert time.monotonic() < deadline, reply.message
        time.sleep(0.2)


# ------------------------------------------------------------------ start-up arguments
@pytest.mark.parametrize(
    "args, words",
    [
        (["--ros-args", "--bogus"], ["unknown ROS arguments", "--bogus"]),
        (
            ["--ros-args", "-p", "behavior:=fly"],
            ["'fly'", "run, jump, clear_obstacle, reverse, shuttle, passive, target"],
        ),
        (["--ros-args", "-p", "target_speed:=fast"], ["target_speed", "fast", "number"]),
        (["--ros-args", "-p", "wait_for_subscribers:=-1"], ["wait_for_subscribers", "-1", "range"]),
    ],
)
def test_bad_start_arguments_are_one_line_and_exit_2(tmp_path, args, words):
    proc = Process(tmp_path, "planner", *args)
    code = proc.popen.wait(60)
    out = proc.output()
    lines = [line for line in out.splitlines() if line.strip()]
    assert code == 2, out
    assert len(lines) == 1 and lines[0].startswith("planner: error: "), out
    assert all(w in lines[0] for w in words), out


def test_integer_literals_for_doubles(probe, planner):
    planner("-p", "target_speed:=2", "-p", "obstacle_height:=1")
    got = probe.get_params("planner", "target_speed", "obstacle_height", "behavior")
    assert got == {
        "target_speed": (ParameterType.PARAMETER_DOUBLE, 2.0),
        "obstacle_height": (ParameterType.PARAMETER_DOUBLE, 1.0),
        "behavior": (ParameterType.PARAMETER_STRING, "run"),
    }, got
    assert probe.set_param("planner", "target_speed", 3).successful  # `ros2 param set ... 3`
    assert probe.get_params("planner", "target_speed")["target_speed"] == (
        ParameterType.PARAMETER_DOUBLE,
        3.0,
    )


@pytest.mark.parametrize("gap", [0.0, 0.005, 0.02, 0.1])
def test_repeated_ctrl_c_exits_quietly(tmp_path, gap):
    """ros2 launch sends SIGINT to the planner, and the terminal's Ctrl-C reaches it too."""
    proc = Process(tmp_path, "planner")
    proc.wait_output("[planner]: table ")
    time.sleep(0.3)
    proc.interrupt(times=2, gap=gap)
    code = proc.popen.wait(20)
    out = proc.output()
    assert "Traceback" not in out and "KeyboardInterrupt" not in out, out
    assert code == 0, out


# ------------------------------------------------------------------ with the sim
def test_successes_and_refusals_interleaved_in_both_orders(probe, sim, planner):
    proc = planner()
    assert probe.get_params("planner", "target_speed")["target_speed"] == (
        ParameterType.PARAMETER_DOUBLE,
        1.5,
    )
    _reset_and_wait_for_a_command(probe)
    assert probe.set_param("planner", "target_speed", 9).successful  # beyond the apex's energy
    # success -> refusal -> success -> refusal -> success: both orders, twice
    for service, ok in [
        ("/planner/run", True),
        ("/planner/target", False),
        ("/planner/run", True),
        ("/planner/target", False),
        ("/planner/run", True),
        ("/planner/target", False),
    ]:
        reply = probe.call(service)
        assert reply.success is ok, (service, reply.message)
        if not ok:
            assert "beyond_energy" in reply.message and "still run" in reply.message, reply.message
        assert proc.popen.poll() is None, proc.output()
    k = len(probe.commands)
    probe.wait_for(lambda: len(probe.commands) >= k + 3, 20, "the planner commanding on")
    assert "Logger severity" not in proc.output()


def test_behavior_at_start_is_applied_and_the_parameter_names_the_behaviour_in_force(
    probe, sim, planner
):
    assert probe.call("/sim/reset").success
    probe.wait_apexes(len(probe.apexes) + 1)
    k_cmd = len(probe.commands)
    with probe.cv:
        k_start = len(probe.apexes)  # no stride before this one can be the planner's
    proc = planner("-p", "behavior:=shuttle")
    assert probe.get_params("planner", "behavior")["behavior"][1] == "shuttle"
    probe.wait_for(lambda: len(probe.commands) > k_cmd, 30, "the planner's first command")
    with probe.cv:
        n = len(probe.apexes)  # the first command is for an apex before this
    apexes = probe.wait_apexes(n + 10)
    # shuttle from the first apex the planner planned from: one stride to -v, then the
    # mirror rule: the speed alternates between +V0 and -V0, the hopper between two places
    # (the probe may match the new planner's publisher after the sim does, so n can lag
    # the planner's first command by a few strides under load, never lead it)
    flips = [i for i in range(k_start, len(apexes) - 1) if apexes[i][1] > 0 > apexes[i + 1][1]]
    assert flips and k_start <= flips[0] <= n, (k_start, n, apexes[n - 3 :], proc.output())
    flip = flips[0]
    speeds = [a[1] for a in apexes[flip:]]
    assert len(speeds) >= 6 and all(abs(abs(v) - V0) < 1e-3 for v in speeds), apexes
    assert all(v1 * v2 < 0 for v1, v2 in pairwise(speeds)), apexes
    xs = [a[0] for a in apexes[flip:]]
    assert max(xs) - min(xs) < 1.0 and abs(xs[0] - xs[2]) < 1e-6, apexes
    assert (
        probe.get_params("planner", "behavior")["behavior"][1] == "shuttle"
    )  # shuttle stays shuttle

    # a jump from the shuttle: "jump" until its mirror stride is commanded, then "run"
    reply = probe.call("/planner/jump")
    assert reply.success, reply.message
    assert probe.get_params("planner", "behavior")["behavior"][1] == "jump"
    k = len(probe.apexes)
    apexes = probe.wait_apexes(k + 5)[k:]
    assert any(abs(a[1]) < 0.01 for a in apexes[:3]), apexes  # the jump's top
    assert probe.get_params("planner", "behavior")["behavior"][1] == "run"
    assert all(abs(abs(a[1]) - V0) < 1e-3 for a in apexes[-2:]), apexes  # running on

    assert probe.call("/planner/passive").success
    probe.wait_apexes(len(probe.apexes) + 3)
    assert probe.get_params("planner", "behavior")["behavior"][1] == "passive"


def test_robot_of_the_sim_after_a_reset(probe, sim, planner):
    """`ros2 param set /sim mass 8.0` + /sim/reset: the planner's 4 kg table does not fit."""
    if not probe.node.get_publishers_info_by_topic("/slip/robot"):
        pytest.skip("this sim does not publish /slip/robot")
    planner()
    _reset_and_wait_for_a_command(probe)
    assert probe.set_param("sim", "mass", 8.0).successful
    try:
        assert probe.call("/sim/reset").success
        probe.wait_for(
            lambda: any(
                s[0] == 2 and s[1] == "planner: robot" for d in probe.diagnostics for s in d
            ),
            20,
            "an ERROR 'planner: robot'",
        )
        time.sleep(0.5)  # a command on its way before it
        k_cmd, k_apex = len(probe.commands), len(probe.apexes)
        probe.wait_apexes(k_apex + 3)
        assert len(probe.commands) == k_cmd, "the planner commanded the 8 kg robot"
        errors = [
            s[2] for d in probe.diagnostics for s in d if s[0] == 2 and s[1] == "planner: robot"
        ]
        assert "m=8 kg" in errors[-1] and "m=4 kg" in errors[-1], errors[-1]
        reply = probe.call("/planner/run")
        assert not reply.success and "robot_mismatch" in reply.message and "m=8 kg" in reply.message
    finally:
        assert probe.set_param("sim", "mass", 4.0).successful
        assert probe.call("/sim/reset").success
    k = len(probe.commands)
    probe.wait_for(
        lambda: len(probe.commands) >= k + 3, 20, "commands again after the reset to 4 kg"
    )
    assert probe.call("/planner/run").success
    k = len(probe.apexes)
    assert all(
        abs(a[1] - V0) < 1e-3 and abs(a[2] - Z0) < 1e-3 for a in probe.wait_apexes(k + 3)[k + 1 :]
    )
    assert math.isfinite(probe.commands[-1])


# ------------------------------------------------------------------ the start gate
PLANNER_TOPICS = {
    "/slip/touchdown_angle": Float64,
    "/slip/prediction": Odometry,
    "/slip/behavior": String,
}


@pytest.fixture
def own_domain(monkeypatch):
    """A quiet ROS domain of its own (no sim, no probe): a context in it, and the
    environment processes started from the test inherit."""
    (domain,) = quiet_domain_ids(1, other_than=(int(os.environ["ROS_DOMAIN_ID"]),))
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    with ros_context(domain) as context:
        yield context


def _planner_subscribes_apex(node) -> bool:
    return any(i.node_name == "planner" for i in node.get_subscriptions_info_by_topic("/slip/apex"))


def test_start_gate_subscribes_to_the_apex_once_sim_and_recorder_subscribed(tmp_path, own_domain):
    """wait_for_subscribers 2 (as the launch with the recorder): /slip/apex only once
    /slip/touchdown_angle has 2 subscribers and /slip/prediction, /slip/behavior 1; a
    hidden node's (``ros2 topic echo``) do not count."""
    nodes = [
        rclpy.create_node(name, context=own_domain)
        for name in ("_echo", "fake_sim", "fake_recorder")
    ]
    echo, fake_sim, fake_recorder = nodes
    try:
        for topic, kind in PLANNER_TOPICS.items():
            echo.create_subscription(kind, topic, lambda msg: None, 10)
        command = fake_sim.create_subscription(
            Float64, "/slip/touchdown_angle", lambda msg: None, 10
        )
        proc = Process(tmp_path, "planner", *ros_args(wait_for_subscribers=2))
        try:
            proc.wait_output("[planner]: table ")
            assert proc.popen.poll() is None, proc.output()
            # the planner's publishers matched both, and it did not subscribe
            wait_for(lambda: command.get_publisher_count() == 1, 30, "planner publisher matched")
            time.sleep(2.0)  # the gate polls every 0.05 s and settles 0.2 s
            assert not _planner_subscribes_apex(fake_sim), proc.output()
            assert "start:" not in proc.output()
            for topic, kind in PLANNER_TOPICS.items():
                fake_recorder.create_subscription(kind, topic, lambda msg: None, 10)
            wait_for(
                lambda: _planner_subscribes_apex(fake_sim), 30, "planner subscription to /slip/apex"
            )
            out = proc.output()
            assert "start: subscribers matched" in out and "/slip/touchdown_angle 2 of 2" in out, (
                out
            )
            assert "/slip/prediction 1 of 1" in out and "/slip/behavior 1 of 1" in out, out
        finally:
            code = proc.stop()
        out = proc.output()
        assert code == 0 and "Traceback" not in out, out
    finally:
        for node in nodes:
            node.destroy_node()


def test_start_gate_timeout_warns_and_subscribes_anyway(own_domain):
    from slip_ros.nodes.planner import Planner

    planner = Planner(
        context=own_domain, parameter_overrides=[Parameter("wait_for_subscribers", value=3)]
    )
    observer = rclpy.create_node("gate_observer", context=own_domain)
    warnings = []
    observer.create_subscription(
        DiagnosticArray,
        "/diagnostics",
        lambda m: warnings.extend(
            s for s in m.status if s.name == "planner: start" and s.level == DiagnosticStatus.WARN
        ),
        10,
    )
    observer.create_subscription(Float64, "/slip/touchdown_angle", lambda msg: None, 10)
    executor = SingleThreadedExecutor(context=own_domain)
    executor.add_node(planner)
    executor.add_node(observer)
    try:
        assert planner.get_parameter("wait_for_subscribers").value == 3
        planner._gate.timeout = 1.0  # START_TIMEOUT (30 s) for the test
        started = time.monotonic()
        while not warnings and time.monotonic() - started < 20:
            if time.monotonic() - started < 0.8:
                assert "/slip/apex" not in [s.topic_name for s in planner.subscriptions]
            executor.spin_once(timeout_sec=0.05)
        assert len(warnings) == 1, "no WARN 'planner: start' within 20 s"
        assert time.monotonic() - started >= 1.0
        message = warnings[0].message
        assert "wait_for_subscribers=3" in message and "/slip/touchdown_angle 1 of 3" in message, (
            message
        )
        assert "/slip/prediction 0 of 2" in message, message
        values = {kv.key: kv.value for kv in warnings[0].values}
        assert (values["wait_for_subscribers"], values["/slip/touchdown_angle"]) == ("3", "1"), (
            values
        )
        # once the stance kernel is ready too (loading in a thread while the gate waits)
        while (
            "/slip/apex" not in [s.topic_name for s in planner.subscriptions]
            and time.monotonic() - started < 60
        ):
            executor.spin_once(timeout_sec=0.05)
        assert "/slip/apex" in [s.topic_name for s in planner.subscriptions]
    finally:
        executor.shutdown()
        planner.destroy_node()
        observer.destroy_node()
