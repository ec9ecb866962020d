"""ROS part of the benchmark (imported by benchmark.py; needs rclpy).

1. Ceiling: a bare loop publishing one stride's messages over and over with the sim's
   own publishing code (``slip_ros.nodes.sim.stream``: the same message types, reused
   objects and proportions as the sim at the default state and marker rates), from one
   process, with no physics (the stride is sampled once, before timing), no planner,
   no recorder and no subscriber.
2. The same loop with the recorder on (its node in the same process, the loop waiting
   for the acknowledgements after each stride as the lock-stepped sim does): what an
   in-process DDS recorder alone costs, with nothing else to do.
3. The bringup (sim + planner + recorder, one process, lock-step, real_time_factor 0)
   with events only (state and marker rates ~0), then at the default state rate.
4. The bringup's arrangement: the recorder in the bringup's process against the recorder
   in a child process (matched with every publisher before the run starts), alternated,
   at the default rates: strides/s and losses side by side.
Printed: strides/s, real-time factor, total messages/s and its fraction of the
ceiling, planner latency apex -> command (median, p99), recorder drops, and the CPU
time per stride of each thread of the bringup.
"""

from __future__ import annotations

import math
import os
import random
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

STATE_RATE, MARKER_RATE = 200.0, 30.0  # the defaults of config/slip.yaml


class _Count:
    """Stands in for a publisher: counts what would be published."""

    def __init__(self):
        self.n = 0

    def publish(self, msg):
        self.n += 1


def _stride_stream():
    """The paper's robot at its default start apex: one stride, sampled at the defaults."""
    from slip_ros.model.hopper import Hopper, fixed_point_angle
    from slip_ros.model.robot import PAPER_ROBOT
    from slip_ros.nodes.sim.stream import schedule

    angle = fixed_point_angle(PAPER_ROBOT, 1.0, 0.35)
    tl = Hopper(PAPER_ROBOT, 1.0, 0.35, angle).preview(angle)
    return tl, schedule(tl, -math.inf, tl.t_end, True, STATE_RATE, MARKER_RATE)


def _publish_loop(seconds: float, record_to: str | None):
    """Messages/s of the bare loop (module docstring, 1.), or with the recorder (2.)."""
    from rclpy.duration import Duration
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    from slip_ros.model.robot import PAPER_ROBOT
    from slip_ros.nodes.recorder import message_class
    from slip_ros.nodes.sim.stream import STREAM_TOPICS, StreamPublisher
    from slip_ros.topics import TOPICS

    tl, stream = _stride_stream()
    counters = {t: _Count() for t in STREAM_TOPICS}
    dry = StreamPublisher(counters, PAPER_ROBOT.leg_length)
    dry.event(tl.start, orientation=False)
    dry.emit(stream)
    per_lap = sum(c.n for c in counters.values())

    qos = QoSProfile(
        depth=1000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE
    )
    node = Node("ceiling")
    pubs = {t: node.create_publisher(message_class(TOPICS[t]), t, qos) for t in STREAM_TOPICS}
    sp = StreamPublisher(pubs, PAPER_ROBOT.leg_length)
    recorder = executor = spin = None
    if record_to is not None:
        from slip_ros.nodes.common import SpinThread
        from slip_ros.nodes.recorder import Recorder

        recorder = Recorder(parameter_overrides=[Parameter("output", value=record_to)])
        executor = SingleThreadedExecutor()
        executor.add_node(recorder)
        spin = SpinThread(executor).start()
        end = time.monotonic() + 20.0
        while any(p.get_subscription_count() < 1 for p in pubs.values()) and time.monotonic() < end:
            time.sleep(0.05)
    ack = Duration(seconds=5.0)
    t0 = time.perf_counter()
    laps = 0
    while time.perf_counter() - t0 < seconds:
        sp.last_clock = -math.inf
        sp.event(tl.start, orientation=False)
        sp.emit(stream)
        if recorder is not None:
            for p in pubs.values():
                p.wait_for_all_acked(ack)
        laps += 1
    wall = time.perf_counter() - t0
    written = None
    if recorder is not None:
        written = recorder.close().message_count
        spin.stop()
        recorder.destroy_node()
    node.destroy_node()
    return laps * per_lap / wall, per_lap, (written, laps * per_lap)


def _thread_cpu() -> dict[str, float]:
    """CPU seconds used so far by each Python thread of this process, by thread name."""
    tick = os.sysconf("SC_CLK_TCK")
    out = {}
    for th in threading.enumerate():
        try:
            fields = (
                Path(f"/proc/self/task/{th.native_id}/stat").read_text().rsplit(")", 1)[1].split()
            )
            out[th.name] = (int(fields[11]) + int(fields[12])) / tick
        except (OSError, IndexError, ValueError):
            pass
    return out


def _child_recorder(args: list[str], b, timeout: float = 30.0):
    """The recorder as a child process with the bringup's ROS arguments, matched with
    every publisher of sim and planner before the run starts."""
    import subprocess
    import sys

    child = subprocess.Popen(
        [sys.executable, "-m", "slip_ros.nodes.recorder", *args[1:]], start_new_session=True
    )
    pubs = list(b.sim._pubs.values()) + [b.planner._angle_pub, b.planner._behavior_pub]
    end = time.monotonic() + timeout
    while any(p.get_subscription_count() < 1 for p in pubs):
        if time.monotonic() > end or child.poll() is not None:
            raise RuntimeError("the child recorder did not subscribe")
        time.sleep(0.05)
    return child


def _bag_summary(path: Path) -> dict:
    import json

    import yaml

    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    report = json.loads(info["custom_data"]["slip_ros.recording"])
    return dict(
        messages=info["message_count"],
        duration_ns=info["duration"]["nanoseconds"],
        lost=sum(report["lost_in_transport"].values()) + sum(report["missed_at_start"].values()),
    )


def _bringup_run(
    strides: int, state_rate: float, marker_rate: float, domain_out: str, recorder: str = "process"
):
    """The bringup with the recorder in its process ("process") or in a child process
    ("child"); lock-step, as fast as possible."""
    import signal

    import rclpy

    from slip_ros.nodes.bringup import Bringup, ros_argv

    args = ros_argv(
        "bench",
        [
            "--ros-args",
            "-p",
            f"max_strides:={strides}",
            "-p",
            f"state_rate:={state_rate}",
            "-p",
            f"marker_rate:={marker_rate}",
            "-p",
            f"output:={domain_out}",
            "--log-level",
            "warn",
        ],
    )
    context = rclpy.Context()
    rclpy.init(args=args, context=context)
    child = None
    try:
        b = Bringup(context=context, record=recorder == "process")
        if recorder == "child":
            child = _child_recorder(args, b)
        cpu0 = _thread_cpu()
        t0 = time.perf_counter()
        b.start()
        b.wait()
        wall = time.perf_counter() - t0
        cpu = {k: v - cpu0.get(k, 0.0) for k, v in _thread_cpu().items()}
        summary = b.close()
        if child is not None:
            os.killpg(child.pid, signal.SIGINT)
            child.wait(60)
            bag = _bag_summary(Path(domain_out))
            return dict(
                wall=wall,
                strides=b.sim.strides,
                messages=bag["messages"],
                lost=bag["lost"],
                sim_time=bag["duration_ns"] * 1e-9,
            )
        sim_time = summary.duration_ns * 1e-9
        lost = sum(b.recorder.lost_counts.values())
        received = sum(b.recorder.received_counts.values())
        lat = np.array(b.planner.latencies)
        return dict(
            wall=wall,
            cpu=cpu,
            strides=b.sim.strides,
            sim_time=sim_time,
            messages=summary.message_count,
            received=received,
            lost=lost,
            latency=lat,
            bytes=Path(summary.path).stat().st_size
            if Path(summary.path).is_file()
            else sum(f.stat().st_size for f in Path(summary.path).iterdir()),
        )
    finally:
        if child is not None and child.poll() is None:
            os.killpg(child.pid, signal.SIGKILL)
        rclpy.try_shutdown(context=context)


def bench_ros(quick: bool, recorder: bool) -> None:
    from slip_ros.nodes.dds_profile import use_sim_profile

    use_sim_profile()  # as the bringup does: fast acknowledgements from other processes
    import rclpy

    os.environ.setdefault("ROS_DOMAIN_ID", str(random.randint(101, 200)))
    seconds = 2.0 if quick else 4.0
    n = 60 if quick else 200
    with tempfile.TemporaryDirectory() as tmp:
        rclpy.init()
        try:
            ceiling, per_lap, _ = _publish_loop(seconds, None)
            bound, _, (written, sent) = _publish_loop(seconds, os.path.join(tmp, "bound"))
        finally:
            rclpy.shutdown()
        ev = _bringup_run(n, 1e-3, 0.0, os.path.join(tmp, "events"))
        full = _bringup_run(n, STATE_RATE, MARKER_RATE, os.path.join(tmp, "full"))
    print("== ROS: rclpy ceiling and the bringup (sim + planner + recorder, lock-step) ==")
    print(
        f"  ceiling: the sim's publishing code, bare loop        {ceiling:8.0f} msgs/s "
        f"({per_lap} messages per stride at {STATE_RATE:g} Hz state, {MARKER_RATE:g} Hz markers)"
    )
    print(
        f"  the same loop with the recorder on                  {bound:8.0f} msgs/s = "
        f"{bound / ceiling:5.1%} of the ceiling, {written} of {sent} recorded: the most a "
        "process recording its own messages over DDS reaches here"
    )
    for name, r in (("events only", ev), (f"default state rate {STATE_RATE:g} Hz", full)):
        lat = r["latency"] * 1e3
        rate = r["messages"] / r["wall"]
        print(f"  {name}:")
        print(
            f"    strides/s {r['strides'] / r['wall']:8.1f}   real-time factor "
            f"{r['sim_time'] / r['wall']:6.2f}   "
            f"msgs/s {rate:8.0f} = {rate / ceiling:5.1%} of the ceiling (target >= 50 %)"
        )
        print(
            f"    planner latency apex -> command: median {np.median(lat):.3f} ms, p99 "
            f"{np.percentile(lat, 99):.3f} ms (target <= 5 ms)"
        )
        print(
            f"    recorder: {r['messages']} written, {r['received']} received, {r['lost']} lost "
            "(target 0)"
        )
        busy = sorted(((v, k) for k, v in r["cpu"].items() if v > 0.005), reverse=True)
        print(
            "    CPU ms per stride by thread: "
            + ", ".join(f"{k} {1e3 * v / r['strides']:.1f}" for v, k in busy)
            + f" (wall {1e3 * r['wall'] / r['strides']:.1f})"
        )
    # The demo/bringup's arrangement: the recorder in the bringup's process (the default)
    # or in a child process, alternated twice at the default rates.
    with tempfile.TemporaryDirectory() as tmp:
        runs = {"process": [], "child": []}
        for i in range(2):
            for where in ("child", "process"):
                runs[where].append(
                    _bringup_run(
                        n, STATE_RATE, MARKER_RATE, os.path.join(tmp, f"{where}{i}"), recorder=where
                    )
                )
    print(
        "== the bringup's recorder: in its process or in a child process (alternated, default "
        "rates) =="
    )
    best = {}
    for where, rs in runs.items():
        rates = [r["strides"] / r["wall"] for r in rs]
        best[where] = max(rates)
        print(
            "  recorder in "
            f"{'the bringup process' if where == 'process' else 'a child process  '}: "
            + ", ".join(f"{x:6.1f}" for x in rates)
            + " strides/s; lost "
            + ", ".join(str(r["lost"]) for r in rs)
            + f"; {rs[0]['messages']} messages a bag"
        )
    faster = max(best, key=best.get)
    print(
        f"  faster here: {faster} ({best[faster] / min(best.values()):.2f} x); the bringup uses: "
        "process"
    )
    if recorder:
        r = full
        minute = r["bytes"] / r["sim_time"] * 60.0
        print("== recorder at the bringup's top speed ==")
        print(
            f"  sustained {r['messages'] / r['wall']:8.0f} msgs/s, "
            f"{r['bytes'] / r['wall'] / 1e6:6.2f} MB/s written "
            f"(published {r['received'] / r['wall']:8.0f} msgs/s)"
        )
        print(f"  bag size per simulated minute: {minute / 1e6:.2f} MB (zstd)")
