"""One-process bringup ``bringup``: sim, planner and recorder in one process.

Multi-threaded, one single-threaded executor per node, each spinning in its own thread
(the sim steps in a thread of its own as well, the recorder takes messages in its
intake thread).  rclpy's MultiThreadedExecutor polls without blocking while a callback
of a mutually exclusive group runs (the planner's apex callback, the services); under
the GIL its spinning thread starves the stepping thread: one MultiThreadedExecutor for
the three nodes gave 4-7 strides/s with events only, against 67 here.

Parameters come from the shipped config/slip.yaml (sections sim, planner, recorder and
``/**`` for the robot, shared by sim and planner), then from any --ros-args the user
gives (``-p name:=value`` applies to every node that has the parameter; ``-p
sim:name:=value`` is not ROS syntax -- use --params-file for per-node values).  A value
of another type than the shipped file's (``-p speed:=abc``, ``-p max_strides:=1.5``) is
refused in one line, exit 2: rcl would otherwise keep the file's value without a word.

The run ends when the sim reaches max_strides, on Ctrl-C / SIGTERM, or when the
recorder's /recorder/stop service is called; the bag is then closed with its summary
and the executor stopped before rclpy shuts down.
"""

from __future__ import annotations

import sys
import threading
import time

from rclpy.executors import SingleThreadedExecutor

from ..resources import DEFAULT_PARAMS, config_file
from .common import SpinThread
from .run import run_node

__all__ = ["Bringup", "BringupRun", "ros_argv", "override_type_error", "main"]

#: the node names bringup runs, as a parameter file names them
_NODE_KEYS = ("/**", "**", "sim", "/sim", "planner", "/planner", "recorder", "/recorder")
_TRUE_FALSE = {"true", "false", "yes", "no", "on", "off", "y", "n"}
_KINDS = {bool: "a boolean (true or false)", int: "an integer", float: "a number", str: "a string"}


def ros_argv(prog: str, user_args: list[str]) -> list[str]:
    """argv for rclpy.init: the shipped parameter file first, lock-step as fast as possible
    (real_time_factor 0, unlike the sim node's real-time default), then the user's --ros-args."""
    return [
        prog,
        "--ros-args",
        "--params-file",
        str(config_file(DEFAULT_PARAMS)),
        "-p",
        "real_time_factor:=0.0",
    ] + list(user_args)


def _rule_value(text: str):
    """The value of a ``-p name:=VALUE`` rule typed as rcl types it (a YAML scalar):
    bool, int, float or str; None for a list (not checked here)."""
    text = text.strip()
    if text.startswith("["):
        return None
    if len(text) >= 2 and text[0] == text[-1] and text[0] in "'\"":
        return text[1:-1]
    if text.lower() in _TRUE_FALSE:
        return text.lower() in ("true", "yes", "on", "y")
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def _user_values(user_args: list[str]) -> list[tuple[str, object, str]]:
    """(name, value, what it is) of the user's ``-p`` rules and ``--params-file`` entries
    for the nodes bringup runs (ValueError: a file that cannot be read)."""
    import yaml

    out, ros = [], False
    args = iter(user_args)
    for arg in args:
        if arg == "--ros-args":
            ros = True
        elif arg == "--":
            ros = False
        elif ros and arg in ("-p", "--param"):
            rule = next(args, "")
            if ":=" in rule:
                key, text = rule.split(":=", 1)
                name, value = key.split(":")[-1], _rule_value(text)
                if value is not None:
                    out.append((name, value, f"parameter {name}:={text}"))
        elif ros and arg == "--params-file":
            path = next(args, "")
            try:
                with open(path) as f:
                    doc = yaml.safe_load(f) or {}
            except (OSError, yaml.YAMLError) as exc:
                raise ValueError(f"--params-file {path}: {' '.join(str(exc).split())}") from None
            for key, section in doc.items() if isinstance(doc, dict) else ():
                params = section.get("ros__parameters") if isinstance(section, dict) else None
                if key in _NODE_KEYS and isinstance(params, dict):
                    out += [
                        (name, value, f"parameter {name}: {value!r} of --params-file {path}")
                        for name, value in params.items()
                    ]
    return out


def override_type_error(user_args: list[str], shipped: dict) -> str | None:
    """Why one of the user's values does not have the type of the shipped file's value of
    that parameter (an integer for a number is fine: the nodes take it as that number),
    or None.  rcl merges a -p rule or a parameter file into the shipped file's values and,
    where the types differ, keeps the file's value without a word."""
    for name, value, where in _user_values(user_args):
        if name not in shipped or value is None or isinstance(value, (list, dict)):
            continue
        want, got = type(shipped[name]), type(value)
        if got is want or (want is float and got is int):
            continue
        return (
            f"{where} is {_KINDS.get(got, got.__name__)}; "
            f"{name} takes {_KINDS.get(want, want.__name__)}"
        )
    return None


def shipped_parameters() -> dict:
    """The ``/**`` parameters of the shipped config/slip.yaml: name -> value."""
    import yaml

    doc = yaml.safe_load(config_file(DEFAULT_PARAMS).read_text())
    return dict(doc["/**"]["ros__parameters"])


class Bringup:
    """The three nodes in one process.  start(), wait(), close(); close() is idempotent."""

    def __init__(self, context=None, record: bool = True):
        from .planner import Planner
        from .recorder import Recorder
        from .sim import SlipSim

        self.sim = SlipSim(context=context)
        try:
            self.planner = Planner(context=context)
            self.recorder = Recorder(context=context) if record else None
        except Exception:
            self.sim.destroy_node()
            raise
        self.context = context
        self.nodes = []
        self._spins = []
        self._started = False
        for node in (self.recorder, self.planner, self.sim):
            if node is not None:
                self.add_node(node)
        self._closed = False
        self.summary = None
        self.stop = threading.Event()

    def add_node(self, node) -> None:
        """Spin another node of the same context in its own executor thread."""
        executor = SingleThreadedExecutor(context=self.context)
        executor.add_node(node)
        spin = SpinThread(executor, name=f"executor-{node.get_name()}")
        self.nodes.append(node)
        self._spins.append(spin)
        if self._started:
            spin.start()

    def start(self) -> None:
        self._started = True
        for spin in self._spins:
            spin.start()
        self.sim.start()

    @property
    def ended(self) -> bool:
        """max_strides reached, a stop requested, or the recorder's stop service called."""
        return (
            self.sim.done.is_set()
            or self.stop.is_set()
            or (self.recorder is not None and self.recorder.stop_requested.is_set())
        )

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the run ends (True) or timeout seconds pass (False)."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while not self.ended:
            if deadline is not None and time.monotonic() > deadline:
                return False
            time.sleep(0.02)
        return True

    def close(self):
        """Stop the sim, close the bag, stop the executor, destroy the nodes."""
        if self._closed:
            return self.summary
        self._closed = True
        self.sim.stop()
        if self.recorder is not None:
            self.summary = self.recorder.close()
        for spin in self._spins:
            spin.stop(timeout=5.0)
        for node in self.nodes:
            node.destroy_node()
        return self.summary


class BringupRun:
    """A :class:`Bringup` as :func:`~slip_ros.nodes.run.run_node` drives it: its nodes spin
    in their own executor threads, the main thread only waits for the run's end."""

    def __init__(self, bringup: Bringup):
        self.bringup = bringup
        self.logger = bringup.sim.get_logger()

    def start(self) -> None:
        self.bringup.start()

    def spin_once(self, timeout: float) -> None:
        self.bringup.wait(timeout)

    def done(self) -> bool:
        return self.bringup.ended

    def close(self) -> int:
        """Close the bag and the nodes, say where the bag is; 1 if the sim failed."""
        summary = self.bringup.close()
        if summary is not None:
            print(f"bag: {summary.path} ({summary.message_count} messages)")
        return 0 if self.bringup.sim.error is None else 1


def main(args=None, prog=None) -> int:
    """Run sim, planner and recorder until max_strides, SIGINT/SIGTERM or the recorder's
    stop service (exit 0), a sim error (1) or a refused start (2)."""
    prog = prog or "bringup"
    user = list(sys.argv[1:] if args is None else args)

    def parse(plain: list[str], _prog: str) -> None:
        if any(a in ("-h", "--help") for a in plain):
            print(f"usage: {prog} [--ros-args -p max_strides:=200 -p output:=BAG ...]\n\n{__doc__}")
            raise SystemExit(0)
        if plain:
            print(f"{prog}: unexpected arguments {plain}", file=sys.stderr)
            raise SystemExit(2)
        try:
            error = override_type_error(user, shipped_parameters())
        except ValueError as exc:
            error = str(exc)
        if error:
            print(f"{prog}: error: {error}", file=sys.stderr)
            raise SystemExit(2)

    return run_node(
        prog,
        user,
        lambda _options: BringupRun(Bringup()),
        parse=parse,
        ros_args=lambda argv: ros_argv(prog, argv[1:]),
    )


if __name__ == "__main__":
    sys.exit(main())
