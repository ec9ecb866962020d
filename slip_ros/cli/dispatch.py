"""The `slip-ros` dispatcher: every tool and node of the package as a subcommand.

Each subcommand lives in its own module with a ``main(argv, prog)``; it is imported only
when called, so the offline tools work without ROS 2 installed.
"""

from __future__ import annotations

import importlib
import os
import sys
from pathlib import Path

from ..nodes.entry import quiet_import

__all__ = ["main", "SUBCOMMANDS"]

#: name -> (module, one-line help)
SUBCOMMANDS = {
    "simulate": (
        "slip_ros.cli.simulate",
        "simulate strides from an apex and print the per-stride table",
    ),
    "table2": (
        "slip_ros.cli.table2",
        "the paper's Table II: analytic approximation beside the numerical stride map",
    ),
    "fixed-point": (
        "slip_ros.cli.fixed_point",
        "1st-order fixed-point touchdown angle(s) for an apex",
    ),
    "table": ("slip_ros.cli.table", "build or show the planner's fixed-point lookup table"),
    "figures": ("slip_ros.cli.figures", "reproduce the paper's figures and Table II"),
    "robustness": (
        "slip_ros.cli.robustness",
        "Monte Carlo robustness study: policies on random terrain, pushes, noise",
    ),
    "sim": ("slip_ros.nodes.sim", "ROS 2 simulator node"),
    "planner": ("slip_ros.nodes.planner", "ROS 2 planner node with behaviour services"),
    "recorder": ("slip_ros.nodes.recorder", "ROS 2 recorder node writing rosbag2 MCAP bags"),
    "replay": ("slip_ros.nodes.replay", "republish a recorded bag with its original timing"),
    "analyze": (
        "slip_ros.cli.analyze",
        "analyse a recorded bag: per-stride table, behaviours, plots",
    ),
    "bringup": ("slip_ros.nodes.bringup", "sim, planner and recorder in one process"),
    "demo": (
        "slip_ros.cli.demo",
        "scripted behaviour demo over real ROS 2 services, recorded to MCAP",
    ),
}


#: the commands whose process, when it is the command itself, ends without the
#: interpreter's teardown once their main has returned (analyze: about 0.1 s, the final
#: collection over numba's objects)
NO_TEARDOWN = {"analyze"}
_MAIN = (Path(__file__).parent / "__main__.py").resolve()


def _usage() -> str:
    width = max(map(len, SUBCOMMANDS))
    lines = [
        "usage: slip-ros <command> [options]   (slip-ros <command> --help for its options)",
        "",
        "commands:",
    ]
    lines += [f"  {name:<{width}}  {text}" for name, (_, text) in SUBCOMMANDS.items()]
    return "\n".join(lines)


def _default_ament_prefix() -> None:
    """A pip install of the ROS wheels puts the ament index in the venv's share/: point
    AMENT_PREFIX_PATH there when nothing else set it (a sourced ROS install sets it)."""
    if not os.environ.get("AMENT_PREFIX_PATH") and os.path.isdir(
        os.path.join(sys.prefix, "share", "ament_index")
    ):
        os.environ["AMENT_PREFIX_PATH"] = sys.prefix


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    _default_ament_prefix()
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage())
        return 0
    name, rest = argv[0], argv[1:]
    if name not in SUBCOMMANDS:
        print(f"slip-ros: unknown command {name!r}\n\n{_usage()}", file=sys.stderr)
        return 2
    home = SUBCOMMANDS[name][0]
    # a node's modules: a Ctrl-C while they import ends the process quietly
    load = quiet_import if home.startswith("slip_ros.nodes.") else importlib.import_module
    module = load(home)
    try:
        result = int(module.main(rest, prog=f"slip-ros {name}") or 0)
        if name in NO_TEARDOWN and _is_the_command():
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(result)  # its files are closed: the interpreter's teardown skipped
    except BrokenPipeError:  # output piped into e.g. `head`: stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    return result


def _is_the_command() -> bool:
    """Whether this process is the command itself (the slip-ros script, or python -m
    slip_ros.cli), not a program calling main()."""
    argv0 = Path(sys.argv[0])
    if argv0.name == "slip-ros":
        return True
    return argv0.name == "__main__.py" and argv0.resolve() == _MAIN
