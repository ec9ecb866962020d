"""A run recorded the way a user records one: the recorder and the nodes as processes of
their own on one ROS domain, and `slip-ros analyze` on the bag in a fresh interpreter."""

import json
import os
import subprocess
import sys

from .processes import Process


class Recording:
    """The recorder (a process of its own) writing the bag TMP/BAG_NAME on DOMAIN, the
    node processes a test starts beside it (start()) and the nodes in this process it
    drives them with (attach()).  Leaving the block stops the processes (Ctrl-C, SIGKILL
    after STOP_TIMEOUT s; the last started first), then the recorder, then closes the
    attached nodes; where the block raised nothing, the recorder must have exited 0 with
    the bag's metadata.yaml written."""

    def __init__(self, tmp, domain, bag_name="bag", stop_timeout=30.0):
        self.tmp, self.bag, self.stop_timeout = tmp, tmp / bag_name, stop_timeout
        self.env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
        self.env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
        self.nodes: list[Process] = []
        self.attached = []
        self.recorder = Process(
            tmp, "recorder", "--ros-args", "-p", f"output:={self.bag}", env=self.env
        )

    def start(self, name, *args) -> Process:
        """``python -m slip_ros.nodes.NAME ARGS`` on the recording's domain."""
        proc = Process(self.tmp, name, *args, env=self.env)
        self.nodes.append(proc)
        return proc

    def attach(self, node):
        """NODE (anything with close()), closed once the processes have stopped."""
        self.attached.append(node)
        return node

    def __enter__(self):
        return self

    def __exit__(self, kind, value, traceback):
        try:
            for proc in reversed(self.nodes):
                proc.stop(self.stop_timeout)
            code = self.recorder.stop(self.stop_timeout)
        finally:
            for node in self.attached:
                node.close()
        if kind is None:
            assert code == 0 and (self.bag / "metadata.yaml").is_file(), self.recorder.output()[
                -3000:
            ]
        return False


def demo_bag(out, script, env, timeout=180):
    """`slip-ros demo --script SCRIPT --output OUT --quiet` (sim, planner and recorder over
    DDS) in the environment ENV; it must exit 0.  Returns OUT, the bag."""
    proc = subprocess.run(
        [sys.executable, "-m", "slip_ros.cli", "demo", "--script", script]
        + ["--output", str(out), "--quiet"],
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    return out


def analyze_json(bag, out, timeout=180) -> dict:
    """`slip-ros analyze BAG --json --out OUT` (plots included) in a fresh interpreter; it
    must exit 0.  {"summary": its JSON on stdout, "stderr", "out", "doc": OUT/analysis.json}."""
    proc = subprocess.run(
        [sys.executable, "-m", "slip_ros.cli", "analyze", str(bag), "--json", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=dict(os.environ, MPLBACKEND="Agg"),
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return {
        "summary": json.loads(proc.stdout),
        "stderr": proc.stderr,
        "out": out,
        "doc": json.loads((out / "analysis.json").read_text()),
    }
