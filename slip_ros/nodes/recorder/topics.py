"""Which topics the recorder records and what it keeps about each (no ROS here).

:class:`TopicSelection` is the choice made by the ``topics`` parameter: the named topics
(subscribed at once when ``slip_ros.topics`` knows their type, otherwise when they
appear in the graph) or ``["all"]``, every topic that appears, hidden ones left out as
``ros2 bag record`` does without ``--include-hidden-topics``.  :class:`RecordedTopic` is
the book-keeping of one subscribed topic (counts, sequence numbers, losses).
"""

from __future__ import annotations

import importlib
from typing import Container, Iterable

from slip_ros.bag.definitions import first_field_type
from slip_ros.topics import TOPICS, base_name

__all__ = [
    "RecordedTopic",
    "TopicSelection",
    "ZERO_STAMP_TOPICS",
    "ON_REQUEST_TOPICS",
    "COMMAND_TOPICS",
    "message_class",
    "has_stamp",
]

#: topics whose header stamp 0 is not a time: a /sim/push stamped 0 acts "at the next
#: flight" (the sim's world), so it is logged when it arrives (a namespaced robot's
#: /robot1/sim/push too), not at t = 0
ZERO_STAMP_TOPICS = ("/sim/push",)
#: topics of the package that carry something only when the configuration or a request
#: asks for it: the terrain (a terrain set), the true apex (apex noise set), a push (one
#: requested), the markers (marker_rate > 0).  Nothing on them is no fault (.report).
ON_REQUEST_TOPICS = ("/slip/terrain", "/slip/apex_true", "/sim/push", "/slip/markers")
#: the planner's command of a stride goes on one of these, as its behaviour has it (with a
#: thrust on /slip/leg_command, a schedule on /slip/leg_trajectory): one of them carries
#: the commands, the others may stay empty
COMMAND_TOPICS = ("/slip/touchdown_angle", "/slip/leg_command", "/slip/leg_trajectory")
#: first fields that make a message's stamp its log time (``timestamp:=header``)
_STAMPED_FIRST_FIELDS = ("std_msgs/msg/Header", "builtin_interfaces/msg/Time")


def message_class(type_name: str):
    """``"nav_msgs/msg/Odometry"`` -> the generated Python class (ImportError names the type)."""
    parts = type_name.split("/")
    if len(parts) != 3 or not all(parts):
        raise ValueError(f"message type {type_name!r} is not 'pkg/msg/Type'")
    package, namespace, name = parts
    try:
        return getattr(importlib.import_module(f"{package}.{namespace}"), name)
    except (ImportError, AttributeError) as exc:
        raise ImportError(f"message type {type_name} is not available in Python: {exc}") from exc


def has_stamp(type_name: str) -> bool:
    """Whether messages of ``type_name`` start with a ``std_msgs/Header`` or a
    ``builtin_interfaces/Time`` (DefinitionError: the definition cannot be found)."""
    return first_field_type(type_name) in _STAMPED_FIRST_FIELDS


class RecordedTopic:
    """Book-keeping of one recorded topic."""

    def __init__(self, name: str, type_name: str, stamped: bool, record: bool = True):
        self.name = name
        self.type = type_name
        self.stamped = stamped
        self.record = record
        self.latched = False  # subscribed transient-local
        self.subscription = None
        self.event_handlers = []  # its QoS event handlers, waited on by the intake
        self.announced = False  # channel queued for the writer
        self.received = 0
        self.last_seq: int | None = None
        self.seq_gaps = 0  # messages missing from publication sequence numbers
        self.missed_at_start = 0  # published before the recorder matched the publisher
        self.lost_events = 0  # middleware message-lost events
        self.unstamped = 0  # header mode: negative stamp, receive time used instead
        # header mode: a stamp of 0 is "no time" (ZERO_STAMP_TOPICS): logged at receipt
        self.zero_is_unset = any(name == t or name.endswith(t) for t in ZERO_STAMP_TOPICS)
        self.last_clock: int | None = None  # /clock: the last value this subscription gave
        self.publishers_seen = 0  # the most publishers of other nodes matched at once

    @property
    def lost(self) -> int:
        """Messages known lost in transport: sequence gaps + message-lost events."""
        return self.seq_gaps + self.lost_events


class TopicSelection:
    """The topics to record: ``names`` (resolved topic names) or None for every topic.

    ``pending`` holds the named topics not subscribed yet; a topic leaves it when it is
    subscribed or found impossible to record (:meth:`settled`).
    """

    def __init__(self, names: Iterable[str] | None):
        self.all = names is None
        self.names = () if names is None else tuple(names)
        self.pending: set[str] = set(self.names)

    def known(self) -> list[tuple[str, str]]:
        """(name, type) of the named topics whose type ``slip_ros.topics`` gives, in order:
        subscribed at the start, before any publisher appears."""
        return [(name, TOPICS[base_name(name)]) for name in self.names if base_name(name) in TOPICS]

    def settled(self, name: str) -> None:
        """``name`` is subscribed, or cannot be recorded: no longer looked for."""
        self.pending.discard(name)

    @property
    def looking(self) -> bool:
        """Whether the graph is still to be searched for topics."""
        return self.all or bool(self.pending)

    def choose(
        self, graph: Iterable[tuple[str, list[str]]], subscribed: Container[str]
    ) -> list[tuple[str, str | None, str | None]]:
        """Of the graph's (name, types), the topics to subscribe now, in the graph's order:
        (name, type, None), or (name, None, why it cannot be recorded) -- a topic
        published with several types, which is then no longer looked for."""
        chosen = []
        for name, types in graph:
            if name in subscribed or not (self.all or name in self.pending):
                continue
            if self.all and any(part.startswith("_") for part in name.split("/")):
                continue
            if len(types) != 1:
                chosen.append((name, None, f"published with several types {types}"))
                self.settled(name)
                continue
            chosen.append((name, types[0], None))
        return chosen
