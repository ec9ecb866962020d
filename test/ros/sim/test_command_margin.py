"""The real-time command window under load: the mechanisms that give it its margin.

bench/bench_margin.py measures the margin over DDS beside `ros2` command-line calls; a
zero-fallback count under load is not asserted here (on a 2-core machine shared with
other test runs the load is not bounded).  These tests check what gives the margin:

* the sim's and the planner's processes (started as `ros2 run` starts them) use no Fast
  DDS shared memory, whose port locks other processes can hold a write up with, and still
  exchange apexes and commands (over loopback UDP);
* an apex published late (the sim behind wall time) still gives the command the whole
  descent: the pacing restarts from the apex's publication;
* a command arrives when DDS received it, and one received before the open window's
  apex went out belongs to no window.
"""

import threading
import time
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402
from support.probe import Probe  # noqa: E402
from support.processes import Process, ros_args  # noqa: E402
from support.robot import fixed_point  # noqa: E402
from support.waiting import wait_for  # noqa: E402

from slip_ros.nodes.sim.commands import CommandArbiter  # noqa: E402
from slip_ros.nodes.sim.control import Control  # noqa: E402

pytestmark = pytest.mark.ros

#: environment that would give the processes another transport setup than the shipped one
FOREIGN = (
    "FASTRTPS_DEFAULT_PROFILES_FILE",
    "FASTDDS_DEFAULT_PROFILES_FILE",
    "FASTDDS_BUILTIN_TRANSPORTS",
    "ROS_AUTOMATIC_DISCOVERY_RANGE",
    "ROS_LOCALHOST_ONLY",
)


def shared_memory_maps(pid: int) -> list[str]:
    """The Fast DDS shared-memory segments and ports a process has mapped."""
    lines = Path(f"/proc/{pid}/maps").read_text().splitlines()
    return sorted({line.split()[-1] for line in lines if "/dev/shm/fastrtps_" in line})


@pytest.mark.usefixtures("domains")  # ROS_DOMAIN_ID for the probe and the processes
def test_sim_and_planner_processes_use_no_shared_memory(tmp_path, monkeypatch):
    for name in FOREIGN:
        monkeypatch.delenv(name, raising=False)
    probe = Probe()
    applied = []
    lock = threading.Lock()

    def on_diagnostics(msg):
        with lock:
            applied.extend(
                {kv.key: kv.value for kv in s.values}
                for s in msg.status
                if s.name == "sim: command" and s.level == DiagnosticStatus.OK
            )

    probe.node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 1000)
    planner = Process(tmp_path, "planner")
    sim = Process(tmp_path, "sim", *ros_args(wait_for_subscribers=1))
    try:
        # real time (the default): the planner's commands reach the sim in their windows
        wait_for(lambda: len(applied) >= 5, 60.0, "5 commands applied")
        for proc in (sim, planner):
            assert proc.popen.poll() is None, proc.output()
            assert shared_memory_maps(proc.popen.pid) == [], proc.output()
        assert "UDPv4 only" in planner.output() and "UDPv4 only" in sim.output()
        with lock:
            assert all(float(v["margin_s"]) > 0.0 for v in applied), applied
    finally:
        for proc in (sim, planner):
            proc.stop()
        probe.close()


def test_a_late_apex_still_gives_the_command_the_whole_descent(harness):
    """Each apex from the second on is published 0.2 s after it was due (longer than the
    0.125 s descent): the command, sent at once on the apex, still applies."""
    gamma = fixed_point()
    h = harness(
        {"real_time_factor": 1.0, "max_strides": 5, "state_rate": 100.0}, policy=lambda i, m: gamma
    )
    stepper = h.sim.stepper
    publish_apex = stepper.publish_apex

    def late(open_window):
        if stepper.hopper.index > 0:
            time.sleep(0.2)  # the sim behind wall time at this apex
        publish_apex(open_window)

    stepper.publish_apex = late
    h.run(timeout=30)
    wait_for(lambda: len(h.rec.statuses("sim: stride")) >= 5, 10.0, "5 stride reports")
    warn = [s.message for s in h.rec.statuses("sim: command", DiagnosticStatus.WARN)]
    assert warn == [], warn
    applied = [h.rec.values(s) for s in h.rec.statuses("sim: command", DiagnosticStatus.OK)]
    assert len(applied) == 5 and all(float(v["margin_s"]) > 0.0 for v in applied), applied


def test_a_command_received_before_its_window_opened_belongs_to_none():
    box = CommandArbiter(Control(), diagnose=lambda *status: None)
    for _ in range(7):
        box.open_window(True, stride=0, t=0.0)  # window 7 opened just now
    received = time.time_ns()
    box.on_command(Float64(data=0.1), {"received_timestamp": received - 50_000_000})
    box.on_command(Float64(data=0.2), {"received_timestamp": time.time_ns()})
    box.on_command(Float64(data=0.3), {})  # no reception time: now
    first, second, third = box.commands
    assert (first.window, second.window, third.window) == (None, 7, 7)
    assert first.wall < box.apex_wall <= second.wall <= third.wall
    assert [c.value for c in box.take()] == [0.2, 0.3]
    assert [c.value for c in box.commands] == [0.1]  # reported late at the next apex
