"""One main loop for every executable: arguments, rclpy start, spin, close, shut down."""

from __future__ import annotations

import os
import sys
import threading
from typing import Callable, Protocol, Sequence

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from .common import ignore_interrupts, parameter_error_text, split_ros_args, stop_on_signals
from .dds_profile import use_sim_profile

__all__ = ["Running", "NodeRun", "run_node", "no_arguments", "BAD_START"]

#: what a build refuses a start with: one line on stderr, exit status 2
BAD_START = (ValueError, FileNotFoundError, RuntimeError, ParameterException)
#: s of wall time one spin waits at most: the longest a signal waits for the loop to see it
PERIOD = 0.1


class Running(Protocol):
    """What :func:`run_node` drives: built once, spun until done, closed once."""

    logger: object  # where the start's notes go (rclpy's RcutilsLogger)

    def start(self) -> None:
        """Begin the work (after the start's notes are logged)."""

    def spin_once(self, timeout: float) -> None:
        """Do the work due, waiting at most ``timeout`` s of wall time."""

    def done(self) -> bool:
        """True when the work ended by itself (max_strides, a stop service, the bag's end)."""

    def close(self) -> int:
        """Close the work (a bag, the subscribers' acknowledgements), destroy the node(s);
        the exit status: 0 the work is done, 1 it failed."""


class NodeRun:
    """One node spun by its own single-threaded executor.

    ``start()`` begins the work; ``finished()`` says it ended by itself; ``finish()``
    closes the work, destroys the node and returns the exit status (default:
    ``node.destroy_node()``, 0).
    """

    def __init__(
        self,
        node,
        finished: Callable[[], bool] = lambda: False,
        finish: Callable[[], int] | None = None,
        start: Callable[[], None] | None = None,
    ):
        self.node = node
        self.logger = node.get_logger()
        self.executor = SingleThreadedExecutor(context=node.context)
        self.executor.add_node(node)
        self._finished = finished
        self._finish = finish
        self._start = start

    def start(self) -> None:
        if self._start is not None:
            self._start()

    def spin_once(self, timeout: float) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    def done(self) -> bool:
        return self._finished()

    def close(self) -> int:
        try:
            if self._finish is None:
                self.node.destroy_node()
                return 0
            return self._finish()
        finally:
            self.executor.shutdown(timeout_sec=0.0)


def no_arguments(usage: str) -> Callable[[list[str], str], None]:
    """An argument parser for a node that takes only ROS arguments: ``-h`` prints
    ``usage`` (exit 0), anything else is refused (exit 2)."""

    def parse(own: list[str], prog: str) -> None:
        if any(a in ("-h", "--help") for a in own):
            print(usage)
            raise SystemExit(0)
        if own:
            print(
                f"{prog}: error: unrecognized arguments {own} (parameters go after --ros-args)",
                file=sys.stderr,
            )
            raise SystemExit(2)

    return parse


def run_node(
    prog: str,
    args: Sequence[str] | None,
    build: Callable[[object], Running],
    *,
    parse: Callable[[list[str], str], object],
    profile: bool = False,
    ros_args: Callable[[list[str]], list[str]] | None = None,
    refused: tuple[type[BaseException], ...] = BAD_START,
) -> int:
    """Run one executable and return its exit status.

    ``args`` are the arguments after the program name (None: ``sys.argv[1:]``).  ``parse``
    turns the arguments that are not ROS arguments into what ``build`` takes (it may raise
    SystemExit with the status, having printed why).  ``profile``: point Fast DDS at the
    sim's profile before rclpy starts (:func:`~slip_ros.nodes.dds_profile.use_sim_profile`)
    and log what was done.  ``ros_args`` rewrites the arguments rclpy is started with.
    An exception of ``refused`` from ``build`` is a bad start: one line, exit status 2.

    SIGINT and SIGTERM only end the spin loop; from then on SIGINT is ignored, so the
    second one ``ros2 launch`` sends cannot interrupt the close.
    """
    argv = [prog, *(sys.argv[1:] if args is None else args)]
    stop = threading.Event()
    stop_on_signals(stop)  # before the node exists: a signal while it starts is no traceback
    own, error = split_ros_args(argv, prog)
    if error is not None:
        print(error, file=sys.stderr)
        return 2
    try:
        options = parse(own, prog)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    note = None
    if profile:
        note = use_sim_profile(os.environ)
    rclpy.init(
        args=ros_args(argv) if ros_args else argv, signal_handler_options=SignalHandlerOptions.NO
    )
    running = None
    code = 0
    try:
        try:
            running = build(options)
        except refused as exc:
            print(f"{prog}: error: {parameter_error_text(exc)}", file=sys.stderr)
            return 2
        if note is not None:
            text, warning = note
            (running.logger.warning if warning else running.logger.info)(text)
        running.start()
        try:
            while rclpy.ok() and not stop.is_set() and not running.done():
                running.spin_once(PERIOD)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
    finally:
        ignore_interrupts()
        if running is not None:
            code = running.close()
        rclpy.try_shutdown()
    return code
