"""The planner's process: ``python -m slip_ros.nodes.planner`` / ``ros2 run slip_ros
planner``: the arguments, the sim's Fast DDS profile, the spin loop and the exit status.

The stance kernel starts loading (or compiling) first thing, in a thread of its own
(:mod:`.kernel`), and rclpy and the node are imported and built beside it."""

from __future__ import annotations

import sys

from . import kernel

__all__ = ["main"]


def usage(prog: str) -> str:
    """What ``-h`` prints: the usage line and the node's description."""
    from . import node as _node

    return f"usage: {prog} [--ros-args -p table:=FILE -p behavior:=run ...]\n\n" + (
        _node.__doc__ or ""
    )


def main(args=None, prog=None) -> int:
    """Run the planner until SIGINT/SIGTERM (exit 0) or a bad start (2).

    The sim's Fast DDS profile: no shared memory, whose locks other processes could hold
    the command up with (:mod:`slip_ros.nodes.dds_profile`)."""
    prog = prog or "planner"
    argv = list(sys.argv[1:] if args is None else args)
    if not argv[: argv.index("--ros-args") if "--ros-args" in argv else len(argv)]:
        kernel.start()  # not for -h or an argument that is refused at once
    from rclpy.exceptions import ParameterException

    from ..run import NodeRun, no_arguments, run_node
    from .node import Planner

    return run_node(
        prog,
        args,
        lambda _options: NodeRun(Planner()),
        parse=no_arguments(usage(prog)),
        profile=True,
        refused=(ValueError, FileNotFoundError, ParameterException),
    )
