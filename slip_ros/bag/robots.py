"""One robot of a bag: the topics of a namespaced robot under the names of the root.

A recorder in namespace /robot1 writes /robot1/slip/apex, /robot1/clock, ... (see
slip_ros.topics).  :func:`robot_reader` finds the robots of a bag (the namespaces of
its /slip/ topics) and gives the one asked for, or the only one, as a reader whose
topics are named as in the root namespace (/slip/apex, ...), so that the analysis reads
it as it reads a bag of a robot without a namespace.
"""

from __future__ import annotations

import dataclasses

from ..topics import ROOT, in_namespace, robot_namespaces, split_namespace
from .messages import BagError
from .reader import BagReader

__all__ = ["RobotView", "robot_reader"]


class RobotView:
    """A :class:`BagReader` seen from one robot: ``topics``, ``message_counts``,
    ``batches`` and ``messages`` hold the topics of ``namespace`` (those of
    slip_ros.topics only), under their root names; everything else is the reader's."""

    def __init__(self, reader: BagReader, namespace: str):
        self.reader, self.namespace = reader, namespace
        self._span_ns: tuple[int, int] | None = None
        self._full = {}  # root name -> recorded name
        for name in reader.topics:
            split = split_namespace(name)
            if split is not None and split[0] == namespace:
                self._full[split[1]] = name
        self._root = {full: root for root, full in self._full.items()}
        self.topics = {
            root: dataclasses.replace(reader.topics[full], name=root)
            for root, full in self._full.items()
        }
        self.message_counts = {
            root: reader.message_counts.get(full, 0) for root, full in self._full.items()
        }

    def __getattr__(self, name):
        return getattr(self.reader, name)

    @property
    def message_count(self) -> int:
        return sum(self.message_counts.values())

    @property
    def start_ns(self) -> int:
        """First log time of the robot's messages (ns)."""
        return self._span()[0]

    @property
    def end_ns(self) -> int:
        """Last log time of the robot's messages (ns)."""
        return self._span()[1]

    @property
    def duration_ns(self) -> int:
        return self.end_ns - self.start_ns if self.message_count else 0

    def _span(self) -> tuple[int, int]:
        """The bag's span when every topic is the robot's; else read from its messages'
        log times (once)."""
        if len(self._full) == len(self.reader.topics):
            return self.reader.start_ns, self.reader.end_ns
        if self._span_ns is None:
            lo, hi = None, None
            for batch in self.reader.batches(list(self._full.values())):
                if len(batch):
                    t = batch.log_time_ns
                    lo = int(t.min()) if lo is None else min(lo, int(t.min()))
                    hi = int(t.max()) if hi is None else max(hi, int(t.max()))
            self._span_ns = (lo or 0, hi or 0)
        return self._span_ns

    def _recorded(self, topics) -> list[str]:
        unknown = sorted(set(topics) - set(self._full))
        if unknown:
            raise BagError(
                f"{self.reader.path}: no topic(s) {', '.join(unknown)} of robot "
                f"{self.namespace} in bag (it has "
                f"{', '.join(sorted(self.topics)) or 'none'})"
            )
        return [self._full[t] for t in topics]

    def batches(self, topics, **kwargs):
        """BagReader.batches of the robot's topics, named as in the root."""
        for batch in self.reader.batches(self._recorded(topics), **kwargs):
            yield dataclasses.replace(batch, topic=self._root[batch.topic])

    def messages(self, topics=None, start_ns=None, end_ns=None):
        """BagReader.messages of the robot's topics (all of them by default)."""
        wanted = self._recorded(self._full if topics is None else topics)
        for m in self.reader.messages(wanted, start_ns, end_ns):
            yield dataclasses.replace(m, topic=self._root[m.topic])


def robot_reader(reader: BagReader, namespace: str | None = None):
    """(reader, namespace) of the bag's robot ``namespace`` ("/robot1"; "/": the root),
    or of its only robot when None.  The reader itself for a robot of the root
    namespace, a :class:`RobotView` for another.  BagError (one line) when the bag holds
    several robots and none is asked for, or not the one asked for."""
    robots = robot_namespaces(reader.topics)
    if namespace is not None:
        namespace = namespace if namespace == ROOT else "/" + namespace.strip("/")
        if namespace not in robots:
            raise BagError(
                f"{reader.path}: no robot in namespace {namespace} (the bag holds "
                f"{_listed(robots)})"
            )
    elif len(robots) > 1:
        raise BagError(
            f"{reader.path}: the bag holds {len(robots)} robots "
            f"({_listed(robots)}): choose one with --namespace"
        )
    else:
        namespace = robots[0] if robots else ROOT
    return (reader if namespace == ROOT else RobotView(reader, namespace)), namespace


def _listed(robots: list[str]) -> str:
    if not robots:
        return "no slip_ros robot"
    return ", ".join(f"{ns} ({in_namespace('/slip/apex', ns)} ...)" for ns in robots)
