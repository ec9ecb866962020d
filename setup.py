"""slip_ros: an ament_python package that also installs with plain pip.

colcon (native ROS 2 Jazzy): the node executables (only they) go to lib/slip_ros for
`ros2 run`, package.xml, config/ and launch/ to share/slip_ros, plus the ament index marker.
pip: one command, `slip-ros`, with the nodes as subcommands; ROS 2 itself comes from
the `ros` extra (pinned PyPI wheels) or from a sourced ROS install.
"""

import os
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "slip_ros"
NODES = ["sim", "planner", "recorder", "replay", "analyze", "bringup"]
OFFLINE = {"analyze"}  # executables whose verb lives in slip_ros.cli
HERE = os.path.dirname(os.path.realpath(__file__))  # colcon --symlink-install links setup.py
ROS_WHEELS = [
    line.strip()
    for line in open(os.path.join(HERE, "requirements-ros.txt"))
    if line.strip() and not line.startswith("#")
]

if os.environ.get("COLCON"):
    # colcon sets COLCON=1 while it builds: then the node names, and only they, go to
    # lib/slip_ros (see setup.cfg), which is what `ros2 run` / `ros2 pkg executables`
    # list; the offline tools stay reachable as `python -m slip_ros.cli <command>`.
    scripts = [
        f"{name} = slip_ros.{'cli' if name in OFFLINE else 'nodes'}.{name}:main" for name in NODES
    ]
else:
    # pip: one command on the user's PATH, the nodes as its subcommands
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
)
