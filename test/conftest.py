"""Shared test helpers."""
import ast
import contextlib
import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml


def quiet_domain(name):
    """rclpy context + node on a random ROS_DOMAIN_ID (1..100) where no other node is
    visible (other test runs on this machine may be using some domains)."""
    import rclpy
    rng = random.SystemRandom()
    for _ in range(8):
        os.environ["ROS_DOMAIN_ID"] = str(rng.randint(1, 100))
        context = rclpy.Context()
        rclpy.init(context=context)
        node = rclpy.create_node(name, context=context)
        time.sleep(0.5)  # discovery of whatever else lives in this domain
        if node.get_node_names() == [name]:
            return context, node
        node.destroy_node()
        rclpy.shutdown(context=context)
    raise RuntimeError("no quiet ROS domain found among 8 random ones")


@contextlib.contextmanager
def quiet_domain_node(name):
    """quiet_domain for a module fixture: yields the node; then destroys it, shuts its
    context down and gives ROS_DOMAIN_ID back its old value."""
    import rclpy
    old = os.environ.get("ROS_DOMAIN_ID")
    context, node = quiet_domain(name)
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
        if old is None:
            os.environ.pop("ROS_DOMAIN_ID", None)
        else:
            os.environ["ROS_DOMAIN_ID"] = old


# --- the real `ros2` command line and a colcon workspace ------------------------------------


ROOT = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent
ROS2_ENV = VENV_BIN / "ros2-env.sh"      # written by ../shared/ros2cli/install.sh
GET_ROS2CLI = ("the ros2 command line is not installed in this venv: run "
               "`bash ../shared/ros2cli/install.sh --colcon .venv && source .venv/bin/ros2-env.sh` "
               "(scripts/run-tests.sh does it when ../shared/ros2cli exists), or run the tests "
               "with a sourced ROS 2 Jazzy install")


def ros2cli_missing() -> str | None:
    """None when `ros2` (with ros2launch) and colcon can be run from this venv, else why not."""
    if not (shutil.which("ros2", path=f"{VENV_BIN}{os.pathsep}{os.environ.get('PATH', '')}")):
        return GET_ROS2CLI
    for module in ("ros2cli", "launch_ros", "ros2launch", "colcon_core"):
        try:
            __import__(module)
        except ImportError:
            return f"{module} does not import; {GET_ROS2CLI}"
    return None


def require_ros2cli() -> None:
    """Skip (a user's clone) or, under CI=true, fail when the ros2 CLI is not there."""
    reason = ros2cli_missing()
    if reason:
        if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail(f"CI must run the ros2 CLI tests: {reason}", pytrace=False)
        pytest.skip(reason)


def copy_package(dst: Path) -> Path:
    """The repository's files (tracked and untracked, not ignored) as DST/src/slip_ros."""
    files = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"],
                           cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    pkg = dst / "src" / "slip_ros"
    for f in files:
        if not (ROOT / f).is_file():
            continue
        (pkg / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, pkg / f)
    return pkg


def colcon_env() -> dict:
    """This venv as the underlay (the ROS 2 wheels keep the ament index in its share/)."""
    env = dict(os.environ)
    env["AMENT_PREFIX_PATH"] = sys.prefix
    env.pop("COLCON", None)
    env["PATH"] = str(VENV_BIN) + os.pathsep + env.get("PATH", "")
    return env


def colcon_build(ws: Path, *extra: str) -> subprocess.CompletedProcess:
    copy_package(ws)
    cmd = [sys.executable, "-m", "colcon", "build", "--event-handlers", "console_direct-", *extra]
    return subprocess.run(cmd, cwd=ws, env=colcon_env(), capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="session")
def colcon_workspace(tmp_path_factory) -> Path:
    """One `colcon build` of the repository per test session (a workspace with src/ and
    install/), shared by the layout and the ros2 CLI tests."""
    ws = tmp_path_factory.mktemp("colcon_ws")
    done = colcon_build(ws)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return ws


def user_shell(command: str) -> list[str]:
    """bash -c with the ROS environment and the workspace's install/setup.bash sourced, as a
    user's shell has them (run with cwd = the workspace)."""
    prelude = f"source {ROS2_ENV} && " if ROS2_ENV.is_file() else ""
    return ["bash", "-c", f"{prelude}source install/setup.bash && {command}"]


def quiet_domain_id(low: int = 101, high: int = 119) -> int:
    """A random ROS_DOMAIN_ID in [low, high] where no node is visible (other test runs on
    this machine may use some of them)."""
    import rclpy
    rng = random.SystemRandom()
    for _ in range(8):
        domain = rng.randint(low, high)
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=domain)
        try:
            node = rclpy.create_node("quiet_domain_probe", context=context)
            time.sleep(0.7)
            quiet = node.get_node_names() == ["quiet_domain_probe"] and not [
                t for t, _ in node.get_topic_names_and_types() if t not in ("/rosout", "/parameter_events")]
            node.destroy_node()
        finally:
            rclpy.shutdown(context=context)
        if quiet:
            return domain
    raise RuntimeError(f"no quiet ROS domain found among 8 random ones in {low}..{high}")


class CliProcess:
    """A command (`ros2 run ...`, `ros2 launch ...`) started in its own session and process
    group, as `setsid CMD &` does, output to a file.  stop(): SIGINT to the group (Ctrl-C),
    then SIGKILL to the group after a timeout (a Fast DDS participant can, rarely, hang in
    its teardown)."""

    def __init__(self, command: str, cwd: Path, env: dict, log: Path):
        self.command, self.log = command, log
        self._out = open(log, "wb")
        self.popen = subprocess.Popen(user_shell(f"exec {command}"), cwd=cwd, env=env,
                                      stdin=subprocess.DEVNULL, stdout=self._out,
                                      stderr=subprocess.STDOUT, start_new_session=True)
        self.pgid = self.popen.pid
        self.killed = False

    def alive(self) -> bool:
        return self.popen.poll() is None

    def output(self) -> str:
        if not self._out.closed:
            self._out.flush()
        return self.log.read_text(errors="replace")

    def _signal_group(self, sig) -> None:
        try:
            os.killpg(self.pgid, sig)
        except ProcessLookupError:
            pass

    def group_alive(self) -> bool:
        try:
            os.killpg(self.pgid, 0)
            return True
        except ProcessLookupError:
            return False

    def stop(self, timeout: float = 15.0) -> int | None:
        """Ctrl-C the group, wait for the command and every process of its group; returns
        the command's exit status (None if it had to be killed)."""
        if self.alive():
            self._signal_group(signal.SIGINT)
        deadline = time.monotonic() + timeout
        code = None
        try:
            code = self.popen.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            pass
        while self.group_alive() and time.monotonic() < deadline:
            time.sleep(0.1)
        if code is None or self.group_alive():
            self.killed = True
            self._signal_group(signal.SIGKILL)
            try:
                self.popen.wait(timeout=5)
            except subprocess.TimeoutExpired:
                pass
        self._out.close()
        return code


class RosCli:
    """The ros2 command line in a colcon workspace on one ROS domain: run() a command to
    its end (bounded), start() a long-running one (a CliProcess); close() stops what was
    started and the domain's ros2 daemon."""

    def __init__(self, ws: Path, domain: int, logs: Path):
        self.ws, self.domain, self.logs = ws, domain, logs
        self.env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
        self.env.pop("COLCON", None)
        self.started: list[CliProcess] = []

    def run(self, command: str, timeout: float = 30.0) -> subprocess.CompletedProcess:
        """Run COMMAND in a user shell (own process group), killed with its group after
        TIMEOUT s (then returncode is None).  stdout and stderr together in .stdout."""
        proc = subprocess.Popen(user_shell(command), cwd=self.ws, env=self.env, stdin=subprocess.DEVNULL,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                start_new_session=True)
        try:
            out, _ = proc.communicate(timeout=timeout)
            code = proc.returncode
        except subprocess.TimeoutExpired:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            out, _ = proc.communicate()
            code = None
        return subprocess.CompletedProcess(command, code, out, "")

    def start(self, command: str, name: str) -> CliProcess:
        proc = CliProcess(command, self.ws, self.env, self.logs / f"{name}.log")
        self.started.append(proc)
        return proc

    def close(self) -> None:
        for proc in reversed(self.started):
            if not proc._out.closed:
                proc.stop()
        self.run("ros2 daemon stop", timeout=20)


@pytest.fixture(scope="module")
def ros_cli(request, tmp_path_factory):
    """RosCli on a quiet ROS domain (101..119) for one test module; skipped (failed under
    CI=true) without the ros2 command line."""
    require_ros2cli()
    cli = RosCli(request.getfixturevalue("colcon_workspace"), quiet_domain_id(), tmp_path_factory.mktemp("ros2cli_logs"))
    try:
        yield cli
    finally:
        cli.close()


# --- a recorded bag, read with the independent mcap / mcap-ros2-support readers --------------

#: the recorder's log lines for messages lost in transport (sequence gaps, middleware events)
LOSS = re.compile(r"lost in transport [1-9]|missing before publication|middleware lost", re.I)
EVENTS = ("/slip/apex", "/slip/touchdown", "/slip/liftoff")


def check_bag(bag: Path, state_rate: float | None = None,
              namespace: str = "") -> tuple[dict[str, int], dict]:
    """metadata.yaml against the MCAP summary (per-topic counts, total), no message lost
    in transport in the recorder's report (metadata custom_data), every event message
    decoded, the events in stride order (apex -> touchdown -> liftoff -> apex ..., none
    missing or repeated) and, with STATE_RATE, /slip/state without a gap in sim time.
    NAMESPACE ("/robot1"): the robot's topics are NAMESPACE/slip/...
    Returns the per-topic counts and the recorder's report (its JSON in custom_data)."""
    events_of = tuple(namespace + e for e in EVENTS)
    state = namespace + "/slip/state"
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap", meta
    files = [bag / f for f in meta["relative_file_paths"]]
    assert len(files) == 1 and files[0].suffix == ".mcap" and files[0].is_file(), meta
    per_topic = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    report = json.loads((meta.get("custom_data") or {}).get("slip_ros.recording", "null"))
    assert report is not None, f"no recording report in {bag}/metadata.yaml: {meta.get('custom_data')}"
    lost = {topic: n for topic, n in report["lost_in_transport"].items() if n}
    assert not lost, f"messages lost in transport: {lost}"
    with open(files[0], "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        channels = {cid: ch.topic for cid, ch in summary.channels.items()}
        in_mcap = {}
        for cid, n in summary.statistics.channel_message_counts.items():
            in_mcap[channels[cid]] = in_mcap.get(channels[cid], 0) + n
        assert {k: v for k, v in per_topic.items() if v} == {k: v for k, v in in_mcap.items() if v}, \
            (per_topic, in_mcap)
        assert meta["message_count"] == summary.statistics.message_count == sum(in_mcap.values())
        events, states = [], []
        topics = list(events_of) + ([state] if state_rate else [])
        for _, channel, _, msg in reader.iter_decoded_messages(topics=topics, log_time_order=True):
            stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            (states if channel.topic == state else events).append((stamp, channel.topic))
    assert len(events) == sum(per_topic.get(t, 0) for t in events_of), "event messages that do not decode"
    kinds = [topic for _, topic in sorted(events, key=lambda e: (e[0], events_of.index(e[1])))]
    assert kinds, f"no stride events in {bag}"
    first = events_of.index(kinds[0])
    for i, topic in enumerate(kinds):
        expected = events_of[(first + i) % 3]
        assert topic == expected, f"event #{i} is {topic}, expected {expected}: a message is missing or repeated"
    if state_rate:
        stamps = sorted(s for s, _ in states)
        assert len(stamps) == per_topic[state]
        gaps = [b - a for a, b in zip(stamps, stamps[1:])]
        assert gaps and max(gaps) <= 1.5 / state_rate, f"/slip/state gap of {max(gaps):.4f} s sim time"
    return per_topic, report


# --- ros2 service / param / topic, as a user types them ------------------------------------
ANSWER = re.compile(r"Trigger_Response\(success=(True|False), message=(.*)\)\s*$", re.M)


def call(cli: RosCli, behaviour: str) -> tuple[bool, str]:
    """`ros2 service call /planner/<behaviour> std_srvs/srv/Trigger` -> (success, message)."""
    done = cli.run(f"ros2 service call /planner/{behaviour} std_srvs/srv/Trigger", timeout=30)
    match = ANSWER.search(done.stdout)
    assert done.returncode == 0 and match, f"/planner/{behaviour}: no answer ({done.returncode}):\n{done.stdout}"
    return match.group(1) == "True", ast.literal_eval(match.group(2))


def run_graph_query(run, command: str, attempts: int = 3, **kwargs) -> subprocess.CompletedProcess:
    """run(command) again while the ros2 command line answers "Node not found" or that
    its wait for the node's parameter services timed out: its graph can be incomplete
    while discovery is still going on (the kit's README), and on a loaded machine the
    services can take longer than the command line's wait."""
    for _ in range(attempts):
        done = run(command, **kwargs)
        said = (done.stdout or "") + (done.stderr or "")
        if "Node not found" not in said and "Wait for service timed out" not in said:
            break
        time.sleep(1.0)
    return done


def param_get(cli: RosCli, node: str, name: str):
    done = run_graph_query(cli.run, f"ros2 param get {node} {name}", timeout=30)
    assert done.returncode == 0, done.stdout
    match = re.search(r"(\w+) value is: (.*)$", done.stdout.strip(), re.M)
    assert match, done.stdout
    kind, text = match.groups()
    return {"Double": float, "Integer": int, "String": str}.get(kind, str)(text)


def param_set(cli: RosCli, node: str, name: str, value: str) -> tuple[bool, list[str]]:
    """`ros2 param set` -> (accepted, the output's non-empty lines)."""
    done = run_graph_query(cli.run, f"ros2 param set {node} {name} {value}", timeout=30)
    lines = [line for line in done.stdout.splitlines() if line.strip()]
    assert done.returncode is not None, f"ros2 param set {node} {name} {value} hung"
    return "Set parameter successful" in done.stdout, lines


def param_dump(cli: RosCli, node: str) -> dict:
    """`ros2 param dump NODE` -> {name: value}."""
    done = run_graph_query(cli.run, f"ros2 param dump {node}", timeout=30)
    assert done.returncode == 0, done.stdout
    return yaml.safe_load(done.stdout)[node]["ros__parameters"]


def echo_once(cli: RosCli, topic: str, timeout: float = 20.0, kind: str = "nav_msgs/msg/Odometry") -> dict:
    """`ros2 topic echo --once TOPIC KIND` (with the type given, it waits for a publisher)."""
    done = cli.run(f"ros2 topic echo --once {topic} {kind}", timeout=timeout)
    assert done.returncode == 0, f"{topic}: {done.returncode}\n{done.stdout}"
    return yaml.safe_load(done.stdout.split("\n---")[0])


