"""The sim node's process: ``python -m slip_ros.nodes.sim`` / ``ros2 run slip_ros sim``:
arguments, the Fast DDS profile of the lock-step pacing, the spin loop, the exit status."""

from __future__ import annotations

import rclpy.exceptions

from ..run import NodeRun, no_arguments, run_node
from .node import SlipSim
from .params import usage

__all__ = ["main"]


def main(args=None, prog=None) -> int:
    """Run the sim node until max_strides (exit 0), SIGINT/SIGTERM (0) or an error (1/2)."""
    prog = prog or "sim"

    def build(_options) -> NodeRun:
        node = SlipSim()

        def finish() -> int:
            node.close()
            return 1 if node.error is not None else 0

        return NodeRun(node, start=node.start, finished=node.done.is_set, finish=finish)

    return run_node(
        prog,
        args,
        build,
        parse=no_arguments(usage(prog)),
        profile=True,
        refused=(ValueError, rclpy.exceptions.ParameterException),
    )
