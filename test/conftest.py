"""The fixtures the tests share; the helpers they import are in support/."""

from pathlib import Path

import pytest
from support.colcon import colcon_build, require_ros2cli
from support.domains import quiet_domain_id
from support.ros2cli import RosCli


@pytest.fixture(scope="session")
def colcon_workspace(tmp_path_factory) -> Path:
    """One `colcon build` of the repository per test session (a workspace with src/ and
    install/), shared by the layout and the ros2 CLI tests."""
    ws = tmp_path_factory.mktemp("colcon_ws")
    done = colcon_build(ws)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return ws


@pytest.fixture(scope="module")
def ros_cli(request, tmp_path_factory):
    """RosCli on a quiet ROS domain (101..119) for one test module; skipped (failed under
    CI=true) without the ros2 command line."""
    require_ros2cli()
    cli = RosCli(
        request.getfixturevalue("colcon_workspace"),
        quiet_domain_id(),
        tmp_path_factory.mktemp("ros2cli_logs"),
    )
    try:
        yield cli
    finally:
        cli.close()
