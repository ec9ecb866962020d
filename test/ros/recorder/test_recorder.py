"""The recorder node as its own process, fed over real DDS by publishers in this process.

Checked: every published message is in the bag (counts and bytes), latched messages
published before the recorder started are recorded, log times are the header stamps
or the simulation clock, SIGINT / SIGTERM / the stop service give complete indexed
bags, kill -9 leaves a file BagReader recovers, bad parameters are refused.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from support.bags import same_payloads
from support.domains import quiet_domain_node
from support.processes import node_command, ros_args, run_node
from support.stopping import EXIT_GUARD

# the ROS imports below (E402) find their message types through the ament index
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)

from mcap.reader import make_reader  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.duration import Duration  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_msgs.msg import Float64, String  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from slip_ros.bag import BagReader  # noqa: E402

pytestmark = pytest.mark.ros

N = 600  # messages per topic and run
KEEP_ALL = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1)
LATCH = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)


@pytest.fixture(scope="module")
def node():
    with quiet_domain_node("recorder_test_publisher") as n:
        yield n


class Publishers:
    """Publishers like the simulator's: stamped Odometry, /clock, an unstamped Float64 and
    the latched behaviour."""

    def __init__(self, node):
        self.node = node
        self.clock = node.create_publisher(Clock, "/clock", KEEP_ALL)
        self.state = node.create_publisher(Odometry, "/slip/state", KEEP_ALL)
        self.angle = node.create_publisher(Float64, "/slip/touchdown_angle", KEEP_ALL)
        self.behavior = node.create_publisher(String, "/slip/behavior", LATCH)
        self.sent: dict[str, list[bytes]] = {}
        self.clock_times: list[int] = []
        self.warmup = 0  # messages per topic sent only to complete the DDS matching
        self.latched_after: list[int] = []  # ticks published before each latch()
        self.t_ns = 5_000_000_000  # sim time starts at 5 s

    def all(self):
        return [self.clock, self.state, self.angle, self.behavior]

    def send(self, pub, topic, msg):
        data = serialize_message(msg)  # publish the bytes: the test knows them exactly
        pub.publish(data)
        self.sent.setdefault(topic, []).append(data)

    def latch(self, text):
        self.latched_after.append(len(self.clock_times))
        self.send(self.behavior, "/slip/behavior", String(data=text))

    def burst(self, n):
        """n ticks of /clock, /slip/state and /slip/touchdown_angle, 25 ticks at a time a
        2 ms pause apart (about the lock-step sim's rate; unpaced, a loaded machine lost
        samples from the recorder's socket buffer, and this process's writers repair a
        loss only at their 3 s heartbeat, holding the in-order /clock back meanwhile)."""
        for i in range(n):
            if i and i % 25 == 0:
                time.sleep(0.002)
            self.t_ns += 1_000_000
            c = Clock()
            c.clock.sec, c.clock.nanosec = divmod(self.t_ns, 1_000_000_000)
            self.send(self.clock, "/clock", c)
            self.clock_times.append(self.t_ns)
            o = Odometry()
            o.header.stamp = c.clock
            o.header.frame_id = "world"
            o.pose.pose.position.x = i * 0.001
            self.send(self.state, "/slip/state", o)
            self.send(self.angle, "/slip/touchdown_angle", Float64(data=i * 1e-3))
        for p in self.all():
            assert p.wait_for_all_acked(Duration(seconds=20))

    def destroy(self):
        for p in self.all():
            self.node.destroy_publisher(p)


def start_recorder(out: Path, *args, log: Path):
    cmd = node_command("recorder", *args)
    if out is not None:
        cmd += ros_args(output=out)
    return subprocess.Popen(
        cmd, stdout=open(log, "w"), stderr=subprocess.STDOUT, env=dict(os.environ)
    )


def wait_matched(pubs: Publishers, proc, log: Path, timeout=30.0):
    """Until the recorder's subscriptions matched."""
    need = {pubs.clock: 1, pubs.state: 1, pubs.angle: 1, pubs.behavior: 1}
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        assert proc.poll() is None, f"recorder exited early:\n{log.read_text()}"
        if all(p.get_subscription_count() >= k for p, k in need.items()):
            # the publishers see the recorder; acknowledged messages prove the recorder's
            # readers see the publishers too (until then samples arrive late, by repair)
            pubs.burst(5)
            pubs.warmup = 5
            return
        time.sleep(0.05)
    raise AssertionError(f"recorder did not subscribe:\n{log.read_text()}")


def finish(proc, log: Path, sig=None, timeout=60):
    if sig is not None:
        proc.send_signal(sig)
    try:
        rc = proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        proc.kill()
        raise AssertionError(f"recorder did not exit:\n{log.read_text()}") from exc
    return rc


def check_complete_bag(path: Path, pubs: Publishers, others=()):
    mcap = path / f"{path.name}_0.mcap"
    with open(mcap, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None and summary.chunk_indexes
    reader = BagReader(path)
    assert not reader.truncated, reader.reason
    expected = {t: len(v) for t, v in pubs.sent.items()}
    counts = dict(reader.message_counts)
    assert set(counts) - set(expected) <= set(others)
    assert summary.statistics.message_count == sum(counts.values())
    assert {t: counts[t] for t in expected} == expected
    for topic, sent in pubs.sent.items():
        got = [m.data for m in sorted(reader.messages([topic]), key=lambda m: m.sequence)]
        assert same_payloads(got, sent), topic
    # log time: stamped types carry their header stamp ...
    for m in reader.messages(["/slip/state", "/clock"]):
        stamp = reader.decode(m)
        stamp = stamp.header.stamp if m.topic == "/slip/state" else stamp.clock
        assert m.log_time_ns == stamp.sec * 10**9 + stamp.nanosec
    # ... unstamped ones their receive time on the sim clock: the last /clock received
    # before them, i.e. (in order on the wire) the /clock published just before each of
    # them.  Out of order by a few messages either way where the transport delayed one
    # topic (a reliable resend after a loss in the burst, seen on a loaded machine: a
    # run of angles logged up to 9 /clock messages late); the take order never matters.
    angle = sorted(reader.messages(["/slip/touchdown_angle"]), key=lambda m: m.sequence)
    lag = [pubs.clock_times[i] - m.log_time_ns for i, m in enumerate(angle)][pubs.warmup :]
    assert all(-30_000_000 <= d <= 30_000_000 for d in lag), (
        sorted(set(lag))[-5:],
        [(i, d) for i, d in enumerate(lag) if d][:10],
    )
    assert lag.count(0) >= 0.9 * len(lag), [(i, d) for i, d in enumerate(lag) if d][:10]
    qos = reader.offered_qos("/slip/behavior")
    assert [q.durability for q in qos] == ["transient_local"]
    assert all(q.reliability == "reliable" for t in expected for q in reader.offered_qos(t))
    return reader


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_closes_complete_bag(node, tmp_path, sig):
    pubs = Publishers(node)
    pubs.latch("run")  # before the recorder exists: only transient-local gets it
    out, log = tmp_path / "bag", tmp_path / "recorder.log"
    proc = start_recorder(out, log=log)
    try:
        wait_matched(pubs, proc, log)
        pubs.burst(N)
        pubs.latch("jump")
        pubs.burst(N // 2)
        rc = finish(proc, log, sig)
    finally:
        if proc.poll() is None:
            proc.kill()
        pubs.destroy()
    assert rc == 0, log.read_text()
    reader = check_complete_bag(out, pubs)
    behaviours = list(reader.messages(["/slip/behavior"]))
    assert [reader.decode(m).data for m in behaviours] == ["run", "jump"]
    # "run" (latched) came when the recorder matched, before the warm-up ticks ended;
    # "jump" right after the tick published before it (or the next one)
    run, jump = (m.log_time_ns for m in behaviours)
    k = pubs.latched_after[1]
    assert run <= pubs.clock_times[pubs.warmup] and jump in pubs.clock_times[k - 1 : k + 1]
    assert reader.message_count == 3 * (pubs.warmup + N + N // 2) + 2
    assert "closed bag" in log.read_text()


def test_latched_message_before_the_first_clock_is_logged_at_it(node, tmp_path):
    """The latched behaviour reaches the recorder before any /clock (sim time unknown):
    it is held and logged at the first /clock, so the bag starts at the first sim time
    (5 s here), not at 0."""
    from slip_ros.bag.metadata import read_metadata

    pubs = Publishers(node)
    pubs.latch("run")
    out, log = tmp_path / "latched", tmp_path / "recorder.log"
    proc = start_recorder(out, log=log)
    try:
        end = time.monotonic() + 30
        while not all(p.get_subscription_count() for p in pubs.all()):
            assert proc.poll() is None and time.monotonic() < end, log.read_text()
            time.sleep(0.05)
        assert pubs.behavior.wait_for_all_acked(Duration(seconds=20))  # received: no /clock yet
        time.sleep(0.5)  # and taken
        pubs.burst(N)
        rc = finish(proc, log, signal.SIGINT)
    finally:
        if proc.poll() is None:
            proc.kill()
        pubs.destroy()
    assert rc == 0, log.read_text()
    reader = BagReader(out)
    [run] = list(reader.messages(["/slip/behavior"]))
    assert run.log_time_ns == pubs.clock_times[0]
    meta = read_metadata(out)
    assert meta["starting_time"]["nanoseconds_since_epoch"] == pubs.clock_times[0]
    assert meta["duration"]["nanoseconds"] == pubs.clock_times[-1] - pubs.clock_times[0]
    assert not any(recording(out)["missed_at_start"].values()), recording(out)


def test_stop_service_and_cli_topics_all(node, tmp_path):
    """``slip-ros recorder --topics all``: a topic unknown to slip_ros appears later and is
    recorded; /recorder/stop closes the bag and the process ends by itself."""
    from slip_ros.cli import SUBCOMMANDS

    assert SUBCOMMANDS["recorder"][0] == "slip_ros.nodes.recorder"
    pubs = Publishers(node)
    out, log = tmp_path / "all", tmp_path / "recorder.log"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "slip_ros.cli",
            "recorder",
            "-o",
            str(out),
            "--topics",
            "all",
            "--chunk-size",
            "8192",
        ],
        stdout=open(log, "w"),
        stderr=subprocess.STDOUT,
        env=dict(os.environ),
    )
    client = node.create_client(Trigger, "/recorder/stop")
    extra = node.create_publisher(String, "/test/extra", KEEP_ALL)
    try:
        pubs.latch("shuttle")
        wait_matched(pubs, proc, log)
        end = time.monotonic() + 20
        while extra.get_subscription_count() < 1 and time.monotonic() < end:
            time.sleep(0.05)
        assert extra.get_subscription_count() == 1, log.read_text()
        pubs.burst(N)
        for i in range(50):
            pubs.send(extra, "/test/extra", String(data=f"extra {i}"))
        assert extra.wait_for_all_acked(Duration(seconds=20))
        assert client.wait_for_service(timeout_sec=10)
        future = client.call_async(Trigger.Request())
        _spin_until(node, future, 30)
        response = future.result()
        rc = finish(proc, log)
    finally:
        if proc.poll() is None:
            proc.kill()
        node.destroy_client(client)
        node.destroy_publisher(extra)
        pubs.destroy()
    assert response.success, response.message
    assert str(out) in response.message and "messages" in response.message
    assert rc == 0, log.read_text()
    # "all" also takes the nodes' logs and parameter events, as ros2 bag record -a
    reader = check_complete_bag(out, pubs, others=("/rosout", "/parameter_events"))
    assert reader.topics["/test/extra"].type == "std_msgs/msg/String"


def test_best_effort_publisher_is_recorded_after_resubscribing(node, tmp_path):
    """A best-effort publisher appearing after the recorder subscribed reliable: the
    incompatible-QoS event reaches the recorder (its intake waits on the QoS events), it
    re-subscribes best effort and records what that publisher sends."""
    from rclpy.qos import ReliabilityPolicy

    out, log = tmp_path / "be", tmp_path / "recorder.log"
    proc = start_recorder(out, "--topics", "/slip/state", log=log)
    best_effort = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
    pub = None
    try:
        end = time.monotonic() + 30
        while not node.get_subscriptions_info_by_topic("/slip/state"):
            assert proc.poll() is None and time.monotonic() < end, log.read_text()
            time.sleep(0.05)
        pub = node.create_publisher(Odometry, "/slip/state", best_effort)
        while pub.get_subscription_count() < 1:  # matches only once re-subscribed
            assert proc.poll() is None and time.monotonic() < end, log.read_text()
            time.sleep(0.05)
        time.sleep(0.5)  # the reader's side of the match
        for i in range(100):
            o = Odometry()
            o.header.stamp.sec, o.header.stamp.nanosec = 1, i * 1000
            pub.publish(o)
            time.sleep(0.005)
        time.sleep(0.5)
        rc = finish(proc, log, signal.SIGINT)
    finally:
        if proc.poll() is None:
            proc.kill()
        if pub is not None:
            node.destroy_publisher(pub)
    text = log.read_text()
    assert rc == 0, text
    assert "incompatible" in text and "re-subscribing" in text, text
    reader = BagReader(out)
    assert reader.message_counts.get("/slip/state", 0) >= 90, (reader.message_counts, text)
    assert [q.reliability for q in reader.offered_qos("/slip/state")] == ["best_effort"]


def test_destroyed_recorder_leaves_no_reader_behind(node, tmp_path):
    """A Recorder destroyed in a process that goes on (the bringup, the benchmark) takes
    its subscriptions out of the graph: a reader left matched would never acknowledge,
    and a lock-stepped publisher would wait on it."""
    from rclpy.parameter import Parameter

    from slip_ros.nodes.recorder import Recorder

    def readers():
        return [
            i
            for i in node.get_subscriptions_info_by_topic("/slip/state")
            if i.node_name == "recorder"
        ]

    recorder = Recorder(
        context=node.context, parameter_overrides=[Parameter("output", value=str(tmp_path / "bag"))]
    )
    end = time.monotonic() + 10
    while not readers() and time.monotonic() < end:
        time.sleep(0.05)
    assert readers()
    recorder.destroy_node()
    end = time.monotonic() + 10
    while readers() and time.monotonic() < end:
        time.sleep(0.05)
    assert not readers()


def _spin_until(node, future, timeout):
    from rclpy.executors import SingleThreadedExecutor

    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        executor.spin_until_future_complete(future, timeout_sec=timeout)
    finally:
        executor.remove_node(node)
        executor.shutdown()
    assert future.done(), "no answer from /recorder/stop"


def test_kill9_leaves_recoverable_bag(node, tmp_path):
    pubs = Publishers(node)
    out, log = tmp_path / "killed", tmp_path / "recorder.log"
    proc = start_recorder(out, "--chunk-size", "4096", log=log)
    mcap = out / "killed_0.mcap"
    try:
        wait_matched(pubs, proc, log)
        pubs.burst(N)
        # let the recorder write what it received (file size stops changing)
        size, end = -1, time.monotonic() + 20
        while time.monotonic() < end:
            time.sleep(0.5)
            if mcap.stat().st_size == size:
                break
            size = mcap.stat().st_size
        rc = finish(proc, log, signal.SIGKILL)
    finally:
        if proc.poll() is None:
            proc.kill()
        pubs.destroy()
    assert rc == -signal.SIGKILL
    assert not (out / "metadata.yaml").exists()
    reader = BagReader(out)
    assert reader.truncated and "no summary/footer" in reader.reason
    total = sum(len(v) for v in pubs.sent.values())
    # everything but the chunk being filled survives: 4 KiB hold at most ~100 of these
    # messages (a Float64 record takes ~40 bytes, an Odometry ~760); the payload check
    # below makes sure what is missing is only the tail of each topic
    assert total - 100 <= reader.message_count <= total, (
        reader.message_counts,
        {t: len(v) for t, v in pubs.sent.items()},
        log.read_text(),
    )
    for topic, sent in pubs.sent.items():
        got = [m.data for m in sorted(reader.messages([topic]), key=lambda m: m.sequence)]
        assert same_payloads(got, sent[: len(got)]), topic


@pytest.mark.parametrize(
    "args, message",
    [
        (["--ros-args", "-p", "compression:=gzip"], "compression 'gzip'"),
        (["--ros-args", "-p", "topics:=[slip//state]"], "'slip//state' is not a topic name"),
        (["--ros-args", "-p", "chunk_size:=10"], "chunk_size"),
        (["--ros-args", "-p", "clock:=gps"], "clock 'gps' is not one of"),
    ],
    ids=["compression", "invalid-topic", "chunk-size", "clock"],
)
def test_bad_parameters_are_refused(node, tmp_path, args, message):
    out = tmp_path / "never"
    proc = run_node("recorder", "-o", str(out), *args)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr
    assert not out.exists()


def test_unknown_ros_argument_is_one_line(tmp_path):
    proc = run_node("recorder", "-o", str(tmp_path / "never"), "--ros-args", "--bogus")
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "--bogus" in proc.stderr, proc.stderr
    assert not (tmp_path / "never").exists()


def test_integer_literal_for_a_double_parameter(node, tmp_path):
    """``-p discovery_period:=1`` is 1.0 s, not a type error."""
    out, log = tmp_path / "int", tmp_path / "recorder.log"
    proc = subprocess.Popen(
        node_command("recorder", *ros_args(output=out, discovery_period=1)),
        stdout=open(log, "w"),
        stderr=subprocess.STDOUT,
        env=dict(os.environ),
    )
    try:
        end = time.monotonic() + 30
        while "recording" not in log.read_text():
            assert proc.poll() is None and time.monotonic() < end, log.read_text()
            time.sleep(0.05)
        assert finish(proc, log, signal.SIGINT) == 0, log.read_text()
    finally:
        if proc.poll() is None:
            proc.kill()
    assert (out / "metadata.yaml").exists()


def test_existing_output_is_not_overwritten(node, tmp_path):
    out = tmp_path / "exists"
    out.mkdir()
    (out / "keep.txt").write_text("precious")
    proc = run_node("recorder", "-o", str(out))
    assert proc.returncode == 2
    assert "already exists" in proc.stderr
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]


def test_default_output_name(tmp_path, monkeypatch):
    import re

    from slip_ros.nodes.recorder import default_output

    monkeypatch.chdir(tmp_path)
    path = default_output()
    assert path.parent == tmp_path
    assert re.fullmatch(r"slip_\d{4}_\d{2}_\d{2}-\d{2}_\d{2}_\d{2}", path.name)
    assert abs(time.mktime(time.strptime(path.name, "slip_%Y_%m_%d-%H_%M_%S")) - time.time()) < 5


# -- sim and recorder as separate processes -------------------------------------------
BEST_EFFORT = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)


def start_sim(log: Path, command_timeout=0.02, wait_for_subscribers=0):
    """The sim in lock-step, as fast as possible (no planner: each apex waits
    command_timeout s of wall time for a command, then takes the fallback angle);
    wait_for_subscribers: its start gate on /slip/apex."""
    cmd = node_command(
        "sim",
        *ros_args(
            real_time_factor=0.0,
            command_timeout=command_timeout,
            wait_for_subscribers=wait_for_subscribers,
        ),
    )
    return subprocess.Popen(
        cmd,
        stdout=open(log, "w"),
        stderr=subprocess.STDOUT,
        env=dict(os.environ),
        start_new_session=True,
    )


class SimTime:
    """The sim time seen on /clock, best effort (a best-effort reader is never waited for)."""

    def __init__(self, node):
        self.node = node
        self.values: list[int] = []
        self.sub = node.create_subscription(Clock, "/clock", self._on_clock, BEST_EFFORT)

    def _on_clock(self, msg):
        self.values.append(msg.clock.sec * 10**9 + msg.clock.nanosec)

    def wait(self, until, procs, logs, timeout=60.0):
        """Spin until ``until(values)``."""
        from rclpy.executors import SingleThreadedExecutor

        executor = SingleThreadedExecutor(context=self.node.context)
        executor.add_node(self.node)
        end = time.monotonic() + timeout
        try:
            while not until(self.values):
                for p, log in zip(procs, logs, strict=True):
                    assert p.poll() is None, log.read_text()
                assert time.monotonic() < end, (self.values[-1:], [log.read_text() for log in logs])
                executor.spin_once(timeout_sec=0.05)
        finally:
            executor.remove_node(self.node)
            executor.shutdown()

    def destroy(self):
        self.node.destroy_subscription(self.sub)


def stop(proc, log: Path, timeout=60):
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        os.killpg(proc.pid, signal.SIGKILL)
        raise AssertionError(f"{proc.args[2]} did not exit on SIGINT:\n{log.read_text()}") from exc


def recorder_subscribed(node, topic: str) -> bool:
    return any(i.node_name == "recorder" for i in node.get_subscriptions_info_by_topic(topic))


def recording(path: Path) -> dict:
    import json

    from slip_ros.bag.metadata import read_metadata
    from slip_ros.nodes.recorder import RECORDING_KEY

    return json.loads(read_metadata(path)["custom_data"][RECORDING_KEY])


def test_recorder_started_mid_run(node, tmp_path):
    """The sim runs first (sim time well past 0), then the recorder starts: the latched
    behaviour (published before both) is logged at the first /clock the recorder took,
    the bag's starting_time and duration are those of the recorded /clock range, what
    the sim published before the recorder matched is reported missing at the start
    (the first sequence number tells), and a replay of the bag does not sleep through
    the sim time before the recording."""
    from slip_ros.bag.metadata import read_metadata

    behavior = node.create_publisher(String, "/slip/behavior", LATCH)
    behavior.publish(String(data="run"))
    sim_log, rec_log = tmp_path / "sim.log", tmp_path / "recorder.log"
    out = tmp_path / "mid"
    clock = SimTime(node)
    sim = start_sim(sim_log)
    rec = None
    try:
        clock.wait(lambda v: v and v[-1] >= 20 * 10**9, [sim], [sim_log])
        started_at = clock.values[-1]
        rec = subprocess.Popen(
            node_command("recorder", *ros_args(output=out)),
            stdout=open(rec_log, "w"),
            stderr=subprocess.STDOUT,
            env=dict(os.environ),
            start_new_session=True,
        )
        end = time.monotonic() + 30
        while not (
            recorder_subscribed(node, "/clock")
            and behavior.get_subscription_count()
            and "recording" in rec_log.read_text()
        ):
            assert rec.poll() is None and time.monotonic() < end, rec_log.read_text()
            time.sleep(0.05)
        assert behavior.wait_for_all_acked(Duration(seconds=20))  # the recorder has it
        # the recorder's own word that it took the sim's /clock and /slip/state (its
        # "published before the recorder matched" line comes with the first message of
        # each); the graph shows its subscription before the match with the sim's writers
        end = time.monotonic() + 60

        def took(topic: str) -> bool:
            return any(
                f"{topic}: " in line and "published before the recorder matched" in line
                for line in rec_log.read_text().splitlines()
            )

        while not (took("/clock") and took("/slip/state")):
            assert rec.poll() is None and sim.poll() is None, rec_log.read_text()
            assert time.monotonic() < end, rec_log.read_text()
            time.sleep(0.05)
        # then a few strides recorded (0.31 s of sim time each)
        mark = len(clock.values)
        clock.wait(
            lambda v: v[-1] >= v[mark - 1] + 2 * 10**9, [sim, rec], [sim_log, rec_log], timeout=120
        )
        assert stop(rec, rec_log) == 0, rec_log.read_text()
    finally:
        if rec is not None and rec.poll() is None:
            stop(rec, rec_log)
        stop(sim, sim_log)
        clock.destroy()
        node.destroy_publisher(behavior)
    reader = BagReader(out)
    meta = read_metadata(out)
    clocks = sorted(reader.messages(["/clock"]), key=lambda m: m.log_time_ns)
    first, last = clocks[0].log_time_ns, clocks[-1].log_time_ns
    assert first >= started_at and last > first, (first, last, started_at)
    start = meta["starting_time"]["nanoseconds_since_epoch"]
    duration = meta["duration"]["nanoseconds"]
    # stamped messages received before the first /clock are stamped at most a stride earlier
    assert first - 0.5e9 <= start <= first, (start, first)
    assert last - first <= duration <= last - first + 0.5e9, (duration, last - first)
    [run] = [m for m in reader.messages(["/slip/behavior"])]
    assert reader.decode(run).data == "run" and run.log_time_ns == first
    # missing at the start: the sequence numbers before the first recorded one
    missed = recording(out)["missed_at_start"]
    for topic in ("/clock", "/slip/state"):
        seqs = sorted(m.sequence for m in reader.messages([topic]))
        assert seqs[0] > 1 and missed[topic] == seqs[0] - 1, (topic, seqs[:3], missed)
        assert seqs == list(range(seqs[0], seqs[0] + len(seqs))), topic  # none lost after
    assert missed["/slip/behavior"] == 0
    text = rec_log.read_text()
    assert f"/clock: {missed['/clock']} message(s) published before the recorder matched" in text
    # replay: no sleep through the sim time before the recording (20 s and more); timed
    # to its "published N message(s)" line, the end of its work.  Its exit follows at once:
    # a process that outlives its work by EXIT_GUARD s hangs, and fails the test.
    t0 = time.monotonic()
    log = tmp_path / "replay.log"
    with open(log, "w") as f:
        proc = subprocess.Popen(
            node_command("replay", str(out), "--delay", "0"),
            stdout=f,
            stderr=subprocess.STDOUT,
            env=dict(os.environ),
            start_new_session=True,
        )
    code = None
    recorded = (last - first) * 1e-9  # s of sim time: replayed in as many s of wall time
    guard = recorded + 60.0  # the recorder may take seconds to match: the bag is that long
    try:
        while "published " not in log.read_text():
            assert proc.poll() is None, log.read_text()
            assert time.monotonic() - t0 < guard, (
                f"the replay of {recorded:.1f} s did not finish within {guard:.0f} s: "
                f"{log.read_text()}"
            )
            time.sleep(0.05)
        took = time.monotonic() - t0
        try:
            code = proc.wait(EXIT_GUARD)
        except subprocess.TimeoutExpired:
            raise AssertionError(
                f"the replay hung in its exit after its work ({log.read_text()[-300:]})"
            ) from None
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)
    assert code == 0, log.read_text()
    assert "Traceback" not in log.read_text()
    assert took < recorded + 8.0, (took, recorded)


def test_sim_restart_while_recording(node, tmp_path):
    """A sim restarted during a recording sends /clock back to 0: the recorder warns once
    (log, /diagnostics "recorder: clock", metadata), records on, and each run keeps its
    sim times."""
    rec_log = tmp_path / "recorder.log"
    out = tmp_path / "restart"
    rec = start_recorder(out, log=rec_log)
    clock = SimTime(node)
    sims = []
    try:
        end = time.monotonic() + 30
        while not (
            recorder_subscribed(node, "/slip/state") and recorder_subscribed(node, "/clock")
        ):
            assert rec.poll() is None and time.monotonic() < end, rec_log.read_text()
            time.sleep(0.05)
        # the first run long enough (0.25 s of wall time per apex) for the recorder to match it
        log = tmp_path / "sim0.log"
        sims.append((start_sim(log, command_timeout=0.25, wait_for_subscribers=1), log))
        clock.wait(lambda v: v and v[-1] >= 3 * 10**9, [sims[-1][0]], [log], timeout=120)
        assert stop(*sims[-1]) == 0, log.read_text()
        # the second run slower (1 s per apex) so that the recorder has matched it before
        # its sim time passes the first run's
        log = tmp_path / "sim1.log"
        mark = len(clock.values)
        sims.append(
            (start_sim(log, command_timeout=1.0, wait_for_subscribers=1), log)
        )  # the recorder
        clock.wait(lambda v: len(v) > mark + 100, [sims[-1][0]], [log], timeout=120)
        assert stop(*sims[-1]) == 0, log.read_text()
        assert finish(rec, rec_log, signal.SIGINT) == 0, rec_log.read_text()
    finally:
        if rec.poll() is None:
            rec.kill()
        for p, log in sims:
            if p.poll() is None:
                stop(p, log)
        clock.destroy()
    text = rec_log.read_text()
    assert text.count("/clock went back from") == 1, text
    restarts = recording(out)["clock_restarts"]
    assert len(restarts) == 1 and restarts[0][1] < 3 * 10**9 <= restarts[0][0], restarts
    reader = BagReader(out)
    # the /clock log times in order of publication: two runs, each monotonic, the second
    # starting where the restart says
    clocks = [
        m.log_time_ns for m in sorted(reader.messages(["/clock"]), key=lambda m: m.publish_time_ns)
    ]
    drops = [i for i in range(1, len(clocks)) if clocks[i] < clocks[i - 1]]
    assert len(drops) == 1, drops
    k = drops[0]
    assert [clocks[k - 1], clocks[k]] == restarts[0]
    assert clocks[:k] == sorted(clocks[:k]) and clocks[k:] == sorted(clocks[k:])
    warned = [
        s
        for m in reader.messages(["/diagnostics"])
        for s in reader.decode(m).status
        if s.name == "recorder: clock"
    ]
    assert len(warned) == 1 and "went back" in warned[0].message, warned
