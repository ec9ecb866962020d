"""The ros2 command line kit and a colcon workspace of the repository."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


VENV_BIN = Path(sys.executable).parent


ROS2_ENV = VENV_BIN / "ros2-env.sh"  # written by ../shared/ros2cli/install.sh


GET_ROS2CLI = (
    "the ros2 command line is not installed in this venv: run "
    "`bash ../shared/ros2cli/install.sh --colcon .venv && source .venv/bin/ros2-env.sh` "
    "(scripts/run-tests.sh does it when ../shared/ros2cli exists), or run the tests "
    "with a sourced ROS 2 Jazzy install"
)


def ros2cli_missing() -> str | None:
    """None when `ros2` (with ros2launch) and colcon can be run from this venv, else why not."""
    if not (shutil.which("ros2", path=f"{VENV_BIN}{os.pathsep}{os.environ.get('PATH', '')}")):
        return GET_ROS2CLI
    for module in ("ros2cli", "launch_ros", "ros2launch", "colcon_core"):
        try:
            __import__(module)
        except ImportError:
            return f"{module} does not import; {GET_ROS2CLI}"
    return None


def require_ros2cli() -> None:
    """Skip (a user's clone) or, under CI=true, fail when the ros2 CLI is not there."""
    reason = ros2cli_missing()
    if reason:
        if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail(f"CI must run the ros2 CLI tests: {reason}", pytrace=False)
        pytest.skip(reason)


def copy_package(dst: Path) -> Path:
    """The repository's files (tracked and untracked, not ignored) as DST/src/slip_ros."""
    files = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    pkg = dst / "src" / "slip_ros"
    for f in files:
        if not (ROOT / f).is_file():
            continue
        (pkg / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, pkg / f)
    return pkg


def colcon_env() -> dict:
    """This venv as the underlay (the ROS 2 wheels keep the ament index in its share/)."""
    env = dict(os.environ)
    env["AMENT_PREFIX_PATH"] = sys.prefix
    env.pop("COLCON", None)
    env["PATH"] = str(VENV_BIN) + os.pathsep + env.get("PATH", "")
    return env


def colcon_build(ws: Path, *extra: str) -> subprocess.CompletedProcess:
    copy_package(ws)
    cmd = [sys.executable, "-m", "colcon", "build", "--event-handlers", "console_direct-", *extra]
    return subprocess.run(
        cmd, cwd=ws, env=colcon_env(), capture_output=True, text=True, timeout=300
    )


def user_shell(command: str) -> list[str]:
    """bash -c with the ROS environment and the workspace's install/setup.bash sourced, as a
    user's shell has them (run with cwd = the workspace)."""
    prelude = f"source {ROS2_ENV} && " if ROS2_ENV.is_file() else ""
    return ["bash", "-c", f"{prelude}source install/setup.bash && {command}"]
