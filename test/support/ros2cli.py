"""The real ros2 command line, run as a user's shell does: processes, service calls, graph
queries."""

import ast
import os
import re
import signal
import subprocess
import time
from pathlib import Path

import yaml

from .colcon import user_shell


class CliProcess:
    """A command (`ros2 run ...`, `ros2 launch ...`) started in its own session and process
    group, as `setsid CMD &` does, output to a file.  stop(): SIGINT to the group (Ctrl-C),
    then SIGKILL to the group after a timeout (a Fast DDS participant can, rarely, hang in
    its teardown)."""

    def __init__(self, command: str, cwd: Path, env: dict, log: Path):
        self.command, self.log = command, log
        self._out = open(log, "wb")
        self.popen = subprocess.Popen(
            user_shell(f"exec {command}"),
            cwd=cwd,
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=self._out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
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
        proc = subprocess.Popen(
            user_shell(command),
            cwd=self.ws,
            env=self.env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,
        )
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


ANSWER = re.compile(r"Trigger_Response\(success=(True|False), message=(.*)\)\s*$", re.M)


def call(cli: RosCli, behaviour: str) -> tuple[bool, str]:
    """`ros2 service call /planner/<behaviour> std_srvs/srv/Trigger` -> (success, message)."""
    done = cli.run(f"ros2 service call /planner/{behaviour} std_srvs/srv/Trigger", timeout=30)
    match = ANSWER.search(done.stdout)
    assert done.returncode == 0 and match, (
        f"/planner/{behaviour}: no answer ({done.returncode}):\n{done.stdout}"
    )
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


def echo_once(
    cli: RosCli, topic: str, timeout: float = 20.0, kind: str = "nav_msgs/msg/Odometry"
) -> dict:
    """`ros2 topic echo --once TOPIC KIND` (with the type given, it waits for a publisher)."""
    done = cli.run(f"ros2 topic echo --once {topic} {kind}", timeout=timeout)
    assert done.returncode == 0, f"{topic}: {done.returncode}\n{done.stdout}"
    return yaml.safe_load(done.stdout.split("\n---")[0])
