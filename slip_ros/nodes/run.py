"""One main loop for every executable: arguments, rclpy start, spin, close, end.

How an executable stops (SIGINT once or twice, SIGTERM, the work's own end):

- SIGINT and SIGTERM only end the spin loop (rclpy's own handlers are not installed).
  From then on both are ignored, to the end of the process: the second SIGINT that
  ``ros2 launch`` sends, its SIGTERM, a user's second Ctrl-C cannot interrupt the close
  of the work (a bag's summary) nor kill the process on its way out.
- The work is closed and the executable's nodes are destroyed (their endpoints and
  graph entries go away at once, so that a lock-stepped sim stops waiting for them).
- The process then ends with :func:`os._exit` with the work's exit status: no Python
  finalization (whose garbage collection of a large heap took 0.5-1 s) and no C++ static
  destructors, both of which ran Fast DDS teardown.
- With the package's Fast DDS profile in force (every executable sets it unless the user
  has a profile of their own: :mod:`.dds_profile`), the process leaves its DDS participant
  to the operating system.  Deleting a Fast DDS 2.14 participant while one of its
  discovery callbacks runs -- another process's endpoints going away, as all of them do
  at once under ``ros2 launch`` and Ctrl-C -- deadlocks: the deleting thread takes the
  participant's listener mutex and spins waiting for the callback to end, while the
  callback waits for that mutex (``DomainParticipant::set_listener(nullptr)`` from
  ``rmw_fastrtps_shared_cpp::destroy_participant``; seen with gdb in recorders that
  never exited, stopped together).  A hidden node (:func:`keep_participant`) holds the
  participant from rclpy's start, so destroying the executable's nodes never deletes it
  and nothing else does.  Other participants drop it at its lease's end (Fast DDS: 20 s);
  it has no endpoint anyone waits for.  The profile's transport is UDP only: a process
  that ends with its DDS threads running must not hold a shared-memory port's
  interprocess lock, which its peers would then wait on for ever.  Under another
  profile or RMW the participant is deleted with the last node, as rclpy does.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import traceback
from typing import Callable, Protocol, Sequence

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from .common import parameter_error_text, split_ros_args
from .dds_profile import PROFILE_ENV, use_sim_profile

__all__ = [
    "Running",
    "NodeRun",
    "run_node",
    "no_arguments",
    "BAD_START",
    "STOP_SIGNALS",
    "stop_on_signals",
    "ignore_stop_signals",
    "keep_participant",
    "end_process",
]

#: what a build refuses a start with: one line on stderr, exit status 2
BAD_START = (ValueError, FileNotFoundError, RuntimeError, ParameterException)
#: s of wall time one spin waits at most: the longest a signal waits for the loop to see it
PERIOD = 0.1
#: the signals that stop an executable (Ctrl-C, ``kill``, ``ros2 launch``'s escalation)
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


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


def stop_on_signals() -> list[int]:
    """SIGINT and SIGTERM end the spin loop: returns the list they append their number
    to (rclpy's own handlers are left out, so the main loop closes its work before rclpy
    shuts down).  The handler is an append and nothing else: a burst of signals cannot
    pile handlers up inside each other."""
    requested: list[int] = []

    def on_signal(signum, frame) -> None:
        requested.append(signum)

    for sig in STOP_SIGNALS:
        signal.signal(sig, on_signal)
    return requested


def ignore_stop_signals() -> None:
    """SIGINT and SIGTERM ignored from here to the end of the process: call it where the
    work starts closing.  Ignored, not handled: the kernel drops them, in every thread,
    whatever runs (a handler Python put in would be set back to the default action, death
    by the signal, when the interpreter finalizes)."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)


def keep_participant(prog: str):
    """A hidden node of the default context that is never destroyed: it holds the
    process's DDS participant (rmw_fastrtps deletes a participant with the last node of
    its context), so that destroying the executable's nodes removes their endpoints and
    graph entries but never deletes the participant (module docstring).  Hidden (its
    name starts with "_"), without global arguments (a launch's ``__node:=`` remapping
    would give it the executable's name), rosout, parameter or type description
    services: a /parameter_events publisher is all it has."""
    from rclpy.node import Node

    name = "_" + "".join(c if c.isalnum() else "_" for c in os.path.basename(prog))
    return Node(
        f"{name}_{os.getpid()}_participant",
        use_global_arguments=False,
        enable_rosout=False,
        start_parameter_services=False,
        parameter_overrides=[Parameter("start_type_description_service", value=False)],
    )


def end_process(code: int, keeper=None) -> None:
    """Shut rclpy down (its log files flushed), flush Python's and C's output streams and
    end the process with ``code``, without deleting the DDS participant (module
    docstring).  ``keeper``: the node of :func:`keep_participant`, alive until here."""
    rclpy.try_shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # closed or gone (a pipe whose reader left)
            pass
    try:
        ctypes.CDLL(None).fflush(None)  # rcutils writes the log lines with C's stdio
    except (OSError, AttributeError):
        pass
    os._exit(code)  # keeper and its participant go with the process


def run_node(
    prog: str,
    args: Sequence[str] | None,
    build: Callable[[object], Running],
    *,
    parse: Callable[[list[str], str], object],
    profile: bool = True,
    ros_args: Callable[[list[str]], list[str]] | None = None,
    refused: tuple[type[BaseException], ...] = BAD_START,
) -> int:
    """Run one executable; returns its exit status before rclpy starts (a bad argument,
    ``--help``), else ends the process with it (:func:`end_process`).

    ``args`` are the arguments after the program name (None: ``sys.argv[1:]``).  ``parse``
    turns the arguments that are not ROS arguments into what ``build`` takes (it may raise
    SystemExit with the status, having printed why).  ``profile`` (every executable): point
    Fast DDS at the package's profile before rclpy starts
    (:func:`~slip_ros.nodes.dds_profile.use_sim_profile`: UDP only, the writers' fast
    heartbeat) and log what was done; with it in force the process ends without deleting
    its participant (module docstring).  ``ros_args`` rewrites the arguments rclpy is
    started with.
    An exception of ``refused`` from ``build`` is a bad start: one line, exit status 2;
    any other exception a traceback, exit status 1.

    SIGINT and SIGTERM only end the spin loop; from then on both are ignored, so that
    neither the second one ``ros2 launch`` sends nor its SIGTERM interrupts the close
    (module docstring).
    """
    argv = [prog, *(sys.argv[1:] if args is None else args)]
    stop = stop_on_signals()  # before the node exists: a signal while it starts is no traceback
    own, error = split_ros_args(argv, prog)
    if error is not None:
        print(error, file=sys.stderr)
        return 2
    try:
        options = parse(own, prog)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    note, ours = None, False
    if profile:
        before = os.environ.get(PROFILE_ENV[0])
        note = use_sim_profile(os.environ)
        ours = os.environ.get(PROFILE_ENV[0]) != before  # the package's profile in force
    rclpy.init(
        args=ros_args(argv) if ros_args else argv, signal_handler_options=SignalHandlerOptions.NO
    )
    code, keeper = 1, None
    try:
        if ours:  # referenced to the end: its node is never destroyed
            keeper = keep_participant(prog)
        code = _run(prog, build, options, note, refused, stop)
    except SystemExit as exc:  # the status a part asked for
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except BaseException:  # noqa: BLE001 - reported, and the process still ends here
        traceback.print_exc()
        code = 1
    finally:
        end_process(code, keeper)
    return code  # not reached: end_process ends the process


def _run(prog, build, options, note, refused, stop: list[int]) -> int:
    """Build, start, spin until a stop or the work's end, close; the exit status."""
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
            while rclpy.ok() and not stop and not running.done():
                running.spin_once(PERIOD)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
    finally:
        ignore_stop_signals()
        if running is not None:
            code = running.close()
    return code
