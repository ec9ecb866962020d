"""Every executable stopped as users, process managers and `ros2 launch` stop it:
`ros2 run slip_ros sim | planner | recorder | replay | bringup`, each in its own process group,
stopped by Ctrl-C (SIGINT to the group), Ctrl-C twice (the second while it closes, as
`ros2 launch` sends its own after the terminal's), SIGTERM to the node (`kill PID`), and
SIGINT then SIGTERM after SIGTERM until it has ended (launch's escalation, at any
moment of the shutdown).  Each must finish its work (the recorder and the bringup close
their bag with its summary), exit 0 within 5 s of the first signal (a generous guard: about 0.5 s
here) and say nothing of an error.

The four stops of one executable run side by side, each in a namespace of its own.
Uses the session's colcon workspace and the ros2 CLI (skipped without it, failed without
it under CI=true), one quiet ROS domain for the module.
"""

import os
import sys
import time

import pytest
from support.stopping import EXIT_GUARD, child_pid, mcap_summary, stop_timed, wait_for_output

pytestmark = pytest.mark.ros

#: how a process is stopped (support.stopping.stop_timed): "INT" to the process group
#: (the terminal's Ctrl-C reaches `ros2 run` and the node), "TERM" to the node itself
#: (`ros2 run` would die of it without waiting for its node, as a shell does); "TERM..."
#: again and again until the process has ended: a SIGTERM at any moment of its shutdown
STOPS = {
    "sigint": ("INT",),
    "sigint_twice": ("INT", "INT"),
    "sigterm": ("TERM",),
    "sigint_then_sigterms": ("INT", "TERM..."),
}
#: the line each executable logs once it runs (after that, 0.5 s of work before the stop)
RUNNING = {
    "sim": "Fast DDS profile",
    "planner": "Fast DDS profile",
    "recorder": "recording ",
    "replay": "replaying",
    "bringup": "Fast DDS profile",
}


@pytest.fixture(scope="module")
def replay_bag(tmp_path_factory):
    """A 1 s bag of /clock and /slip/state at 200 Hz (replayed in a loop until stopped)."""
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    from slip_ros.bag import BagWriter

    path = tmp_path_factory.mktemp("stop") / "bag"
    with BagWriter(
        path, {"/clock": "rosgraph_msgs/msg/Clock", "/slip/state": "nav_msgs/msg/Odometry"}
    ) as writer:
        for i in range(200):
            t = i * 5_000_000
            clock, state = Clock(), Odometry()
            clock.clock.sec, clock.clock.nanosec = divmod(t, 1_000_000_000)
            state.header.stamp = clock.clock
            state.pose.pose.position.x = 0.001 * i
            writer.write("/clock", serialize_message(clock), t, sequence=i + 1)
            writer.write("/slip/state", serialize_message(state), t, sequence=i + 1)
    return path


@pytest.mark.parametrize("executable", ["recorder", "replay", "sim", "planner", "bringup"])
def test_every_stop_is_a_clean_exit(ros_cli, tmp_path, replay_bag, executable):
    procs = {}
    for mode in STOPS:
        args = f"--ros-args -r __ns:=/{mode}"
        if executable in ("recorder", "bringup"):
            args += f" -p output:={tmp_path / mode}"
        elif executable == "replay":
            args = f"{replay_bag} --loop --delay 0 " + args
        procs[mode] = ros_cli.start(
            f"ros2 run slip_ros {executable} {args}", f"{executable}_{mode}"
        )
    for proc in procs.values():
        wait_for_output(proc, RUNNING[executable])
    pids = {mode: child_pid(proc, f"lib/slip_ros/{executable}") for mode, proc in procs.items()}
    time.sleep(0.5)  # the work goes on a moment before the stop
    took = {mode: stop_timed(procs[mode], signals, pids[mode]) for mode, signals in STOPS.items()}
    for mode, proc in procs.items():
        out = proc.output()
        where = (
            f"{executable} stopped by {mode}: exit {proc.popen.returncode} after {took[mode]:.2f} s"
        )
        left = getattr(proc, "left", "")
        assert proc.popen.returncode == 0 and not proc.killed, f"{where}\n{left}\n{out[-3000:]}"
        assert took[mode] < EXIT_GUARD, f"{where}\n{out[-3000:]}"
        assert "[ros2run]" not in out and "Traceback" not in out, f"{where}\n{out[-3000:]}"
        assert "ERROR" not in out and "[WARN]" not in out, f"{where}\n{out[-3000:]}"
        if executable in ("recorder", "bringup"):
            assert "closed bag" in out, f"{where}\n{out[-3000:]}"
            summary = mcap_summary(tmp_path / mode)
            assert summary is not None and summary.statistics is not None, where
        elif executable == "replay":
            assert "published " in out, f"{where}\n{out[-3000:]}"
    print(", ".join(f"{mode} {t:.2f} s" for mode, t in took.items()))
