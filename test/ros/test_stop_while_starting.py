"""A Ctrl-C that lands while a node still imports (rclpy loaded, the rest of its modules
not yet): the process ends at once, exit 0, no traceback; through ``python -m`` and the
pip command ``slip-ros``."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time

import pytest
from support.domains import quiet_domain_id
from support.processes import node_command

pytestmark = pytest.mark.ros

#: the extension module rclpy loads first: mapped once the node's imports are under way
RCLPY_LIBRARY = "_rclpy_pybind11"


def _mapped(pid: int, name: str) -> bool:
    try:
        with open(f"/proc/{pid}/maps") as maps:
            return name in maps.read()
    except OSError:  # the process is gone (or re-executing)
        return False


def _interrupted_while_importing(command: list[str]) -> tuple[int, str, float]:
    env = dict(os.environ, ROS_DOMAIN_ID=str(quiet_domain_id(150, 160)), PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        command,
        env=env,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 60
        while not _mapped(proc.pid, RCLPY_LIBRARY):
            assert proc.poll() is None, proc.communicate()[0]
            assert time.monotonic() < deadline, "rclpy never loaded"
            time.sleep(0.002)
        os.killpg(proc.pid, signal.SIGINT)
        t0 = time.monotonic()
        out = proc.communicate(timeout=30)[0]
        return proc.returncode, out, time.monotonic() - t0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


@pytest.mark.parametrize("name", ["sim", "planner", "recorder"])
def test_ctrl_c_while_importing_python_m(name):
    code, out, took = _interrupted_while_importing(node_command(name))
    assert code == 0 and "Traceback" not in out and "KeyboardInterrupt" not in out, (code, out)
    assert took < 5.0, took


def test_ctrl_c_while_importing_slip_ros_command():
    slip_ros = shutil.which("slip-ros") or os.path.join(os.path.dirname(sys.executable), "slip-ros")
    code, out, took = _interrupted_while_importing([slip_ros, "sim"])
    assert code == 0 and "Traceback" not in out and "KeyboardInterrupt" not in out, (code, out)
    assert took < 5.0, took
