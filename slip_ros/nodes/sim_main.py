"""The sim node's process: ``python -m slip_ros.nodes.sim`` / ``ros2 run slip_ros sim``
(``slip_ros.nodes.sim.main`` calls :func:`main`): arguments, the Fast DDS profile of the
lock-step pacing, the spin loop, and the exit status."""
from __future__ import annotations

import os
import sys
import threading

import rclpy
import rclpy.exceptions
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from .common import ignore_interrupts, parameter_error_text, split_ros_args, stop_on_signals
from .sim import SlipSim
from .sim_pacing import use_sim_profile
from .sim_params import usage

__all__ = ["main"]


def main(args=None, prog=None) -> int:
    """Run the sim node until max_strides (exit 0), SIGINT/SIGTERM (0) or an error (1/2)."""
    argv = list(sys.argv) if args is None else [prog or "sim", *args]
    prog = prog or "sim"
    # Ctrl-C and SIGTERM only end the spin loop; the node then stops, lets its subscribers
    # acknowledge and is destroyed before rclpy shuts down (nothing logs to a dead context).
    stop = threading.Event()
    stop_on_signals(stop)
    rest, error = split_ros_args(argv, prog)
    if error:
        print(error, file=sys.stderr)
        return 2
    if rest:
        if rest[0] in ("-h", "--help"):
            print(usage(prog))
            return 0
        print(f"{prog}: error: unrecognized arguments {rest} (parameters go after --ros-args)",
              file=sys.stderr)
        return 2
    profile, warning = use_sim_profile(os.environ)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node, code = None, 0
    try:
        node = SlipSim()
        (node.get_logger().warning if warning else node.get_logger().info)(profile)
        node.start()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while rclpy.ok() and not node.done.is_set() and not stop.is_set():
            executor.spin_once(timeout_sec=0.1)
        code = 1 if node.error is not None else 0
    except ExternalShutdownException:
        pass
    except (ValueError, rclpy.exceptions.ParameterException) as exc:
        print(f"{prog}: error: {parameter_error_text(exc)}", file=sys.stderr)
        code = 2
    finally:
        ignore_interrupts()
        if node is not None:
            node.close()
        rclpy.try_shutdown()
    return code
