"""The planner's compiled stance kernel at its start (nodes.planner.kernel): compiled in a
thread on a first start (an empty numba cache), loaded on the next, said so in the log
with how long it took; with the start gate the planner subscribes to /slip/apex only
once the kernel is ready.  Where no cache directory is writable the kernel module says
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


def test_first_start_compiles_and_says_so_the_next_loads(tmp_path):
    import rclpy
    from std_msgs.msg import Float64
    from support.domains import ros_context

    cache = tmp_path / "numba_cache"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    domain = int(os.environ["ROS_DOMAIN_ID"])
    with ros_context(domain) as context:
        node = rclpy.create_node("kernel_watch", context=context)
        node.create_subscription(Float64, "/slip/touchdown_angle", lambda m: None, 10)
        first = Process(tmp_path, "planner", "--ros-args", "-p", "wait_for_subscribers:=1", env=env)
        try:
            deadline = time.monotonic() + 180
            while not COMPILED.search(first.output()):
                assert first.popen.poll() is None, first.output()
                assert time.monotonic() < deadline, first.output()
                # the gate opened at once (this node subscribes), the kernel is compiling:
                # no subscription to /slip/apex yet
                assert node.count_subscribers("/slip/apex") == 0, first.output()
                time.sleep(0.05)
            first.wait_output("the stance kernel ready", timeout=30)
            deadline = time.monotonic() + 30
            while node.count_subscribers("/slip/apex") == 0:
                assert time.monotonic() < deadline, "no /slip/apex subscription after the kernel"
                time.sleep(0.05)
        finally:
            check_exits(stop_all([first]))
        node.destroy_node()
    out = first.output()
    assert "compiling the stance kernel (the first start after an install" in out, out
    assert out.index("compiling the stance kernel") < out.index("stance kernel compiled"), out
    assert "subscribers matched" in out and "waiting for the stance kernel" in out, out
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
