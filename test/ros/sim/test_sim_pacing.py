"""Lock-step pacing with subscribers in other processes, and the sim's command line.

The sim runs as its own process (``python -m slip_ros.nodes.sim``, as under ``ros2 run``);
this test process is the reliable subscriber in another process.  Lock-step must stay
lossless (every publication sequence number arrives, none skipped) and fast: with the
subscriber the sim must run at least 1/5 of its rate without it (measured in the same
run; Fast DDS's default 3 s heartbeat gave about 1/200)."""

import os
import signal
import subprocess
import sys
import threading
import time
from itertools import pairwise

import pytest
from support.domains import any_domain

pytestmark = pytest.mark.ros
rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from support.messages import KEEP_ALL  # noqa: E402
from support.processes import node_command, run_node  # noqa: E402
from support.ros2cli import run_graph_query  # noqa: E402
from support.waiting import wait_for  # noqa: E402

from slip_ros.nodes.common import SpinThread  # noqa: E402
from slip_ros.nodes.recorder import message_class  # noqa: E402
from slip_ros.topics import TOPICS  # noqa: E402

PACED = ("/clock", "/slip/state", "/slip/leg", "/slip/ground_force", "/slip/markers")
SLOWDOWN = 5.0  # the subscriber may cost at most this factor of strides/s


@pytest.fixture
def ros():
    domain = any_domain(1, 100)
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
    }
    env["ROS_DOMAIN_ID"] = str(domain)
    context = rclpy.Context()
    rclpy.init(args=[], context=context, domain_id=domain)
    node = rclpy.create_node("pacing_probe", context=context)
    ex = SingleThreadedExecutor(context=context)
    ex.add_node(node)
    spin = SpinThread(ex).start()
    procs = []

    def sim(*params):
        args = node_command("sim", "--ros-args", "--log-level", "warn")
        for p in params:
            args += ["-p", p]
        proc = subprocess.Popen(
            args,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,
        )
        procs.append(proc)
        return proc

    yield node, sim, env
    for proc in procs:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    spin.stop()
    node.destroy_node()
    rclpy.try_shutdown(context=context)


class Apexes:
    def __init__(self, node):
        self.lock = threading.Lock()
        self.wall = []
        node.create_subscription(Odometry, "/slip/apex", self._on, KEEP_ALL)

    def _on(self, msg):
        with self.lock:
            self.wall.append(time.monotonic())

    def rate(self, seconds):
        """strides/s over the next ``seconds`` of wall time."""
        with self.lock:
            n0 = len(self.wall)
        time.sleep(seconds)
        with self.lock:
            w = self.wall[n0:]
        return (len(w) - 1) / (w[-1] - w[0]) if len(w) > 1 else 0.0


def test_reliable_subscriber_in_another_process_is_fast_and_lossless(ros):
    node, sim, _ = ros
    apexes = Apexes(node)
    proc = sim("real_time_factor:=0.0", "command_timeout:=0.002")
    wait_for(lambda: len(apexes.wall) >= 5, 30, "the sim's first apexes")
    alone = apexes.rate(1.5)
    seqs = {t: [] for t in PACED}
    lock = threading.Lock()

    def collect(topic):
        def cb(msg, info):
            with lock:
                seqs[topic].append(info["publication_sequence_number"])

        return cb

    subs = [
        node.create_subscription(message_class(TOPICS[t]), t, collect(t), KEEP_ALL, raw=True)
        for t in PACED
    ]
    wait_for(
        lambda: all(s.get_publisher_count() >= 1 for s in subs) and all(seqs.values()),
        15,
        "matching",
    )
    time.sleep(0.3)
    watched = apexes.rate(2.0)
    os.killpg(proc.pid, signal.SIGINT)
    out = proc.communicate(timeout=20)[0]
    time.sleep(0.5)  # what is still in the reader's history
    print(
        f"\nlock-step strides/s: {alone:.1f} alone, {watched:.1f} with a reliable subscriber in "
        f"another process"
    )
    assert watched >= alone / SLOWDOWN, (alone, watched, out)
    with lock:
        for topic, s in seqs.items():
            assert len(s) > 100 or topic == "/slip/markers" and len(s) > 20, (topic, len(s))
            gaps = [(a, b) for a, b in pairwise(s) if b != a + 1]
            assert not gaps, f"{topic}: {len(gaps)} gaps, first {gaps[:3]}"


_STOPPED_READER = """
import sys, time, rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from slip_ros.nodes.recorder import message_class
from slip_ros.topics import TOPICS
rclpy.init()
node = rclpy.create_node("stopped_reader")
qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1, reliability=ReliabilityPolicy.RELIABLE)
topics = ("/clock", "/slip/state", "/slip/leg", "/slip/ground_force", "/slip/markers")
heard = set()
subs = [node.create_subscription(message_class(TOPICS[t]), t, lambda m, t=t: heard.add(t), qos,
                                 raw=True) for t in topics]
while len(heard) < len(topics):          # matched with every paced writer of the sim
    rclpy.spin_once(node, timeout_sec=0.1)
print("ready", flush=True)
while True:
    rclpy.spin_once(node, timeout_sec=0.1)
"""


def test_a_subscriber_that_stops_acknowledging_holds_a_stride_back_boundedly(ros):
    """A reader process frozen by SIGSTOP never acknowledges: each stride waits at most
    the pacing timeout (2 s), the sim goes on and says so on /diagnostics."""
    node, sim, env = ros
    apexes = Apexes(node)
    pacing = []
    node.create_subscription(
        DiagnosticArray,
        "/diagnostics",
        lambda m: pacing.extend(s for s in m.status if s.name == "sim: pacing"),
        KEEP_ALL,
    )
    sim("real_time_factor:=0.0", "command_timeout:=0.002", "state_rate:=1000.0")
    wait_for(lambda: len(apexes.wall) >= 2, 30, "the sim's first apexes")
    reader = subprocess.Popen(
        [sys.executable, "-c", _STOPPED_READER],
        env=env,
        stdout=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        assert reader.stdout.readline().strip() == "ready"  # it has heard every paced topic
        os.killpg(reader.pid, signal.SIGSTOP)
        n0, t0 = len(apexes.wall), time.monotonic()
        wait_for(lambda: len(apexes.wall) >= n0 + 3, 3 * 2.0 + 5.0, "strides with a frozen reader")
        assert time.monotonic() - t0 < 3 * 2.0 + 5.0
        wait_for(lambda: pacing, 10, "the pacing warning on /diagnostics")
        # the topics whose last samples the reader had not acknowledged when it froze
        assert "did not acknowledge" in pacing[0].message, pacing[0].message
        assert any(topic in pacing[0].message for topic in PACED), pacing[0].message
    finally:
        os.killpg(reader.pid, signal.SIGKILL)
        reader.wait()


# -- the command line ---------------------------------------------------------------------
def test_unknown_ros_argument_is_one_line_exit_2(ros):
    _, sim, env = ros
    proc = run_node("sim", "--ros-args", "--bogus", env=env)
    assert proc.returncode == 2, proc
    lines = proc.stderr.strip().splitlines()
    assert (
        len(lines) == 1 and "--bogus" in lines[0] and "Traceback" not in proc.stderr + proc.stdout
    ), proc.stderr


def test_integer_literals_on_the_command_line(ros):
    _, sim, _ = ros
    proc = sim(
        "speed:=2",
        "height:=1",
        "real_time_factor:=0",
        "max_strides:=1",
        "command_timeout:=1",
        "state_rate:=100",
    )
    out = proc.communicate(timeout=60)[0]
    assert proc.returncode == 0, out
    assert "Traceback" not in out


def test_ros2_param_set_integer_literal(ros):
    node, sim, env = ros
    ros2 = os.path.join(os.path.dirname(sys.executable), "ros2")
    if not os.path.exists(ros2):
        pytest.skip("the ros2 CLI is not installed in this venv (see ../shared/ros2cli/README)")
    apexes = Apexes(node)
    sim("command_timeout:=0.05", "state_rate:=20.0", "marker_rate:=0.0")
    wait_for(lambda: apexes.wall, 30, "the sim running")
    out = run_graph_query(
        lambda cmd: subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=60),
        [ros2, "param", "set", "/sim", "speed", "2"],
    )
    assert out.returncode == 0 and "Set parameter successful" in out.stdout, out
    from rclpy.parameter_client import AsyncParameterClient

    client = AsyncParameterClient(node, "sim")
    assert client.wait_for_services(10.0)
    future = client.get_parameters(["speed"])
    wait_for(future.done, 10.0, "get_parameters")
    msg = future.result().values[0]
    assert msg.type == 3 and msg.double_value == 2.0, msg  # PARAMETER_DOUBLE


def test_missing_profile_is_a_warning_and_sets_nothing(tmp_path):
    from slip_ros.nodes.dds_profile import PROFILE_FILE, use_sim_profile

    environ = {}
    message, warning = use_sim_profile(environ, profile=tmp_path / "fastdds_sim.xml")
    assert warning and "missing" in message and environ == {}
    message, warning = use_sim_profile(environ)
    assert not warning and environ["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(PROFILE_FILE)


def test_shipped_profile_loads_without_fast_dds_errors(tmp_path):
    """Fast DDS reads the shipped profile (its discovery settings included) without an
    XML error; a broken copy of it gives one (the check can fail)."""
    from slip_ros.nodes.dds_profile import PROFILE_FILE

    broken = tmp_path / "broken.xml"
    broken.write_text(PROFILE_FILE.read_text().replace("<count>40</count>", "<count>x</count>"))
    code = "import rclpy; rclpy.init(); rclpy.create_node('probe').destroy_node(); print('ok')"
    outs = {}
    for name, path in (("shipped", PROFILE_FILE), ("broken", broken)):
        env = dict(os.environ, FASTRTPS_DEFAULT_PROFILES_FILE=str(path))
        env.pop("FASTDDS_DEFAULT_PROFILES_FILE", None)
        done = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60
        )
        assert done.returncode == 0 and "ok" in done.stdout, done.stderr[-2000:]
        outs[name] = done.stdout + done.stderr
    assert "<count>40</count>" in PROFILE_FILE.read_text()
    assert "XMLPARSER" not in outs["shipped"], outs["shipped"][-2000:]
    assert "XMLPARSER" in outs["broken"]
