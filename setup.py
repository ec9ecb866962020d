"""slip_ros: an ament_python package that also installs with plain pip.

colcon (native ROS 2 Jazzy): the node executables (only they) go to lib/slip_ros for
`ros2 run`, package.xml, config/ and launch/ to share/slip_ros, plus the ament index marker;
the planner's compiled stance kernel is built into the install tree (numba's cache).
pip: one command, `slip-ros`, with the nodes as subcommands; ROS 2 itself comes from
the `ros` extra (pinned PyPI wheels) or from a sourced ROS install.
"""

import os
import subprocess
import sys
from glob import glob

from setuptools import find_packages, setup
from setuptools.command.install import install

PACKAGE = "slip_ros"
NODES = ["sim", "planner", "recorder", "replay", "analyze", "bringup"]
OFFLINE = {"analyze"}  # executables whose verb lives in slip_ros.cli
HERE = os.path.dirname(os.path.realpath(__file__))  # colcon --symlink-install links setup.py
ROS_WHEELS = [
    line.strip()
    for line in open(os.path.join(HERE, "requirements-ros.txt"))
    if line.strip() and not line.startswith("#")
]


def compile_kernel(lib: str) -> None:
    """Compile the stance kernel of the package installed in ``lib`` into numba's cache
    (``__pycache__`` beside it), in a fresh interpreter: the first planner start after
    the build loads it (about 0.2 s) instead of compiling it (about 3 s of CPU).  A
    failure is reported and leaves the compilation to the first start."""
    code = (
        "from slip_ros.model import stance_jit as k; k.warm_up(); "
        "print(k.CACHE_PROBLEM or k.run_stances.stats.cache_path)"
    )
    env = dict(os.environ, PYTHONPATH=lib + os.pathsep + os.environ.get("PYTHONPATH", ""))
    try:
        done = subprocess.run(
            [sys.executable, "-c", code], cwd=lib, env=env, capture_output=True, text=True
        )
    except OSError as exc:
        done = subprocess.CompletedProcess(exc.filename, 1, "", str(exc))
    if done.returncode == 0:
        print(f"slip_ros: stance kernel compiled: {done.stdout.strip()}")
    else:
        reason = (done.stderr.strip().splitlines() or ["no output"])[-1]
        print(
            f"slip_ros: the stance kernel was not compiled at build time ({reason}); "
            "the planner compiles it at its first start",
            file=sys.stderr,
        )


class InstallCompiled(install):
    """``setup.py install`` (what colcon build runs), then the stance kernel compiled in
    the install tree."""

    def run(self):
        super().run()
        compile_kernel(os.path.abspath(self.install_lib))


commands = {}
if os.environ.get("COLCON"):
    # colcon sets COLCON=1 while it builds: then the node names, and only they, go to
    # lib/slip_ros (see setup.cfg), which is what `ros2 run` / `ros2 pkg executables`
    # list; the offline tools stay reachable as `python -m slip_ros.cli <command>`.
    scripts = [
        f"{name} = slip_ros.cli.{name}:main"
        if name in OFFLINE
        else f"{name} = slip_ros.nodes.entry:{name}"  # a Ctrl-C while it imports: quiet
        for name in NODES
    ]
    # the install tree is where the nodes run from: their compiled kernel goes there too
    # (a --symlink-install build runs the source tree's and compiles at the first start)
    commands["install"] = InstallCompiled
else:
    # pip: one command on the user's PATH, the nodes as its subcommands; a wheel carries
    # no compiled code (numba's cache is built for this machine's CPU)
    scripts = ["slip-ros = slip_ros.cli:main"]

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]) + ["slip_ros.config"],
    package_dir={"slip_ros.config": "config"},
    package_data={"slip_ros.config": ["*.yaml", "*.npz"], "slip_ros.nodes": ["*.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", sorted(glob("config/*.yaml") + glob("config/*.npz"))),
        ("share/" + PACKAGE + "/launch", sorted(glob("launch/*.launch.py"))),
    ],
    python_requires=">=3.10",
    install_requires=[
        "setuptools",
        "numpy>=1.24",
        "scipy>=1.10",
        "numba>=0.60",
        "matplotlib>=3.7",
        "pyyaml>=6",
        "tqdm>=4.60",
        "mcap>=1.2,<2",
        "mcap-ros2-support>=0.5,<1",
        "zstandard>=0.21",
    ],
    extras_require={
        "ros": ROS_WHEELS,
        "test": [
            "pytest>=7",
            "rosbags>=0.10,<0.12",
            "colcon-common-extensions>=0.3",
            "setuptools<80",
            "ruff>=0.15,<0.18",
            "pytest-xdist>=3.5,<4",
        ],
    },
    zip_safe=False,
    maintainer="slip_ros maintainers",
    maintainer_email="maintainers@slip-ros.dev",
    description="SLIP hopper simulator and 2nd-order fixed-point planner for ROS 2 Jazzy",
    license="Apache-2.0",
    entry_points={"console_scripts": scripts},
    cmdclass=commands,
)
