"""Namespaces on the graph: a second publisher of a sim's own topics, and sim time in a
namespace.

Every node creates its topics and services with relative names (slip_ros.topics), so
``--ros-args -r __ns:=/robot1`` moves a whole robot: /robot1/slip/apex,
/robot1/planner/jump, /robot1/clock, /robot1/diagnostics.  Two sims in one namespace
(or in the root namespace twice) publish the same apex and clock topics and take each
other's commands: :class:`PublisherWatch` makes each of them say so.  rclpy's time
source subscribes the absolute ``/clock``: a node with ``use_sim_time`` in a namespace
follows its robot's clock only with ``-r /clock:=/robot1/clock`` (the launch file's
``namespace`` argument adds it); :func:`clock_remap_problem` tells when it is missing.
"""

from __future__ import annotations

from typing import Callable

from diagnostic_msgs.msg import DiagnosticStatus

__all__ = ["PublisherWatch", "clock_remap_problem", "WATCH_PERIOD"]

#: s of wall time between two looks at the graph
WATCH_PERIOD = 1.0


def _node_names(infos) -> list[str]:
    """Fully qualified names of the nodes of endpoint infos, sorted."""
    return sorted(f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos)


class PublisherWatch:
    """Look at the graph every ``period`` s (wall time, a timer of ``node``, from the
    start) for other publishers of ``publishers``' topics (the sim's clock and apex).
    Each time their number grows: a warning in the node's log and ``diagnose(WARN,
    message, values)``; once they are gone again: info and ``diagnose(OK, ...)``.
    ``others`` holds the count of other publishers per topic."""

    def __init__(
        self,
        node,
        publishers,
        diagnose: Callable[[bytes, str, dict], None],
        period: float = WATCH_PERIOD,
    ):
        from rclpy.clock import Clock, ClockType

        self.node, self.diagnose = node, diagnose
        self.topics = [p.topic_name for p in publishers]
        self.others = {t: 0 for t in self.topics}
        self.timer = node.create_timer(
            period, self.check, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )

    def check(self) -> None:
        """One look at the graph (the timer's callback)."""
        for topic in self.topics:
            infos = self.node.get_publishers_info_by_topic(topic)
            others = max(len(infos) - 1, 0)
            seen, self.others[topic] = self.others[topic], others
            if others > seen:
                names = ", ".join(_node_names(infos))
                message = (
                    f"{others + 1} publishers of {topic} ({names}): another sim (or "
                    f"node) publishes this robot's {topic.rsplit('/', 1)[-1]} topic in "
                    f"namespace {self.node.get_namespace()}; the sims take the same "
                    "commands and their streams mix.  Give each robot its own "
                    "namespace (--ros-args -r __ns:=/robotN, or the launch file's "
                    "namespace:=/robotN)"
                )
                self.node.get_logger().warning(message)
                self.diagnose(
                    DiagnosticStatus.WARN,
                    message,
                    {"topic": topic, "publishers": others + 1, "nodes": names},
                )
            elif seen and not others:
                message = f"{topic}: this sim is its only publisher again"
                self.node.get_logger().info(message)
                self.diagnose(
                    DiagnosticStatus.OK, message, {"topic": topic, "publishers": 1, "nodes": ""}
                )


def clock_remap_problem(node) -> str | None:
    """Why a node with use_sim_time in a namespace would not follow its robot's clock
    (its time source subscribes the absolute /clock, not remapped), or None."""
    namespace = node.get_namespace()
    if namespace == "/" or not node.get_parameter("use_sim_time").value:
        return None
    if node.resolve_topic_name("/clock") != "/clock":
        return None
    return (
        f"use_sim_time in namespace {namespace}: the time source follows /clock, not "
        f"this robot's {namespace}/clock; add -r /clock:={namespace}/clock (the launch "
        "file's namespace argument does)"
    )
