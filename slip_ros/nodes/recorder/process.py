"""The recorder's process: ``python -m slip_ros.nodes.recorder`` / ``ros2 run slip_ros
recorder``: the command line, the spin loop until a stop, and the exit status."""

from __future__ import annotations

from ..run import NodeRun, run_node
from .node import Recorder
from .params import parse_args

__all__ = ["main"]


def main(args=None, prog=None) -> int:
    """Record until SIGINT/SIGTERM or the stop service (exit 0), a write error (1) or a
    refused start (2: a bad parameter, an existing output, ...)."""
    name = prog or "recorder"

    def build(overrides) -> NodeRun:
        node = Recorder(parameter_overrides=overrides)

        def finish() -> int:
            try:
                node.close()
                return 0 if node.writer_error is None else 1
            finally:
                node.destroy_node()

        return NodeRun(node, finished=node.stop_requested.is_set, finish=finish)

    return run_node(name, args, build, parse=parse_args, refused=(Exception,))
