"""The planner's compiled stance kernel at its start (nodes.planner.kernel): compiled in a
thread on a first start (an empty numba cache), loaded on the next, said so in the log
with how long it took; meanwhile the planner plans with the kernel's interpreted code,
the same commands.  Where no cache directory is writable the kernel module says
so instead of failing.  The planner runs as its own process, as `ros2 run` starts it."""

import os
import re
import subprocess
import sys
import time

import pytest
from support.processes import Process, check_exits, stop_all

pytestmark = [pytest.mark.ros, pytest.mark.slow]

COMPILED = re.compile(
    r"stance kernel compiled in (\d+\.\d) s \((\d+\.\d) s of CPU\), cached in (\S+)"
)


def _apex(speed: float, height: float, t: float):
    from nav_msgs.msg import Odometry

    msg = Odometry()
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(t), int((t - int(t)) * 1e9)
    msg.header.frame_id, msg.child_frame_id = "world", "body"
    msg.pose.pose.position.z = height
    msg.twist.twist.linear.x = speed
    return msg


def test_first_start_plans_while_compiling_the_same_numbers_the_next_loads(tmp_path):
    """While the kernel compiles, the planner answers apexes with its interpreted code:
    the commands equal the table's plan on the compiled kernel bit for bit."""
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Float64
    from support.domains import ros_context

    from slip_ros.planning.table import LookupTable
    from slip_ros.resources import DEFAULT_TABLE, config_file

    table = LookupTable.load(config_file(DEFAULT_TABLE))
    apexes = [(1.0, 0.35), (1.3, 0.40)]
    expected = [table.plan("run", v, h).angle for v, h in apexes]  # the compiled kernel
    cache = tmp_path / "numba_cache"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    domain = int(os.environ["ROS_DOMAIN_ID"])
    angles = []
    with ros_context(domain) as context:
        node = rclpy.create_node("kernel_watch", context=context)
        node.create_subscription(
            Float64, "/slip/touchdown_angle", lambda m: angles.append(m.data), 10
        )
        apex_pub = node.create_publisher(Odometry, "/slip/apex", 10)
        spin = SingleThreadedExecutor(context=context)
        spin.add_node(node)
        first = Process(tmp_path, "planner", "--ros-args", "-p", "wait_for_subscribers:=1", env=env)
        try:
            deadline = time.monotonic() + 180
            # the gate opens at once (this node subscribes): /slip/apex is subscribed while
            # the kernel still compiles
            while apex_pub.get_subscription_count() == 0:
                assert first.popen.poll() is None, first.output()
                assert time.monotonic() < deadline, first.output()
                spin.spin_once(timeout_sec=0.05)
            for k, (v, h) in enumerate(apexes):
                assert not COMPILED.search(first.output()), "compiled before the apex"
                apex_pub.publish(_apex(v, h, 0.4 * k))
                while len(angles) <= k:
                    assert time.monotonic() < deadline, first.output()
                    spin.spin_once(timeout_sec=0.05)
            first.wait_output("stance kernel compiled in", timeout=180)
        finally:
            check_exits(stop_all([first]))
            spin.shutdown()
        node.destroy_node()
    out = first.output()
    assert angles == expected, (angles, expected)
    assert "compiling the stance kernel (the first start after an install" in out, out
    assert "interpreted code plans until the compiled one is ready (the same numbers)" in out
    assert out.index("compiling the stance kernel") < out.index("stance kernel compiled"), out
    assert "subscribers matched" in out, out
    seconds, cpu, where = COMPILED.search(out).groups()
    assert float(seconds) > 0 and float(cpu) > 0 and where.startswith(str(cache)), out

    second = Process(tmp_path, "planner", env=env)  # no gate: ready when built
    try:
        second.wait_output("stance kernel loaded from", timeout=120)
    finally:
        check_exits(stop_all([second]))
    out = second.output()
    assert f"stance kernel loaded from {where} in " in out and "compiling" not in out, out


def test_no_writable_cache_directory_is_said_not_a_crash():
    """numba refuses ``cache=True`` outright where it finds no writable cache directory
    (here: no cache locator at all); the kernel is then compiled uncached, with the reason."""
    code = (
        "import warnings; warnings.simplefilter('always')\n"
        "from slip_ros.model import stance_jit as k\n"
        "print('PROBLEM', k.CACHE_PROBLEM)\n"
    )
    env = dict(os.environ, NUMBA_CACHE_LOCATOR_CLASSES="IPythonCacheLocator")
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert "PROBLEM no writable cache directory" in done.stdout, done.stdout
    assert "NUMBA_CACHE_DIR" in done.stdout and "RuntimeWarning" in done.stderr, done.stderr
    done = subprocess.run(
        [
            sys.executable,
            "-c",
            "from slip_ros.model import stance_jit as k; print(k.CACHE_PROBLEM)",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.stdout.strip() == "None", done.stdout + done.stderr
