"""The recorder's parameters: their declarations, the checks of a value, the options
they give, and the command line that sets them (``-o``, ``--topics``, ...)."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from rcl_interfaces.msg import IntegerRange, ParameterDescriptor, ParameterType
from rclpy.parameter import Parameter

from slip_ros.bag.writer import DEFAULT_CHUNK_SIZE
from slip_ros.topics import DEFAULT_RECORD_TOPICS, relative

from ..common import accept_integer_literals

__all__ = [
    "TIMESTAMPS",
    "COMPRESSION",
    "CLOCKS",
    "RecorderOptions",
    "declare",
    "read",
    "problem",
    "parse_args",
]

TIMESTAMPS = ("header", "receive")
COMPRESSION = ("zstd", "none")
CLOCKS = ("sim", "wall")


@dataclass(frozen=True)
class RecorderOptions:
    """The recorder's parameters as read at start (read-only afterwards)."""

    output: str  # bag directory; "": the default name
    topics: tuple[str, ...]  # names as given (relative ones not resolved), or ("all",)
    compression: str  # zstd | none
    chunk_size: int  # bytes
    timestamp: str  # header | receive
    clock: str  # sim | wall
    discovery_period: float  # s of wall time


def declare(node) -> None:
    """Declare the recorder's parameters on ``node`` (read-only, with descriptors)."""
    accept_integer_literals(node, ("discovery_period",))
    ro = {"read_only": True}
    node.declare_parameter(
        "output",
        "",
        ParameterDescriptor(
            description="bag directory to create (never overwritten); empty: "
            "./slip_YYYY_MM_DD-HH_MM_SS",
            **ro,
        ),
    )
    node.declare_parameter(
        "topics",
        [relative(t) for t in DEFAULT_RECORD_TOPICS],
        ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING_ARRAY,
            description='topic names (relative: in the recorder\'s namespace), or ["all"]: '
            "every topic as it appears",
            **ro,
        ),
    )
    node.declare_parameter(
        "compression",
        "zstd",
        ParameterDescriptor(description="MCAP chunk compression: zstd | none", **ro),
    )
    node.declare_parameter(
        "chunk_size",
        DEFAULT_CHUNK_SIZE,
        ParameterDescriptor(
            description="MCAP chunk size before compression, bytes",
            **ro,
            integer_range=[IntegerRange(from_value=1024, to_value=1 << 30, step=1)],
        ),
    )
    node.declare_parameter(
        "timestamp",
        "header",
        ParameterDescriptor(
            description="log time: header (message stamp if it has one, else the recording "
            "clock) | receive (the recording clock)",
            **ro,
        ),
    )
    node.declare_parameter(
        "clock",
        "sim",
        ParameterDescriptor(
            description="recording clock: sim (/clock: the last one received before the "
            "message, published before it for latched topics) | wall (the "
            "middleware's reception time)",
            **ro,
        ),
    )
    node.declare_parameter(
        "discovery_period",
        0.5,
        ParameterDescriptor(
            type=ParameterType.PARAMETER_DOUBLE,
            description="graph polling period for topics not yet subscribed, s (wall time)",
            **ro,
        ),
    )


def read(node) -> RecorderOptions:
    """The declared parameters' values."""

    def value(name):
        return node.get_parameter(name).value

    return RecorderOptions(
        output=value("output"),
        topics=tuple(value("topics")),
        compression=value("compression"),
        chunk_size=value("chunk_size"),
        timestamp=value("timestamp"),
        clock=value("clock"),
        discovery_period=value("discovery_period"),
    )


def _topics_problem(names: list[str], resolve: Callable[[str], str]) -> str | None:
    if not names:
        return "topics: empty list"
    if "all" in names and names != ["all"]:
        return 'topics: "all" must be the only entry'
    for n in names:
        try:
            if n != "all":
                resolve(n)
        except Exception as exc:  # noqa: BLE001 - rclpy's invalid-name errors
            why = str(exc).splitlines()[0].split(", at ")[0]
            why = why.removeprefix("failed to resolve name: ")
            return f"topics: {n!r} is not a topic name ({why})"
    if len({n if n == "all" else resolve(n) for n in names}) != len(names):
        return "topics: duplicates"
    return None


def problem(name: str, value, resolve: Callable[[str], str]) -> str | None:
    """Why the recorder refuses ``value`` for parameter ``name``, or None.
    ``resolve(topic)``: the topic's full name in the recorder's namespace (raises for a
    name that is not a topic name)."""
    if name == "topics":
        return _topics_problem(list(value), resolve)
    if name == "compression" and value not in COMPRESSION:
        return f"compression {value!r} is not one of {COMPRESSION}"
    if name == "timestamp" and value not in TIMESTAMPS:
        return f"timestamp {value!r} is not one of {TIMESTAMPS}"
    if name == "clock" and value not in CLOCKS:
        return f"clock {value!r} is not one of {CLOCKS}"
    if name == "output" and value:
        path = Path(value).expanduser()
        if path.exists():
            return f"output {path} already exists; refusing to overwrite a bag"
    if name == "discovery_period" and not (0.01 <= float(value) <= 60.0):
        return f"discovery_period {value} s outside [0.01, 60]"
    return None


def parse_args(argv: list[str], prog: str | None) -> list[Parameter]:
    """The recorder's own command line -> parameter overrides (SystemExit: ``-h``, 0, or
    a bad argument, 2, after argparse printed why)."""
    parser = argparse.ArgumentParser(
        prog=prog,
        description="Record slip_ros topics to a rosbag2 MCAP bag (closes on "
        "Ctrl-C, SIGTERM or the /recorder/stop service). ROS parameters can also be given "
        "after --ros-args -p NAME:=VALUE.",
    )
    parser.add_argument(
        "-o", "--output", help="bag directory to create (default ./slip_YYYY_MM_DD-HH_MM_SS)"
    )
    parser.add_argument(
        "--topics",
        nargs="+",
        metavar="TOPIC",
        help='topics to record, or "all" (default: every slip_ros topic)',
    )
    parser.add_argument("--compression", choices=COMPRESSION)
    parser.add_argument("--chunk-size", type=int, metavar="BYTES")
    parser.add_argument("--timestamp", choices=TIMESTAMPS)
    parser.add_argument("--clock", choices=CLOCKS, help="recording clock (default sim)")
    ns = parser.parse_args(argv)
    overrides = []
    for name, value in (
        ("output", ns.output),
        ("topics", ns.topics),
        ("compression", ns.compression),
        ("chunk_size", ns.chunk_size),
        ("timestamp", ns.timestamp),
        ("clock", ns.clock),
    ):
        if value is not None:
            overrides.append(Parameter(name, value=value))
    return overrides
