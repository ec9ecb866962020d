"""The planner's process: ``python -m slip_ros.nodes.planner`` / ``ros2 run slip_ros
planner``: the arguments, the sim's Fast DDS profile, the spin loop and the exit status."""

from __future__ import annotations

from rclpy.exceptions import ParameterException

from ..run import NodeRun, no_arguments, run_node
from . import node as _node
from .node import Planner

__all__ = ["main"]


def usage(prog: str) -> str:
    """What ``-h`` prints: the usage line and the node's description."""
    return f"usage: {prog} [--ros-args -p table:=FILE -p behavior:=run ...]\n\n" + (
        _node.__doc__ or ""
    )


def main(args=None, prog=None) -> int:
    """Run the planner until SIGINT/SIGTERM (exit 0) or a bad start (2).

    The sim's Fast DDS profile: no shared memory, whose locks other processes could hold
    the command up with (:mod:`slip_ros.nodes.dds_profile`)."""
    prog = prog or "planner"
    return run_node(
        prog,
        args,
        lambda _options: NodeRun(Planner()),
        parse=no_arguments(usage(prog)),
        profile=True,
        refused=(ValueError, FileNotFoundError, ParameterException),
    )
