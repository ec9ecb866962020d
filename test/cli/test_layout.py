"""The package installs as a real ament_python package (colcon) and as a pip package.

colcon: the session's build (the colcon_workspace fixture) and a --symlink-install build,
then *source install/setup.bash* (as a user does): the ament index knows the package,
every node executable sits in lib/slip_ros and starts, the shipped data is found from
the install.  The launch file is run for real by test_ros2_launch.py.
pip: a non-editable install into a target directory carries config/ as package data.
"""

import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from support.colcon import colcon_build, colcon_env

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[2]
EXECUTABLES = ["sim", "planner", "recorder", "replay", "analyze", "bringup"]


def test_package_xml_is_valid_format_3():
    from catkin_pkg.package import parse_package

    pkg = parse_package(str(ROOT / "package.xml"))  # raises on invalid content
    pkg.validate()
    assert pkg.package_format == 3 and pkg.name == "slip_ros"
    assert pkg.get_build_type() == "ament_python"
    deps = {d.name for d in pkg.exec_depends}
    for needed in (
        "rclpy",
        "std_msgs",
        "std_srvs",
        "nav_msgs",
        "sensor_msgs",
        "geometry_msgs",
        "visualization_msgs",
        "diagnostic_msgs",
        "rosgraph_msgs",
    ):
        assert needed in deps
    assert ET.parse(ROOT / "package.xml").getroot().get("format") == "3"


@pytest.fixture(params=[False, True], ids=["install", "symlink-install"])
def built(request, tmp_path):
    if not request.param:
        return request.getfixturevalue("colcon_workspace")
    done = colcon_build(tmp_path, "--symlink-install")
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return tmp_path


def test_colcon_build_and_source(built):
    lib = built / "install" / "slip_ros" / "lib" / "slip_ros"
    assert sorted(os.listdir(lib)) == sorted(EXECUTABLES), (
        f"lib/slip_ros holds {sorted(os.listdir(lib))}, expected the node executables {EXECUTABLES}"
    )
    # Everything below runs after `source install/setup.bash`, as a user would.
    script = f"""
set -e
source install/setup.bash
python - <<'PY'
from ament_index_python.packages import get_package_share_directory, get_package_prefix
import os
share = get_package_share_directory('slip_ros')
assert os.path.isfile(os.path.join(share, 'package.xml')), share
assert os.path.isfile(os.path.join(share, 'config', 'slip.yaml')), share
assert os.path.isfile(os.path.join(share, 'config', 'paper_robot_table.npz')), share
from slip_ros.resources import config_file
path = config_file('paper_robot_table.npz')
assert str(path).startswith(share), (path, share)
print('PREFIX', get_package_prefix('slip_ros'))
PY
prefix="$(python -c "from ament_index_python.packages import get_package_prefix as p
print(p('slip_ros'))")"
for exe in {" ".join(EXECUTABLES)}; do
  "$prefix/lib/slip_ros/$exe" --help > /dev/null
done
echo ALL-OK
"""
    done = subprocess.run(
        ["bash", "-c", script],
        cwd=built,
        env=colcon_env(),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0 and "ALL-OK" in done.stdout, (
        done.stdout[-3000:] + done.stderr[-3000:]
    )
    assert str(built / "install" / "slip_ros") in done.stdout


def test_pip_install_carries_data(tmp_path):
    target = tmp_path / "site"
    build = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "-q",
            "--no-deps",
            "--no-build-isolation",
            "--target",
            str(target),
            str(ROOT),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert build.returncode == 0, build.stderr[-3000:]
    env = {k: v for k, v in os.environ.items() if k != "AMENT_PREFIX_PATH"}
    env["PYTHONPATH"] = str(target)
    code = (
        "import slip_ros.resources as r, sys; p = r.config_file('paper_robot_table.npz'); "
        "q = r.config_file('slip.yaml'); print(p); print(q)"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=tmp_path
    )
    assert done.returncode == 0, done.stderr
    assert all(line.startswith(str(target)) for line in done.stdout.split()), done.stdout
    # only the one command goes on the user's PATH with pip
    scripts = os.listdir(target / "bin")
    assert scripts == ["slip-ros"], scripts
