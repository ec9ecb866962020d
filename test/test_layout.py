"""The package installs as a real ament_python package (colcon) and as a pip package.

colcon: build in a temporary workspace, then *source install/setup.bash* (as a user
does) and check that the ament index knows the package, that every node executable sits
in lib/slip_ros and starts, that the shipped data is found from the install, and that
the installed launch file (read with stand-ins for launch/launch_ros, which cannot be
installed here) names those executables and the installed parameter file.
pip: a non-editable install into a target directory carries config/ as package data.
"""
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXECUTABLES = ["sim", "planner", "recorder", "replay", "analyze", "bringup", "slip-ros"]


LAUNCH_CHECK = """python - <<'PY'
# The installed launch file, read with stand-ins for launch / launch_ros (not installable
# here): it must name executables that exist in lib/slip_ros and the installed params file.
import os, runpy, sys, types, yaml
from ament_index_python.packages import get_package_share_directory, get_package_prefix
class Made:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs
kinds = {name: type(name, (Made,), {}) for name in
         ("LaunchDescription", "DeclareLaunchArgument", "IfCondition", "LaunchConfiguration", "Node")}
for module, names in (("launch", ["LaunchDescription"]), ("launch.actions", ["DeclareLaunchArgument"]),
                      ("launch.conditions", ["IfCondition"]),
                      ("launch.substitutions", ["LaunchConfiguration"]),
                      ("launch_ros", []), ("launch_ros.actions", ["Node"])):
    m = sys.modules[module] = types.ModuleType(module)
    m.__dict__.update({n: kinds[n] for n in names})
share, prefix = get_package_share_directory('slip_ros'), get_package_prefix('slip_ros')
ld = runpy.run_path(os.path.join(share, 'launch', 'slip.launch.py'))['generate_launch_description']()
entities = ld.args[0]
nodes = [e for e in entities if isinstance(e, kinds["Node"])]
defaults = {e.args[0]: e.kwargs["default_value"] for e in entities
            if isinstance(e, kinds["DeclareLaunchArgument"])}
assert sorted(n.kwargs["executable"] for n in nodes) == ["planner", "recorder", "sim"], nodes
for n in nodes:
    exe = os.path.join(prefix, 'lib', 'slip_ros', n.kwargs["executable"])
    assert n.kwargs["package"] == "slip_ros" and n.kwargs["name"] == n.kwargs["executable"]
    assert os.access(exe, os.X_OK), exe
    assert n.kwargs["parameters"][0].args == ("params_file",)
params = defaults["params_file"]
assert params == os.path.join(share, 'config', 'slip.yaml') and os.path.isfile(params), params
assert yaml.safe_load(open(params))["/**"]["ros__parameters"]["state_rate"] > 0
recorder = next(n for n in nodes if n.kwargs["executable"] == "recorder")
assert recorder.kwargs["condition"].args[0].args == ("record",) and defaults["record"] == "true"
print('LAUNCH-OK')
PY
"""


def _copy_package(dst: Path) -> Path:
    files = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"],
                           cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    pkg = dst / "src" / "slip_ros"
    for f in files:
        if not (ROOT / f).is_file():
            continue
        (pkg / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, pkg / f)
    return pkg


def _env():
    env = dict(os.environ)
    env["AMENT_PREFIX_PATH"] = sys.prefix
    env.pop("COLCON", None)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    return env


def test_package_xml_is_valid_format_3():
    from catkin_pkg.package import parse_package
    pkg = parse_package(str(ROOT / "package.xml"))      # raises on invalid content
    pkg.validate()
    assert pkg.package_format == 3 and pkg.name == "slip_ros"
    assert pkg.get_build_type() == "ament_python"
    deps = {d.name for d in pkg.exec_depends}
    for needed in ("rclpy", "std_msgs", "std_srvs", "nav_msgs", "sensor_msgs", "geometry_msgs",
                   "visualization_msgs", "diagnostic_msgs", "rosgraph_msgs"):
        assert needed in deps
    assert ET.parse(ROOT / "package.xml").getroot().get("format") == "3"


@pytest.mark.parametrize("symlink", [False, True], ids=["install", "symlink-install"])
def test_colcon_build_and_source(tmp_path, symlink):
    _copy_package(tmp_path)
    cmd = [sys.executable, "-m", "colcon", "build", "--event-handlers", "console_direct-"]
    if symlink:
        cmd.append("--symlink-install")
    done = subprocess.run(cmd, cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    lib = tmp_path / "install" / "slip_ros" / "lib" / "slip_ros"
    for exe in EXECUTABLES:
        assert (lib / exe).is_file(), f"{exe} missing from {lib}: {sorted(os.listdir(lib))}"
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
{LAUNCH_CHECK}for exe in {' '.join(EXECUTABLES)}; do
  "$(python -c "from ament_index_python.packages import get_package_prefix as p; print(p('slip_ros'))")/lib/slip_ros/$exe" --help > /dev/null
done
echo ALL-OK
"""
    env = _env()
    done = subprocess.run(["bash", "-c", script], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0 and "ALL-OK" in done.stdout, done.stdout[-3000:] + done.stderr[-3000:]
    assert "LAUNCH-OK" in done.stdout
    assert str(tmp_path / "install" / "slip_ros") in done.stdout


def test_pip_install_carries_data(tmp_path):
    target = tmp_path / "site"
    build = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
                            "--target", str(target), str(ROOT)], capture_output=True, text=True,
                           timeout=300, cwd=tmp_path)
    assert build.returncode == 0, build.stderr[-3000:]
    env = {k: v for k, v in os.environ.items() if k != "AMENT_PREFIX_PATH"}
    env["PYTHONPATH"] = str(target)
    code = ("import slip_ros.resources as r, sys; p = r.config_file('paper_robot_table.npz'); "
            "q = r.config_file('slip.yaml'); print(p); print(q)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert all(line.startswith(str(target)) for line in done.stdout.split()), done.stdout
    # only the one command goes on the user's PATH with pip
    scripts = os.listdir(target / "bin")
    assert scripts == ["slip-ros"], scripts
