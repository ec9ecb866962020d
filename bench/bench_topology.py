"""Multi-process part of the benchmark (imported by benchmark.py; needs rclpy, colcon and
the ros2 command line, i.e. ../shared/ros2cli installed into the venv).

The package is built with colcon into a temporary workspace and started the way a ROS
user starts it, ``ros2 launch slip_ros slip.launch.py`` after ``source
install/setup.bash``: sim, planner and recorder in three processes.

1. Lock-step (real_time_factor 0) with ``record:=false`` and with ``record:=true``:
   strides/s from the sim's log (its start gate opening to max_strides reached), and for the
   recorded run the bag's counts against what the sim published (max_strides strides:
   max_strides + 1 apexes, max_strides touchdowns and liftoffs) and the recorder's loss
   report.  Target: recorded >= 50 % of unrecorded strides/s, 0 lost.
2. Real time (real_time_factor 1): /slip/state at 200 Hz, p99 of |interval - 5 ms|
   (wall) of the sim's publications (source time stamps in the bag) while planner and
   recorder run in their own processes (target: <= 2 ms), and as received by a
   best-effort subscriber in this process.
"""

from __future__ import annotations

import os
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def colcon_install(ws: Path) -> Path:
    """Copy the package (git ls-files) into ws/src, colcon build it; returns ws."""
    files = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    pkg = ws / "src" / "slip_ros"
    for f in files:
        if (ROOT / f).is_file():
            (pkg / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / f, pkg / f)
    env = dict(os.environ, AMENT_PREFIX_PATH=sys.prefix)
    env.pop("COLCON", None)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    done = subprocess.run(
        [sys.executable, "-m", "colcon", "build", "--event-handlers", "console_direct-"],
        cwd=ws,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    if done.returncode != 0:
        raise RuntimeError("colcon build failed:\n" + done.stdout[-2000:] + done.stderr[-2000:])
    return ws


class _Launch:
    """``ros2 launch slip_ros slip.launch.py ARGS`` in its own process group."""

    def __init__(self, ws: Path, args: list[str], log: Path):
        self.log = open(log, "w")
        cmd = "source install/setup.bash && exec ros2 launch slip_ros slip.launch.py " + " ".join(
            args
        )
        self.proc = subprocess.Popen(
            ["bash", "-c", cmd],
            cwd=ws,
            stdout=self.log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )

    def stop(self, timeout: float = 30.0) -> int:
        """Ctrl-C to the process group, as a terminal would; KILL if it hangs."""
        try:
            if self.proc.poll() is None:
                os.killpg(self.proc.pid, signal.SIGINT)
            return self.proc.wait(timeout)
        except ProcessLookupError:  # ended by itself (the sim reached max_strides)
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
            return self.proc.wait(10)
        finally:
            self.log.close()


class _Probe:
    """Best-effort subscriber to /slip/apex and /slip/state: wall reception times."""

    def __init__(self):
        import rclpy
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import qos_profile_sensor_data

        from slip_ros.nodes.common import SpinThread

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(
            "_bench_probe", context=self.context
        )  # hidden: not counted by the start gates
        self.apex, self.state = [], []
        self.node.create_subscription(
            Odometry,
            "/slip/apex",
            lambda m: self.apex.append(time.perf_counter()),
            qos_profile_sensor_data,
        )
        self.node.create_subscription(
            Odometry,
            "/slip/state",
            lambda m: self.state.append(time.perf_counter()),
            qos_profile_sensor_data,
        )
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.spin = SpinThread(self.executor).start()

    def close(self):
        import rclpy

        self.spin.stop(timeout=2.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _bag_counts(bag: Path) -> tuple[dict, dict]:
    """(metadata.yaml counts per topic, MCAP summary counts per topic)."""
    import yaml
    from mcap.reader import make_reader

    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    from_meta = {
        t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]
    }
    mcap = next(bag.glob("*.mcap"))
    with open(mcap, "rb") as f:
        summary = make_reader(f).get_summary()
    channels = {cid: ch.topic for cid, ch in summary.channels.items()}
    from_mcap = {channels[c]: n for c, n in summary.statistics.channel_message_counts.items()}
    return from_meta, from_mcap


def _run_launch(
    ws: Path,
    tmp: Path,
    name: str,
    strides: int,
    rtf: float,
    record: bool,
    seconds: float | None = None,
) -> dict:
    domain = str(random.randint(150, 200))
    os.environ["ROS_DOMAIN_ID"] = domain
    bag = tmp / f"bag_{name}"
    params = tmp / f"{name}.yaml"
    params.write_text(
        "/**:\n  ros__parameters:\n"
        f"    real_time_factor: {rtf!r}\n    max_strides: {strides}\n"
        f"    target_speed: 1.5\n"
    )
    probe = _Probe()
    launch = _Launch(
        ws,
        [
            f"params_file:={params}",
            f"real_time_factor:={rtf!r}",
            f"record:={'true' if record else 'false'}",
            f"output:={bag}",
            "max_strides:=%d" % strides,
        ],
        tmp / f"{name}.log",
    )
    try:
        # Lock-step: the launch ends by itself when the sim has run max_strides; a run
        # whose apexes stop for 10 s is ended here.  Real time: ``seconds`` of /slip/state.
        deadline = time.monotonic() + (seconds or 600.0) + 60.0
        while time.monotonic() < deadline and launch.proc.poll() is None:
            if (
                seconds is not None
                and probe.state
                and time.perf_counter() - probe.state[0] >= seconds
            ):
                break
            if seconds is None and probe.apex and time.perf_counter() - probe.apex[-1] > 10.0:
                break
            time.sleep(0.05)
    finally:
        code = launch.stop()
        probe.close()
    log = (tmp / f"{name}.log").read_text()
    out = dict(name=name, code=code, apexes=len(probe.apex), log=log)
    # Lock-step rate from the sim's own log: from the start gate's opening to max_strides.
    opened = re.search(r"\[sim\]: start: .* \[(\d+\.\d+)\]|\[(\d+\.\d+)\] \[sim\]: start:", log)
    reached = re.search(r"\[(\d+\.\d+)\] \[sim\]: max_strides=(\d+) reached", log)
    if opened and reached:
        t_open = float(opened.group(1) or opened.group(2))
        out["strides_per_s"] = int(reached.group(2)) / (float(reached.group(1)) - t_open)
    if len(probe.state) >= 2:
        dt = np.diff(np.asarray(probe.state))
        out["state_rate"] = 1.0 / np.median(dt)
        out["jitter_p99_ms"] = float(np.percentile(np.abs(dt - 1.0 / 200.0), 99) * 1e3)
        out["state_messages"] = len(probe.state)
    if record and (bag / "metadata.yaml").is_file():
        out["meta"], out["mcap"] = _bag_counts(bag)
        if seconds is not None:
            # the sim's own cadence: the publisher's wall-clock source time stamps
            stamps = np.asarray(_publish_times(bag, "/slip/state")) * 1e-9
            dt = np.diff(stamps[len(stamps) // 10 :])  # past the start-up
            out["pub_jitter_p99_ms"] = float(np.percentile(np.abs(dt - 1.0 / 200.0), 99) * 1e3)
            out["pub_rate"] = 1.0 / np.median(dt)
    return out


def _publish_times(bag: Path, topic: str) -> list[int]:
    from mcap.reader import make_reader

    with open(next(bag.glob("*.mcap")), "rb") as f:
        return [m.publish_time for _, _, m in make_reader(f).iter_messages(topics=[topic])]


def bench_topology(quick: bool = False, out=print) -> dict:
    """Run both parts and print the figures; returns the raw results."""
    strides = 30 if quick else 100
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        t0 = time.perf_counter()
        ws = colcon_install(tmp / "ws")
        out("== ros2 launch topology (sim, planner, recorder in three processes) ==")
        out(f"  colcon build {time.perf_counter() - t0:.1f} s")
        free = _run_launch(ws, tmp, "norecord", strides, 0.0, record=False)
        rec = _run_launch(ws, tmp, "record", strides, 0.0, record=True)
        rt = _run_launch(
            ws, tmp, "realtime", 10_000, 1.0, record=True, seconds=5.0 if quick else 12.0
        )
    ratio = rec.get("strides_per_s", 0.0) / free.get("strides_per_s", float("nan"))
    out(f"  lock-step, record:=false   {free.get('strides_per_s', 0.0):8.1f} strides/s")
    out(
        f"  lock-step, record:=true    {rec.get('strides_per_s', 0.0):8.1f} strides/s = "
        f"{ratio:6.1%} of record:=false (target >= 50 %)"
    )
    if "meta" in rec:
        expected = {"/slip/apex": strides + 1, "/slip/touchdown": strides, "/slip/liftoff": strides}
        got = {t: rec["mcap"].get(t) for t in expected}
        same = rec["meta"] == rec["mcap"]
        out(
            f"    bag: {sum(rec['mcap'].values())} messages; metadata.yaml = MCAP summary: {same}; "
            f"events {got} (expected {expected})"
        )
    lost = [line.strip() for line in rec["log"].splitlines() if "lost" in line.lower()]
    out("    recorder's loss report: " + (lost[-1] if lost else "(none printed)"))
    out(
        f"  real time, record:=true: /slip/state published at {rt.get('pub_rate', 0.0):6.1f} Hz, "
        f"|interval - 5 ms| p99 {rt.get('pub_jitter_p99_ms', float('nan')):.3f} ms (the sim's "
        "source time stamps in the bag; target <= 2 ms)"
    )
    out(
        "    as received by a best-effort subscriber in a fourth process: "
        f"{rt.get('state_rate', 0.0):6.1f} Hz, "
        f"p99 {rt.get('jitter_p99_ms', float('nan')):.3f} ms over {rt.get('state_messages', 0)} "
        "messages"
    )
    return dict(norecord=free, record=rec, realtime=rt, ratio=ratio)


if __name__ == "__main__":
    bench_topology("--quick" in sys.argv)
