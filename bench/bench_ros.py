"""ROS part of the benchmark (imported by benchmark.py; needs rclpy).

1. Ceiling: a bare loop publishing the sim's message types (Odometry, JointState,
   WrenchStamped, Clock) from one process, with a reliable keep-all subscriber in the
   same process counting them.
2. The bringup (sim + planner + recorder, one process, lock-step, real_time_factor 0)
   with events only (state and marker rates ~0), then at the default state rate.
Printed: strides/s, real-time factor, total messages/s and its fraction of the
ceiling, planner latency apex -> command (median, p99), recorder drops.
"""
from __future__ import annotations

import os
import random
import tempfile
import time
from pathlib import Path

import numpy as np


def _ceiling(seconds: float) -> float:
    """Messages/s of a bare loop building and publishing the sim's message types the way
    the sim does (a new message each time, header, pose/twist or joint arrays set), in the
    sim's proportions (state, leg, ground force, clock), no subscriber."""
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.node import Node
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    qos = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
    node = Node("ceiling")
    p_state = node.create_publisher(Odometry, "/bench/state", qos)
    p_leg = node.create_publisher(JointState, "/bench/leg", qos)
    p_force = node.create_publisher(WrenchStamped, "/bench/force", qos)
    p_clock = node.create_publisher(Clock, "/bench/clock", qos)
    t0 = time.perf_counter()
    n = k = 0
    while time.perf_counter() - t0 < seconds:
        k += 1
        stamp = Time(sec=k // 1000, nanosec=(k % 1000) * 1000000)
        p_clock.publish(Clock(clock=stamp))
        m = Odometry()
        m.header.stamp, m.header.frame_id, m.child_frame_id = stamp, "world", "body"
        m.pose.pose.position.x, m.pose.pose.position.z = 0.1 * k, 0.35
        m.twist.twist.linear.x, m.twist.twist.linear.z = 1.0, 0.1
        p_state.publish(m)
        j = JointState()
        j.header.stamp = stamp
        j.name = ["leg_angle", "leg_length"]
        j.position, j.velocity, j.effort = [0.1, 0.27], [0.5, 0.1], [0.0, 120.0]
        p_leg.publish(j)
        n += 3
        if k % 5 == 0:                    # stance share of the state ticks
            w = WrenchStamped()
            w.header.stamp, w.header.frame_id = stamp, "world"
            w.wrench.force.x, w.wrench.force.z = -5.0, 90.0
            p_force.publish(w)
            n += 1
    rate = n / (time.perf_counter() - t0)
    node.destroy_node()
    return rate


def _bringup_run(strides: int, state_rate: float, marker_rate: float, domain_out: str):
    import rclpy
    from slip_ros.nodes.bringup import Bringup, ros_argv
    args = ros_argv("bench", ["--ros-args", "-p", f"max_strides:={strides}", "-p", f"state_rate:={state_rate}",
                              "-p", f"marker_rate:={marker_rate}", "-p", f"output:={domain_out}",
                              "--log-level", "warn"])
    context = rclpy.Context()
    rclpy.init(args=args, context=context)
    try:
        b = Bringup(context=context)
        t0 = time.perf_counter()
        b.start()
        b.wait()
        wall = time.perf_counter() - t0
        summary = b.close()
        sim_time = summary.duration_ns * 1e-9
        lost = sum(b.recorder.lost_counts.values())
        received = sum(b.recorder.received_counts.values())
        lat = np.array(b.planner.latencies)
        return dict(wall=wall, strides=b.sim.strides, sim_time=sim_time, messages=summary.message_count,
                    received=received, lost=lost, latency=lat, bytes=Path(summary.path).stat().st_size
                    if Path(summary.path).is_file() else sum(f.stat().st_size for f in Path(summary.path).iterdir()))
    finally:
        rclpy.try_shutdown(context=context)


def bench_ros(quick: bool, recorder: bool) -> None:
    import rclpy
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.randint(101, 200)))
    rclpy.init()
    ceiling = _ceiling(2.0 if quick else 4.0)
    rclpy.shutdown()
    n = 60 if quick else 200
    with tempfile.TemporaryDirectory() as tmp:
        ev = _bringup_run(n, 1e-3, 0.0, os.path.join(tmp, "events"))
        full = _bringup_run(n, 200.0, 30.0, os.path.join(tmp, "full"))
    print("== ROS: rclpy ceiling and the bringup (sim + planner + recorder, lock-step) ==")
    print(f"  ceiling: bare loop building and publishing the sim's types {ceiling:8.0f} msgs/s")
    for name, r in (("events only", ev), ("default state rate 200 Hz", full)):
        lat = r["latency"] * 1e3
        rate = r["messages"] / r["wall"]
        print(f"  {name}:")
        print(f"    strides/s {r['strides'] / r['wall']:8.1f}   real-time factor {r['sim_time'] / r['wall']:6.2f}   "
              f"msgs/s {rate:8.0f} = {rate / ceiling:5.1%} of the ceiling (target >= 50 %)")
        print(f"    planner latency apex -> command: median {np.median(lat):.3f} ms, p99 "
              f"{np.percentile(lat, 99):.3f} ms (target <= 5 ms)")
        print(f"    recorder: {r['messages']} written, {r['received']} received, {r['lost']} lost (target 0)")
    if recorder:
        r = full
        minute = r["bytes"] / r["sim_time"] * 60.0
        print("== recorder at the bringup's top speed ==")
        print(f"  sustained {r['messages'] / r['wall']:8.0f} msgs/s, {r['bytes'] / r['wall'] / 1e6:6.2f} MB/s written "
              f"(published {r['received'] / r['wall']:8.0f} msgs/s)")
        print(f"  bag size per simulated minute: {minute / 1e6:.2f} MB (zstd)")
