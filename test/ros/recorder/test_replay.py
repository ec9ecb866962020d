"""Replay: a bag recorded by the Recorder node (in this process) is republished by the
replay process and received here over real DDS, message for message."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

import pytest
from support.bags import same_payloads
from support.domains import quiet_domain_node
from support.processes import node_command, ros_args, run_node

# the ROS imports below (E402) find their message types through the ament index
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)

from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.duration import Duration  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_msgs.msg import Float64, String  # noqa: E402

from slip_ros.bag import BagReader  # noqa: E402
from slip_ros.nodes.recorder import Recorder  # noqa: E402

pytestmark = pytest.mark.ros

KEEP_ALL = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1)
LATCH = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
STEPS = 200
DT_NS = 5_000_000  # 5 ms of sim time per step: the bag spans 1 s
TYPES = {
    "/clock": Clock,
    "/slip/state": Odometry,
    "/slip/touchdown_angle": Float64,
    "/slip/behavior": String,
}


@pytest.fixture(scope="module")
def ros():
    with quiet_domain_node("replay_test") as node:
        yield node


@pytest.fixture(scope="module")
def bag(ros, tmp_path_factory):
    """Record sim-like traffic with the Recorder node running in this process."""
    path = tmp_path_factory.mktemp("replay") / "recorded"
    recorder = Recorder(
        context=ros.context,
        parameter_overrides=[
            Parameter("output", value=str(path)),
            Parameter("topics", value=list(TYPES)),
        ],
    )
    executor = SingleThreadedExecutor(context=ros.context)
    executor.add_node(recorder)
    spinning = threading.Event()
    spinning.set()

    def spin():
        while spinning.is_set():
            executor.spin_once(timeout_sec=0.05)

    thread = threading.Thread(target=spin)
    thread.start()
    pubs = {
        t: ros.create_publisher(cls, t, LATCH if t == "/slip/behavior" else KEEP_ALL)
        for t, cls in TYPES.items()
    }
    try:
        end = time.monotonic() + 20
        while time.monotonic() < end and not (
            pubs["/clock"].get_subscription_count() >= 2
            and all(p.get_subscription_count() >= 1 for p in pubs.values())
        ):
            time.sleep(0.05)
        t = 10_000_000_000
        sent = 0
        for i in range(STEPS):
            t += DT_NS
            c = Clock()
            c.clock.sec, c.clock.nanosec = divmod(t, 1_000_000_000)
            pubs["/clock"].publish(c)
            o = Odometry()
            o.header.stamp = c.clock
            o.pose.pose.position.x = float(i)
            pubs["/slip/state"].publish(o)
            pubs["/slip/touchdown_angle"].publish(Float64(data=float(i)))
            sent += 3
            if i in (0, STEPS // 2):
                pubs["/slip/behavior"].publish(String(data=f"behaviour {i}"))
                sent += 1
            time.sleep(0.002)  # paced like a simulator (unstamped messages are logged at
            # the recorder's /clock time, which follows with some delay)
        for p in pubs.values():
            assert p.wait_for_all_acked(Duration(seconds=20))
        end = time.monotonic() + 20
        while sum(recorder.received_counts.values()) < sent and time.monotonic() < end:
            time.sleep(0.05)
    finally:
        spinning.clear()
        thread.join()
        executor.remove_node(recorder)
        executor.shutdown()
        for p in pubs.values():
            ros.destroy_publisher(p)
    summary = recorder.close()
    assert recorder.close() is summary  # idempotent
    recorder.destroy_node()
    assert summary.message_count == sent == 3 * STEPS + 2
    return path


class Receiver:
    """Raw subscriptions to every replayed topic; received bytes and wall times."""

    def __init__(self, node, topics, latch_qos=LATCH):
        self.node = node
        self.got = {t: [] for t in topics}
        self.when = {t: [] for t in topics}
        self.subs = []
        for t in topics:
            qos = latch_qos if t == "/slip/behavior" else KEEP_ALL
            self.subs.append(node.create_subscription(TYPES[t], t, self._cb(t), qos, raw=True))

    def _cb(self, topic):
        def cb(data):
            self.got[topic].append(data)
            self.when[topic].append(time.monotonic())

        return cb

    def spin_while(self, proc, timeout=60, after=0.5):
        executor = SingleThreadedExecutor(context=self.node.context)
        executor.add_node(self.node)
        end = time.monotonic() + timeout
        try:
            while proc.poll() is None and time.monotonic() < end:
                executor.spin_once(timeout_sec=0.05)
            stop = time.monotonic() + after
            while time.monotonic() < stop:
                executor.spin_once(timeout_sec=0.05)
        finally:
            executor.remove_node(self.node)
            executor.shutdown()

    def destroy(self):
        for s in self.subs:
            self.node.destroy_subscription(s)


def replay(bag, *args, wait=True):
    return subprocess.Popen(
        node_command("replay", str(bag), *(["--wait-for-subscribers"] if wait else []), *args),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=dict(os.environ),
    )


def replay_received(ros, bag, topics, *args):
    """Replay the bag with args to its end while receiving topics: (Receiver, output)."""
    rx = Receiver(ros, topics)
    proc = replay(bag, *args)
    try:
        rx.spin_while(proc)
        out = proc.communicate(timeout=30)[0]
    finally:
        if proc.poll() is None:
            proc.kill()
        rx.destroy()
    assert proc.returncode == 0, out
    return rx, out


def test_replay_matches_bag_and_timing(ros, bag):
    reader = BagReader(bag)
    rx, out = replay_received(ros, bag, list(TYPES), "--rate", "2")
    for topic in TYPES:
        assert same_payloads(rx.got[topic], [m.data for m in reader.messages([topic])]), topic
    # the recorded /clock is republished (not generated: same count as in the bag)
    assert len(rx.got["/clock"]) == STEPS
    assert "generating /clock" not in out
    # original timing at rate 2: 1 s of bag in 0.5 s
    span = rx.when["/slip/state"][-1] - rx.when["/slip/state"][0]
    bag_span = (STEPS - 1) * DT_NS * 1e-9
    assert bag_span / 2 * 0.9 < span < bag_span / 2 + 0.3, span
    # transient-local, as the behaviour publisher offered it
    assert [q.durability for q in reader.offered_qos("/slip/behavior")] == ["transient_local"]


def test_replay_generates_clock_from_log_times(ros, bag):
    reader = BagReader(bag)
    offset_s = 0.5
    start = reader.start_ns + int(offset_s * 1e9)
    topics = ["/slip/state", "/slip/behavior"]
    rx, out = replay_received(
        ros,
        bag,
        topics + ["/clock"],
        "--topics",
        *topics,
        "--start-offset",
        str(offset_s),
        "--rate",
        "4",
    )
    expected = {t: [m for m in reader.messages([t]) if m.log_time_ns >= start] for t in topics}
    assert 0 < len(expected["/slip/state"]) < STEPS
    for t in topics:
        assert same_payloads(rx.got[t], [m.data for m in expected[t]]), t
    clock = [
        (c.clock.sec * 10**9 + c.clock.nanosec)
        for c in (deserialize_message(d, Clock) for d in rx.got["/clock"])
    ]
    assert clock == sorted(clock) and clock[0] >= start
    assert clock[-1] == reader.end_ns
    # every replayed message's log time was announced on /clock before it
    assert {m.log_time_ns for m in expected["/slip/state"]} <= set(clock)


def test_replay_is_transient_local_for_late_subscribers(ros, bag):
    reader = BagReader(bag)
    behaviours = list(reader.messages(["/slip/behavior"]))
    assert len(behaviours) == 2
    # state messages replayed before the second behaviour goes out
    before = sum(
        1 for m in reader.messages(["/slip/state"]) if m.log_time_ns <= behaviours[1].log_time_ns
    )
    assert before < STEPS - 30
    rx = Receiver(ros, ["/slip/state"])
    # no subscriber on /slip/behavior yet: start after a fixed delay instead of waiting
    # slowly (a pass takes 4 s), so the late subscriber surely matches before the next pass
    proc = replay(
        bag,
        "--topics",
        "/slip/behavior",
        "/slip/state",
        "--loop",
        "--delay",
        "1.5",
        "--rate",
        "0.25",
        wait=False,
    )
    late = None
    try:
        end = time.monotonic() + 30
        executor = SingleThreadedExecutor(context=ros.context)
        executor.add_node(ros)
        while time.monotonic() < end and len(rx.got["/slip/state"]) < STEPS + 20:
            executor.spin_once(timeout_sec=0.05)
            if late is None and len(rx.got["/slip/state"]) > before + 20:
                late = Receiver(ros, ["/slip/behavior"])  # after both behaviours went out
        info = ros.get_publishers_info_by_topic("/slip/behavior")
        deadline = time.monotonic() + 5
        while late is not None and not late.got["/slip/behavior"] and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        executor.remove_node(ros)
        executor.shutdown()
        proc.send_signal(signal.SIGTERM)
        out = proc.communicate(timeout=30)[0]
    finally:
        if proc.poll() is None:
            proc.kill()
        rx.destroy()
        if late is not None:
            late.destroy()
    assert proc.returncode == 0, out
    # looped: more state messages than one pass holds
    assert len(rx.got["/slip/state"]) >= STEPS + 20
    assert [i.qos_profile.durability for i in info] == [DurabilityPolicy.TRANSIENT_LOCAL]
    # joined after both behaviours were published: the first it gets is the latched last one
    latched = [deserialize_message(d, String).data for d in late.got["/slip/behavior"]]
    assert latched and latched[0] == f"behaviour {STEPS // 2}"


def test_replay_errors(ros, tmp_path):
    proc = run_node("replay", str(tmp_path / "no"))
    assert proc.returncode == 2
    assert "no such bag" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    proc = run_node("replay", str(tmp_path), "--rate", "0")
    assert proc.returncode == 2


def test_unknown_ros_argument_is_one_line(bag):
    proc = run_node("replay", str(bag), "--ros-args", "--bogus")
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "--bogus" in proc.stderr, proc.stderr


def test_integer_literals_for_double_parameters(bag):
    """``-p rate:=4 -p delay:=0`` are 4.0 and 0.0: the 1 s bag is replayed in about 0.25 s."""
    t0 = time.monotonic()
    proc = run_node(
        "replay", str(bag), *ros_args(rate=4, delay=0, start_offset=0, clock_frequency=50)
    )
    assert proc.returncode == 0, proc.stderr
    assert "at rate 4.0" in proc.stderr + proc.stdout
    assert time.monotonic() - t0 < 20


@pytest.mark.parametrize("seen_at, matched_at", [(0.15, 0.5), (2.5, 2.6), (None, None)])
def test_discovery_wait_holds_the_first_message_until_matched_and_quiet(
    ros, bag, seen_at, matched_at
):
    """The first message waits for the graph (scripted here): a subscription seen late in
    the delay and matched later still holds it back until everything has been matched and
    quiet for the delay; one seen only after seconds of an empty graph (a participant that
    was up before, discovered at its next announcement) is waited for too; with nobody at
    all, the wait ends DISCOVERY_ANNOUNCEMENT s after the node started.  (A fixed delay
    opened at 0.2 s in every case.)"""
    from slip_ros.nodes.replay import DISCOVERY_ANNOUNCEMENT, Replay

    node = Replay(
        context=ros.context,
        parameter_overrides=[Parameter("bag", value=str(bag)), Parameter("delay", value=0.2)],
    )
    try:
        t0 = time.monotonic()
        nodes, topics = node._discovered()
        assert all(can == 0 for _, can, _ in topics), topics

        def scripted():
            """/slip/state: a subscription from seen_at on, matched from matched_at on."""
            t = time.monotonic() - t0
            seen = seen_at is not None and t >= seen_at
            matched = matched_at is not None and t >= matched_at
            late = {"/slip/state": (int(seen), int(matched))}
            return (
                nodes + ((("late", "/"),) if seen else ()),
                tuple(
                    (name, can + late.get(name, (0, 0))[0], n + late.get(name, (0, 0))[1])
                    for name, can, n in topics
                ),
            )

        node._discovered = scripted
        node._wait_for_discovery()
        waited = time.monotonic() - t0
        if matched_at is None:
            floor = DISCOVERY_ANNOUNCEMENT - (t0 - node._created)
            assert floor - 0.05 <= waited < DISCOVERY_ANNOUNCEMENT + 1.0, (floor, waited)
        else:
            assert matched_at + 0.2 <= waited < matched_at + 1.5, waited
    finally:
        node.destroy_node()


def test_a_subscriber_up_before_the_replay_gets_every_apex_of_a_full_bag(ros, tmp_path):
    """A bag of a whole run (sim, planner, recorder: every topic) replayed, all topics:
    a subscriber that was up before the replay gets every apex, the first too."""
    from nav_msgs.msg import Odometry
    from rclpy.qos import ReliabilityPolicy

    out = tmp_path / "run"
    done = run_node("bringup", *ros_args(max_strides=40, output=out), timeout=180)
    assert done.returncode == 0, done.stdout + done.stderr
    reader = BagReader(out)
    assert len(reader.topics) >= 10, sorted(reader.topics)
    apexes = [m.data for m in reader.messages(["/slip/apex"])]
    assert len(apexes) == 41
    got = []
    sub = ros.create_subscription(
        Odometry,
        "/slip/apex",
        lambda m: got.append(m),
        QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE),
    )
    try:
        proc = replay(out, "--rate", "5", wait=False)
        executor = SingleThreadedExecutor(context=ros.context)
        executor.add_node(ros)
        end = time.monotonic() + 90
        while proc.poll() is None and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        stop = time.monotonic() + 1.0
        while time.monotonic() < stop:
            executor.spin_once(timeout_sec=0.05)
        executor.remove_node(ros)
        executor.shutdown()
        log = proc.communicate(timeout=30)[0]
    finally:
        if proc.poll() is None:
            proc.kill()
        ros.destroy_subscription(sub)
    assert proc.returncode == 0, log
    assert "discovery: " in log, log
    stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in got]
    first = deserialize_message(apexes[0], Odometry).header.stamp
    assert len(got) == len(apexes), (len(got), len(apexes), stamps[:3], log[-2000:])
    assert stamps[0] == first.sec + 1e-9 * first.nanosec
