"""What the nodes share: robot parameters, QoS, the leg-angle quaternion convention, the
start gate (hold a node's start until its subscribers matched) and the one-line errors of
a bad parameter at start (the executables' main loop and its signals: :mod:`.run`)."""

from __future__ import annotations

import contextlib
import math
import re
import threading
import time
from typing import Callable, Mapping

import rclpy
from geometry_msgs.msg import Quaternion
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, ParameterType
from rclpy.executors import ExternalShutdownException
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..model.robot import PAPER_ROBOT, ROBOT_PARAMETERS, ROBOT_UNITS

__all__ = [
    "declare_robot_parameters",
    "robot_parameter_error",
    "event_qos",
    "leg_quaternion",
    "leg_angle_from_quaternion",
    "spin_until",
    "accept_integer_literals",
    "split_ros_args",
    "StartGate",
    "START_TIMEOUT",
    "START_SETTLE",
    "parameter_error_text",
    "declaration_errors",
]

START_TIMEOUT = 30.0  # s of wall time a start waits at most for its subscribers
START_SETTLE = 0.2  # s of wall time the subscribers stay matched before the start
_UPPER = {"mass": 1e4, "stiffness": 1e9, "leg_length": 100.0, "gravity": 1000.0, "cof": 1e6}


def accept_integer_literals(node, names) -> None:
    """Let the double parameters ``names`` take an integer literal as a double.

    ``-p mass:=5`` and ``ros2 param set /sim mass 8`` give an INTEGER parameter, which
    rclpy refuses for a parameter declared DOUBLE.  Call this before declaring ``names``:
    it turns integer overrides from the command line and parameter files into doubles,
    and registers a pre-set callback that does the same for every later set request.
    """
    names = frozenset(names)
    overrides = node._parameter_overrides  # rclpy keeps them here until declared
    for name in names & overrides.keys():
        if overrides[name].type_ == Parameter.Type.INTEGER:
            overrides[name] = Parameter(name, Parameter.Type.DOUBLE, float(overrides[name].value))
    # One callback per node for every call: rclpy hands each pre-set callback the original
    # list and concatenates what they return, so a second callback would put the integer
    # back beside its double.
    registered = getattr(node, "_integer_literal_names", None)
    if registered is not None:
        registered.update(names)
        return
    registered = node._integer_literal_names = set(names)

    def as_doubles(params: list[Parameter]) -> list[Parameter]:
        return [
            Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
            if p.name in registered and p.type_ == Parameter.Type.INTEGER
            else p
            for p in params
        ]

    node.add_pre_set_parameters_callback(as_doubles)


def split_ros_args(argv: list[str], prog: str) -> tuple[list[str] | None, str | None]:
    """(the node's own arguments after argv[0], None), or (None, a one-line error) for
    ROS arguments rcl does not know (``--ros-args --bogus``) or cannot parse (a
    ``--params-file`` that does not exist or is not YAML)."""
    import rclpy.utilities
    from rclpy.impl.implementation_singleton import rclpy_implementation

    try:
        return rclpy.utilities.remove_ros_args(argv)[1:], None
    except rclpy_implementation.UnknownROSArgsError as exc:
        return None, (
            f"{prog}: error: unknown ROS arguments {exc} (see `ros2 run --help` and "
            f"'--ros-args --help'; node parameters are given as -p NAME:=VALUE)"
        )
    except rclpy_implementation.RCLInvalidROSArgsError as exc:
        # e.g. a --params-file that does not exist or is not YAML; rcl's source locations dropped
        text = re.sub(r",? at /\S+:\d+", "", _one_line(exc))
        text = text.removeprefix("Failed to parse ROS arguments: ")
        return None, f"{prog}: error: bad ROS arguments: {text}"


#: rclpy's parameter types in words
_TYPE_WORDS = {
    "BOOL": "a boolean (true or false)",
    "INTEGER": "an integer",
    "DOUBLE": "a number",
    "STRING": "a string",
    "BYTE_ARRAY": "a list of bytes",
    "BOOL_ARRAY": "a list of booleans",
    "INTEGER_ARRAY": "a list of integers",
    "DOUBLE_ARRAY": "a list of numbers",
    "STRING_ARRAY": "a list of strings",
    "NOT_SET": "no value",
}
# the texts of rclpy's InvalidParameterTypeException and InvalidParameterValueException
_WRONG_TYPE = re.compile(
    r"Trying to set parameter '(?P<name>[^']*)' to '(?P<value>.*)' of type "
    r"'(?:Type\.)?(?P<given>\w+)', "
    r"expecting type '(?:Type\.)?(?P<expected>\w+)'",
    re.S,
)
_BAD_VALUE = re.compile(
    r"Invalid parameter value \((?P<value>.*)\) for parameter\. "
    r"Reason: (?P<reason>.*): (?P<name>[^:]*)$",
    re.S,
)


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def parameter_error_text(exc: BaseException) -> str:
    """One line for a parameter refused at start (rclpy's ParameterException): its name,
    the value given and the type it takes (``-p speed:=abc``), or the value and why it was
    refused; other exceptions as their text on one line."""
    text = str(exc)
    match = _WRONG_TYPE.search(text)
    if match:
        name, value = match["name"], _one_line(match["value"])
        given = _TYPE_WORDS.get(match["given"], match["given"].lower())
        expected = _TYPE_WORDS.get(match["expected"], match["expected"].lower())
        return f"parameter {name}:={value} is {given}; {name} takes {expected}"
    match = _BAD_VALUE.search(text)
    if match:
        name, value, reason = match["name"], match["value"], _one_line(match["reason"])
        reason = reason.removeprefix(f"{name} {value!r}: ")  # said already
        return f"parameter {name}:={_one_line(value)} refused: {reason}"
    return _one_line(text)


@contextlib.contextmanager
def declaration_errors():
    """Around a node's parameter declarations: rclpy's ParameterException (a wrong type
    or a refused value from the command line or a parameter file) becomes a ValueError
    with :func:`parameter_error_text`, which every node's main prints as one line, exit 2."""
    from rclpy.exceptions import ParameterException

    try:
        yield
    except ParameterException as exc:
        raise ValueError(parameter_error_text(exc)) from None


def declare_robot_parameters(node, note: str = "") -> None:
    """Declare mass, stiffness, leg_length, gravity, cof with descriptors and ranges
    (integer literals accepted as doubles)."""
    accept_integer_literals(node, ROBOT_PARAMETERS)
    for name in ROBOT_PARAMETERS:
        unit = ROBOT_UNITS[name]
        node.declare_parameter(
            name,
            float(getattr(PAPER_ROBOT, name)),  # the paper's robot
            ParameterDescriptor(
                type=ParameterType.PARAMETER_DOUBLE,
                description=f"robot {name.replace('_', ' ')}{', ' + unit if unit else ''}{note}",
                additional_constraints=">= 0" if name == "cof" else "> 0",
                floating_point_range=[FloatingPointRange(from_value=0.0, to_value=_UPPER[name])],
            ),
        )


def robot_parameter_error(name: str, value) -> str | None:
    """Why a robot parameter value is refused, or None."""
    if name == "cof":
        return (
            None
            if (math.isfinite(value) and value >= 0)
            else f"cof must be >= 0 and finite, got {value!r}"
        )
    return (
        None
        if (math.isfinite(value) and value > 0)
        else f"{name} must be positive and finite, got {value!r}"
    )


def event_qos(depth: int = 1000) -> QoSProfile:
    """Reliable keep-last QoS for events and commands (one message per stride)."""
    return QoSProfile(
        depth=depth, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE
    )


def leg_quaternion(angle: float) -> Quaternion:
    """The leg frame as on /slip/touchdown: rotation by the leg angle about -y."""
    return Quaternion(x=0.0, y=-math.sin(0.5 * angle), z=0.0, w=math.cos(0.5 * angle))


def leg_angle_from_quaternion(q) -> float:
    """Inverse of leg_quaternion: the leg angle (rad from the vertical, + = foot ahead)."""
    return -2.0 * math.atan2(q.y, q.w)


def spin_until(node, done: Callable[[], bool], period: float = 0.1) -> None:
    """Spin ``node`` until ``done()`` or rclpy shuts down (period: s of wall time)."""
    try:
        while rclpy.ok(context=node.context) and not done():
            rclpy.spin_once(node, timeout_sec=period)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass


class SpinThread:
    """Spin an executor in a daemon thread that can be stopped safely.

    ``Executor.shutdown()`` destroys the executor's guard condition without waiting for a
    ``spin()`` in another thread to leave its wait set (ros2/rclpy#968), which can crash
    the process.  This thread spins with ``spin_once(timeout_sec=period)`` until
    :meth:`stop`, which ends the loop, joins the thread and only then shuts the executor
    down (period: s of wall time, the longest a stop waits for the loop)."""

    def __init__(self, executor, name: str = "executor", period: float = 0.05):
        self.executor = executor
        self.period = period
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True, name=name)

    def _run(self) -> None:
        context = self.executor.context
        try:
            while not self._stop.is_set() and rclpy.ok(context=context):
                self.executor.spin_once(timeout_sec=self.period)
        except ExternalShutdownException:
            pass
        except Exception:  # noqa: BLE001 - a context shut down under the loop ends it
            if rclpy.ok(context=context) and not self._stop.is_set():
                raise

    def start(self) -> "SpinThread":
        self.thread.start()
        return self

    def stop(self, timeout: float = 5.0) -> bool:
        """End the loop, join the thread (at most ``timeout`` s), shut the executor down.
        False if the thread did not end in time (the executor is then left as it is)."""
        self._stop.set()
        if self.thread.is_alive():
            self.thread.join(timeout)
        if self.thread.is_alive():
            return False
        self.executor.shutdown(timeout_sec=timeout)
        return True


class StartGate:
    """Open once every publisher in ``wanted`` (publisher -> count) of ``node`` has that
    many matched subscribers, and kept them for ``settle`` s (the subscribers' other
    endpoints match meanwhile), or once ``timeout`` s have passed since the first poll
    (wall time).  Subscribers of hidden nodes (name starting with "_": ``ros2 topic
    echo``, ``ros2 topic hz``) do not count.

    What a publisher sends before a subscriber matched never reaches it, reliable or
    not: the sim holds its first /clock and apex back with one, the planner its
    subscription to /slip/apex."""

    def __init__(
        self,
        node,
        wanted: Mapping,
        timeout: float = START_TIMEOUT,
        settle: float = START_SETTLE,
        clock: Callable[[], float] = time.monotonic,
    ):
        self.node, self.wanted = node, dict(wanted)
        self.timeout, self.settle, self.clock = timeout, settle, clock
        self.started: float | None = None
        self._matched_at: float | None = None
        self.waited = 0.0

    def matched(self, publisher) -> int:
        """Matched subscribers of ``publisher``, those of hidden nodes left out."""
        hidden = sum(
            info.node_name.startswith("_")
            for info in self.node.get_subscriptions_info_by_topic(publisher.topic_name)
        )
        return max(publisher.get_subscription_count() - hidden, 0)

    def describe(self) -> str:
        """Matched of wanted, topic by topic: '/slip/apex 1 of 2, ...'."""
        return ", ".join(
            f"{pub.topic_name} {self.matched(pub)} of {n}" for pub, n in self.wanted.items()
        )

    def poll(self) -> str | None:
        """None while closed; "matched" or "timeout" when it opens."""
        now = self.clock()
        if self.started is None:
            self.started = now
        self.waited = now - self.started
        if all(self.matched(pub) >= n for pub, n in self.wanted.items()):
            if self._matched_at is None:
                self._matched_at = now
            if now - self._matched_at >= self.settle:
                return "matched"
        else:
            self._matched_at = None
        if self.waited >= self.timeout:
            return "timeout"
        return None
