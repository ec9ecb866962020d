"""Namespaces separate robots: two robots in one ROS domain under /robot1 and /robot2.

Every topic and service of a node moves with its namespace (slip_ros.topics); without
one the names are today's.  Driven as a user does: `ros2 launch slip_ros slip.launch.py
namespace:=/robotN` twice (lock-step, recorded), `ros2 service call
/robot1/planner/jump`, Ctrl-C, `ros2 run slip_ros analyze` of each bag; a second
`ros2 run slip_ros sim` in the same namespace is warned about.  The bags are read with
the independent mcap readers (support.bags.check_bag).
"""

import ast
import json
import threading
import time

import pytest
from support.bags import LOSS, check_bag
from support.domains import quiet_domain_node
from support.ros2cli import ANSWER

from slip_ros.topics import (
    SERVICES,
    TOPICS,
    in_namespace,
    relative,
    robot_namespaces,
    split_namespace,
)

pytestmark = pytest.mark.ros

LAUNCH = "ros2 launch slip_ros slip.launch.py"
ROBOTS = ("/robot1", "/robot2")


# --- names ---------------------------------------------------------------------------------
def test_names_split_and_join():
    assert relative("/slip/apex") == "slip/apex" and relative("/planner/jump") == "planner/jump"
    for name in (*TOPICS, *SERVICES):
        assert split_namespace(name) == ("/", name)
        assert split_namespace(in_namespace(name, "/a/robot1")) == ("/a/robot1", name)
    assert split_namespace("/rosout") is None and split_namespace("/robot1/rosout") is None
    assert robot_namespaces(
        ["/robot2/slip/apex", "/robot1/clock", "/robot1/slip/state", "/diagnostics", "/rosout"]
    ) == ["/robot1", "/robot2"]
    with pytest.raises(ValueError, match="not a slip_ros topic"):
        relative("/slip/nothing")


@pytest.fixture(scope="module")
def ros_node():
    pytest.importorskip("rclpy")
    with quiet_domain_node("namespaces_probe") as node:
        yield node


def _names(node) -> tuple[set, set, set]:
    """(published, subscribed, served) names of a node, as resolved by rcl."""
    pubs = {p.topic_name for p in node.publishers}
    subs = {s.topic_name for s in node.subscriptions}
    srvs = {node.resolve_service_name(s.srv_name) for s in node.services}
    return pubs, subs, srvs


@pytest.mark.parametrize("namespace", ["/", "/robot1"])
def test_nodes_names_in_a_namespace(ros_node, tmp_path, namespace):
    """Sim, planner and recorder: with no namespace exactly today's names; in /robot1
    the same names under /robot1 (sim time included), the start gates on those."""
    from rclpy.parameter import Parameter

    from slip_ros.nodes.planner import Planner
    from slip_ros.nodes.recorder import Recorder
    from slip_ros.nodes.sim import SlipSim

    ctx = ros_node.context

    def ns(name):
        return in_namespace(name, namespace)

    sim = SlipSim(
        context=ctx,
        namespace=namespace,
        parameter_overrides=[Parameter("wait_for_subscribers", value=1)],
    )
    planner = Planner(context=ctx, namespace=namespace)
    recorder = Recorder(
        context=ctx,
        namespace=namespace,
        parameter_overrides=[Parameter("output", value=str(tmp_path / "bag"))],
    )
    try:
        pubs, subs, srvs = _names(sim)
        assert {
            ns(t)
            for t in (
                "/clock",
                "/slip/apex",
                "/slip/state",
                "/slip/touchdown",
                "/slip/liftoff",
                "/slip/leg",
                "/slip/ground_force",
                "/slip/markers",
                "/slip/robot",
                "/slip/terrain",
                "/diagnostics",
                "/slip/apex_true",
            )
        } <= pubs, pubs
        assert {ns("/slip/touchdown_angle"), ns("/slip/leg_command"), ns("/sim/push")} <= subs
        assert ns("/sim/reset") in srvs
        assert [p.topic_name for p in sim._gate.wanted] == [ns("/slip/apex")]
        pubs, subs, srvs = _names(planner)
        assert {
            ns(t)
            for t in (
                "/slip/touchdown_angle",
                "/slip/leg_command",
                "/slip/prediction",
                "/slip/behavior",
                "/diagnostics",
            )
        } <= pubs, pubs
        assert {
            ns("/slip/robot"),
            ns("/slip/terrain"),
            ns("/slip/liftoff"),
            ns("/slip/apex"),
        } <= subs, subs
        assert {ns(f"/planner/{b}") for b in ("run", "jump", "reverse", "hold_energy")} <= srvs
        assert set(recorder.topics) | recorder.pending == {ns(t) for t in TOPICS}
        assert ns("/recorder/stop") in _names(recorder)[2]
        # every name of the three is a table name in the namespace (nothing left global
        # but the ROS infrastructure: parameters, /rosout, type descriptions)
        for node in (sim, planner, recorder):
            for name in set.union(*_names(node)):
                split = split_namespace(name)
                assert split is None or split[0] == namespace, (node.get_name(), name)
                if split is None:
                    assert (
                        name in ("/rosout", "/parameter_events")
                        or "/_" in name
                        or name.rsplit("/", 1)[-1]
                        in (
                            "describe_parameters",
                            "get_parameters",
                            "get_parameter_types",
                            "list_parameters",
                            "set_parameters",
                            "set_parameters_atomically",
                            "get_type_description",
                        )
                    ), name
    finally:
        for node in (recorder, planner, sim):
            node.destroy_node()


def test_sim_time_in_a_namespace_needs_the_clock_remapped(ros_node):
    """use_sim_time in /robot1 without -r /clock:=/robot1/clock is said; with it, not."""
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from slip_ros.nodes.namespaces import clock_remap_problem

    sim_time = [Parameter("use_sim_time", value=True)]
    plain = Node("p1", context=ros_node.context, namespace="/robot1", parameter_overrides=sim_time)
    remapped = Node(
        "p2",
        context=ros_node.context,
        namespace="/robot1",
        parameter_overrides=sim_time,
        cli_args=["--ros-args", "-r", "/clock:=/robot1/clock"],
    )
    root = Node("p3", context=ros_node.context, parameter_overrides=sim_time)
    try:
        problem = clock_remap_problem(plain)
        assert problem and "-r /clock:=/robot1/clock" in problem, problem
        assert clock_remap_problem(remapped) is None and clock_remap_problem(root) is None
    finally:
        for node in (plain, remapped, root):
            node.destroy_node()


# --- two robots in one domain, as a user runs them -----------------------------------------
class Watch:
    """A hidden node (not counted by the start gates) on the CLI's domain: apexes and
    behaviours of each robot as they come."""

    def __init__(self, domain: int, robots):
        import rclpy
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import String

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("_namespaces_watch", context=self.context)
        self.cv = threading.Condition()
        self.apexes = {r: 0 for r in robots}
        self.behaviors = {r: [] for r in robots}
        latched = QoSProfile(
            depth=10,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        for r in robots:
            self.node.create_subscription(
                Odometry, f"{r}/slip/apex", lambda m, r=r: self._on(self.apexes, r, 1), 1000
            )
            self.node.create_subscription(
                String,
                f"{r}/slip/behavior",
                lambda m, r=r: self._on(self.behaviors, r, m.data),
                latched,
            )
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _on(self, table, robot, value):
        with self.cv:
            if isinstance(table[robot], list):
                table[robot].append(value)
            else:
                table[robot] += value
            self.cv.notify_all()

    def wait(self, predicate, timeout: float, what: str, logs=()):
        with self.cv:
            if not self.cv.wait_for(predicate, timeout):
                tails = "\n".join(p.output()[-2000:] for p in logs)
                raise AssertionError(
                    f"{what} not within {timeout} s (apexes {self.apexes}, "
                    f"behaviours {self.behaviors})\n{tails}"
                )

    def close(self):
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def _call(cli, service: str) -> tuple[bool, str]:
    done = cli.run(f"ros2 service call {service} std_srvs/srv/Trigger", timeout=40)
    match = ANSWER.search(done.stdout)
    assert done.returncode == 0 and match, (
        f"{service}: no answer ({done.returncode}):\n{done.stdout}"
    )
    return match.group(1) == "True", ast.literal_eval(match.group(2))


def _behaviours(bag, namespace) -> list[tuple[str, float]]:
    """(behaviour, wall time of its publication s) of the bag's NAMESPACE/slip/behavior."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = []
    with open(next(bag.glob("*.mcap")), "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        topic = f"{namespace}/slip/behavior"
        for _, _, message, msg in reader.iter_decoded_messages(topics=[topic]):
            out.append((msg.data, message.publish_time * 1e-9))
    return out


def _stop(launch) -> str:
    code = launch.stop(timeout=30)
    out = launch.output()
    assert code == 0 and not launch.killed, f"{launch.command}: exit {code}\n{out[-4000:]}"
    assert "Traceback" not in out and "process has died" not in out, out[-4000:]
    return out


class TwoRobots:
    def __init__(self, cli, bags, asked, outs):
        self.cli, self.bags, self.asked, self.outs = cli, bags, asked, outs


@pytest.fixture(scope="module")
def two_robots(ros_cli, tmp_path_factory):
    """`ros2 launch ... namespace:=/robot1` and `namespace:=/robot2`, lock-step (max_strides
    5000 as a bound), each recorded; `ros2 service call /robot1/planner/jump`, and once
    robot1 jumped and ran again, `/robot2/planner/jump`; then Ctrl-C to both."""
    cli = ros_cli
    tmp = tmp_path_factory.mktemp("two_robots")
    bags = {r: tmp / f"bag{r[-1]}" for r in ROBOTS}
    launches = {
        r: cli.start(
            f"{LAUNCH} namespace:={r} output:={bags[r]} real_time_factor:=0.0 max_strides:=5000",
            f"launch{r[-1]}",
        )
        for r in ROBOTS
    }
    watch = Watch(cli.domain, ROBOTS)
    logs = list(launches.values())
    asked = {}
    try:
        watch.wait(
            lambda: all(n >= 5 for n in watch.apexes.values()), 120, "5 apexes of each robot", logs
        )
        for robot in ROBOTS:  # robot1 first; robot2 once robot1 jumped
            assert "jump" not in watch.behaviors[robot], watch.behaviors
            asked[robot] = time.time()
            ok, message = _call(cli, f"{robot}/planner/jump")
            assert ok, message
            n = watch.apexes[robot]
            watch.wait(
                lambda robot=robot, n=n: (
                    "jump" in watch.behaviors[robot]
                    and watch.behaviors[robot][-1] == "run"
                    and watch.apexes[robot] >= n + 10
                ),
                90,
                f"{robot}: the jump and back to run",
                logs,
            )
        for launch in launches.values():
            assert launch.alive(), launch.output()[-3000:]
    finally:
        watch.close()
        outs = {r: _stop(launches[r]) for r in ROBOTS}
    return TwoRobots(cli, bags, asked, outs)


def test_two_robots_each_jumps_on_its_own_call(two_robots):
    """No fault, lossless bags with nothing of the other robot, one jump each: robot1's
    after its call and before robot2 was asked, robot2's after its call; no
    second-publisher warning (the namespaces differ)."""
    bags, asked = two_robots.bags, two_robots.asked
    for out in two_robots.outs.values():
        assert "closed bag" in out and not LOSS.search(out), out[-4000:]
        assert "publishers of" not in out, out[-4000:]  # no second sim warned about
        assert "[ERROR]" not in out, out[-4000:]
    for robot in ROBOTS:
        counts, report = check_bag(bags[robot], state_rate=200.0, namespace=robot)
        assert set(counts) <= {in_namespace(t, robot) for t in TOPICS}, counts
        assert counts[f"{robot}/slip/touchdown_angle"] >= counts[f"{robot}/slip/apex"] - 1, counts
        assert not {t: n for t, n in report["missed_at_start"].items() if n}, report
        said = _behaviours(bags[robot], robot)
        jumps = [t for b, t in said if b == "jump"]
        assert len(jumps) == 1 and jumps[0] > asked[robot], (robot, said, asked)
    # robot1 jumped (and ran again) before robot2 was asked: robot2's call did not reach it
    assert _behaviours(bags["/robot1"], "/robot1")[-1][1] < asked["/robot2"]


def test_two_robots_each_bag_analysed(two_robots, tmp_path):
    """`ros2 run slip_ros analyze` of each bag: its strides, all ok, the one jump."""
    for robot in ROBOTS:
        out = tmp_path / f"analysis{robot[-1]}"
        done = two_robots.cli.run(
            f"ros2 run slip_ros analyze {two_robots.bags[robot]} --json --no-plots --out {out}",
            timeout=120,
        )
        assert done.returncode == 0, done.stdout[-3000:]
        info = json.loads((out / "analysis.json").read_text())
        assert info["namespace"] == robot, info["namespace"]
        assert info["strides"] >= 20 and set(info["outcomes"]) <= {"ok", "incomplete"}, info
        assert info["outcomes"].get("incomplete", 0) <= 1, info["outcomes"]
        assert info["behaviors"].get("jump", 0) >= 1, info["behaviors"]
        changes = [(s["from"], s["to"]) for s in info["switches"]]
        assert changes.count(("run", "jump")) == 1, changes


def _copy(sources, target, rename=lambda name: name):
    """The messages of the bags SOURCES in one bag TARGET, topics renamed."""
    from slip_ros.bag import BagReader, BagWriter

    with BagWriter(target) as w:
        for source in sources:
            with BagReader(source) as r:
                for name, info in r.topics.items():
                    w.add_topic(rename(name), info.type, info.offered_qos_profiles)
                w.write_many(
                    (rename(m.topic), m.data, m.log_time_ns, m.publish_time_ns, m.sequence)
                    for m in r.messages()
                )


def _analyze(path, out, *extra):
    import subprocess
    import sys

    return subprocess.run(
        [
            sys.executable,
            "-m",
            "slip_ros.cli",
            "analyze",
            str(path),
            "--json",
            "--no-plots",
            "--out",
            str(out),
            *extra,
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_bag_of_two_robots_needs_a_namespace(two_robots, tmp_path):
    """Both robots' messages in one bag: analyze names both and refuses in one line;
    --namespace /robot2 analyses robot2 as its own bag does, and as the same bag with
    today's names (/robot2 taken off) does."""
    both, root = tmp_path / "both", tmp_path / "root"
    _copy(two_robots.bags.values(), both)
    _copy([two_robots.bags["/robot2"]], root, lambda name: name.removeprefix("/robot2"))
    proc = _analyze(both, tmp_path / "a")
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert (
        "2 robots" in lines[0]
        and "/robot1" in lines[0]
        and "/robot2" in lines[0]
        and "--namespace" in lines[0]
    ), lines
    proc = _analyze(both, tmp_path / "b", "--namespace", "/robot3")
    assert proc.returncode == 2 and "no robot in namespace /robot3" in proc.stderr, proc.stderr
    results = {}
    for name, path, extra in (
        ("picked", both, ["--namespace", "/robot2"]),
        ("own", two_robots.bags["/robot2"], []),
        ("root", root, []),
    ):
        proc = _analyze(path, tmp_path / name, *extra)
        assert proc.returncode == 0, proc.stderr
        results[name] = json.loads(proc.stdout)
    assert results["root"]["namespace"] == "/"
    for name in ("picked", "own"):
        assert results[name]["namespace"] == "/robot2"
    keys = (
        "strides",
        "outcomes",
        "behaviors",
        "switches",
        "largest_residual",
        "energy",
        "topics",
        "duration_s",
    )
    reference = {k: results["root"][k] for k in keys}
    assert reference["strides"] >= 20, reference
    for name in ("picked", "own"):
        assert {k: results[name][k] for k in keys} == reference, name


def test_second_sim_in_a_namespace_is_warned_about(ros_cli, tmp_path):
    """`ros2 run slip_ros sim -r __ns:=/robot3` twice: both sims warn (log and
    /robot3/diagnostics) that /robot3/clock and /robot3/slip/apex have two publishers."""
    cli = ros_cli
    run = "ros2 run slip_ros sim --ros-args -r __ns:=/robot3 -p max_strides:=300"
    first = cli.start(run, "sim3a")
    diagnostics = cli.start(
        "ros2 topic echo /robot3/diagnostics diagnostic_msgs/msg/DiagnosticArray", "diag3"
    )
    deadline = time.monotonic() + 60  # the echo receives the first sim's statuses
    while time.monotonic() < deadline and "sim: " not in diagnostics.output():
        assert first.alive(), first.output()[-2000:]
        time.sleep(0.2)
    assert "sim: " in diagnostics.output(), diagnostics.output()[-2000:] + first.output()[-2000:]
    assert "publishers of" not in first.output(), first.output()[-2000:]  # one sim: quiet
    second = cli.start(run, "sim3b")
    wanted = ("2 publishers of /robot3/clock", "2 publishers of /robot3/slip/apex")
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not all(
        w in p.output() for w in wanted for p in (first, second)
    ):
        assert first.alive() and second.alive(), first.output()[-2000:] + second.output()[-2000:]
        time.sleep(0.2)
    outs = [first.output(), second.output()]
    for out in outs:
        for w in wanted:
            assert w in out, out[-3000:]
        assert "/robot3/sim, /robot3/sim" in out and "-r __ns:=/robotN" in out, out[-3000:]
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and "sim: graph" not in diagnostics.output():
        time.sleep(0.2)
    said = diagnostics.output()
    assert "sim: graph" in said and "2 publishers of /robot3/" in said, said[-3000:]
    second.stop()
    # the first sees the second go: said once, as info
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and "its only publisher again" not in first.output():
        time.sleep(0.2)
    assert "/robot3/clock: this sim is its only publisher again" in first.output(), first.output()[
        -3000:
    ]
    for proc in (first, diagnostics):
        proc.stop()
