"""What the recorder reports: losses and ``/clock`` restarts as they are found (log and
``/diagnostics``), the recording's report for metadata.yaml, and the lines at close.

No ROS entities here: :class:`Findings` is handed a logger and the function that
publishes a ``diagnostic_msgs/DiagnosticArray``.

A topic with nothing recorded is a warning at close only where something was due
(:func:`quiet_topics`): a topic the sim or the planner sends within every stride or at
its start, whose publisher was matched, of a robot the bag holds a whole stride of.  A
topic off by configuration or sent on request only (the terrain, the true apex, pushes,
the markers; the command topic a behaviour does not use), one nobody published, one of
a recording shorter than a stride, or one outside the package is an INFO line with the
reason.
"""

from __future__ import annotations

from typing import Callable, Iterable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from slip_ros.topics import TOPICS, base_name, in_namespace, split_namespace

from .clock import LogClock
from .topics import COMMAND_TOPICS, ON_REQUEST_TOPICS, RecordedTopic

__all__ = ["Findings", "CLOCK_WARNINGS", "quiet_topics"]

CLOCK_WARNINGS = 10  # /clock restarts logged one by one; later ones counted


class Findings:
    """Losses and clock restarts found while recording.

    ``logger``: an rclpy logger (info, warning, error, debug); ``publish(array)``: puts a
    DiagnosticArray on ``/diagnostics``; ``clock``: the recording clock, which stamps the
    diagnostics (those found before the first ``/clock`` wait for it, then go out
    stamped with it: :meth:`publish_held`).
    """

    def __init__(self, logger, publish: Callable[[DiagnosticArray], None], clock: LogClock):
        self.logger = logger
        self.publish = publish
        self.clock = clock
        self.clock_backs = 0
        self._held: list[DiagnosticArray] = []  # found before any sim time

    # -- while recording (called by the intake with its lock held) ----------------------
    def diagnose(self, name: str, message: str, values: dict) -> None:
        """One WARN status ``name`` on /diagnostics (held until a time is known)."""
        status = DiagnosticStatus(
            level=DiagnosticStatus.WARN,
            name=name,
            hardware_id="recorder",
            message=message,
            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()],
        )
        self._held.append(DiagnosticArray(status=[status]))
        if self.clock.known:
            self.publish_held()

    def publish_held(self) -> None:
        """Publish the diagnostics found so far, stamped with the latest time known (those
        found before the first /clock wait for it)."""
        held, self._held = self._held, []
        for array in held:
            array.header.stamp.sec, array.header.stamp.nanosec = divmod(
                self.clock.now(), 1_000_000_000
            )
            try:
                self.publish(array)
            except Exception as exc:  # noqa: BLE001 - shutting down: the log line stays
                self.logger.debug(f"cannot publish diagnostics: {exc}")

    @property
    def held(self) -> int:
        """Diagnostics waiting for the first /clock."""
        return len(self._held)

    def on_loss(self, topic: RecordedTopic, kind: str, count: int, seq: int) -> None:
        """``count`` messages of ``topic`` found missing at publication #``seq``: ``kind``
        "start" (published before the recorder matched the publisher) or "gap"."""
        if kind == "start":
            message = (
                f"{count} message(s) published before the recorder matched the "
                "publisher are not in the bag"
            )
        else:
            message = f"{count} message(s) missing before publication #{seq}"
        self.logger.warning(f"{topic.name}: {message}")
        self.diagnose(
            "recorder: loss",
            f"{topic.name}: {message}",
            {
                "topic": topic.name,
                "kind": "missed at start" if kind == "start" else "lost in transport",
                "count": count,
                "sequence": seq,
                "missed_at_start": topic.missed_at_start,
                "lost": topic.lost,
            },
        )

    def on_clock_back(self, topic: RecordedTopic, from_ns: int, to_ns: int) -> None:
        """/clock went back from ``from_ns`` to ``to_ns`` (a restarted sim)."""
        self.clock_backs += 1
        message = (
            f"/clock went back from {from_ns * 1e-9:.6f} s to {to_ns * 1e-9:.6f} s "
            "(the sim restarted?); recording on, log times of each run as they are"
        )
        if self.clock_backs <= CLOCK_WARNINGS:
            self.logger.warning(
                message
                + ("" if self.clock_backs < CLOCK_WARNINGS else "; further restarts only counted")
            )
            self.diagnose(
                "recorder: clock",
                message,
                {"from_ns": from_ns, "to_ns": to_ns, "restart": self.clock_backs},
            )

    # -- at close -----------------------------------------------------------------------
    def recording(self, topics: Iterable[RecordedTopic], held_at_close: int) -> dict:
        """What metadata.yaml's custom_data holds (JSON): per topic the messages lost in
        transport and those missed at the start, every /clock restart (from, to ns), and
        the messages logged at 0 for want of a /clock."""
        topics = list(topics)
        return {
            "lost_in_transport": {t.name: t.lost for t in topics},
            "missed_at_start": {t.name: t.missed_at_start for t in topics},
            "clock_restarts": [list(r) for r in self.clock.restarts],
            "logged_at_zero_without_clock": held_at_close,
        }

    def closing(
        self,
        summary,
        topics: Iterable[RecordedTopic],
        pending: Iterable[str],
        held_at_close: int,
    ) -> None:
        """Log the closed bag (a :class:`slip_ros.bag.BagSummary`) and, per topic, what
        went wrong; the topics with nothing recorded as :func:`quiet_topics` tells them
        apart (``pending``: the named topics never subscribed)."""
        s, log, topics = summary, self.logger, list(topics)
        log.info(
            f"closed bag {s.path}: {s.message_count} messages on "
            f"{len(s.message_counts)} topic(s), {s.duration_ns * 1e-9:.3f} s of log time"
        )
        for t in topics:
            written = s.message_counts.get(t.name, 0)
            if t.lost or written != t.received:
                log.warning(
                    f"{t.name}: received {t.received}, written {written}, "
                    f"lost in transport {t.lost}"
                )
            if t.missed_at_start:
                log.warning(
                    f"{t.name}: {t.missed_at_start} message(s) published before the "
                    "recorder matched the publisher are missing at the start"
                )
            if t.unstamped:
                log.warning(
                    f"{t.name}: {t.unstamped} message(s) with negative header stamp "
                    "logged at their receive time"
                )
        if held_at_close:
            log.warning(
                f"no /clock received: {held_at_close} message(s) without a stamp logged at time 0"
            )
        if self.clock_backs:
            log.warning(
                f"/clock went backwards {self.clock_backs} time(s) (sim restarts): "
                "the bag holds one run after the other"
            )
        missing, quiet = quiet_topics(topics, pending)
        for why, names in quiet.items():
            log.info(f"nothing recorded on {', '.join(names)} ({why})")
        if missing:
            log.warning(
                f"no messages received on {', '.join(missing)}, though a publisher was "
                "matched and a whole stride was recorded"
            )


#: why a topic with nothing recorded is no fault (the INFO lines at close)
OFF = "off by configuration or not requested"
NO_PUBLISHER = "no publisher during the recording"
NO_STRIDE = "no whole stride recorded"
OUTSIDE = "not a slip_ros topic: nothing expected"
#: a robot's stride runs from one message on this topic to the next
APEX = "/slip/apex"


def quiet_topics(
    topics: Iterable[RecordedTopic], pending: Iterable[str]
) -> tuple[list[str], dict[str, list[str]]]:
    """The topics with nothing recorded: (those a user must look at, {why not: names}).

    Nothing on a topic is a fault only where something was due: a topic of the package
    that its publishers send within every stride or once at their start (all of
    ``slip_ros.topics`` but :data:`~.topics.ON_REQUEST_TOPICS`), with a publisher of
    another node matched during the recording (``publishers_seen``), of a robot the
    recording holds a whole stride of (two messages on its /slip/apex, in its
    namespace).  Of :data:`~.topics.COMMAND_TOPICS` one carrying the commands is
    enough.  Everything else is news: off by configuration or not requested, no
    publisher, no whole stride, or a topic the package knows nothing of.  Names sorted."""
    topics = list(topics)
    by_name = {t.name: t for t in topics}
    silent = sorted(set(pending) | {t.name for t in topics if not t.received})
    commanded = {
        split_namespace(t.name)[0]
        for t in topics
        if t.received and base_name(t.name) in COMMAND_TOPICS
    }
    missing, quiet = [], {}
    for name in silent:
        base, topic = base_name(name), by_name.get(name)
        robot = split_namespace(name)[0] if base in TOPICS else None
        apex = by_name.get(in_namespace(APEX, robot)) if robot is not None else None
        if base in ON_REQUEST_TOPICS or (base in COMMAND_TOPICS and robot in commanded):
            why = OFF
        elif topic is None or topic.publishers_seen <= 0:
            why = NO_PUBLISHER
        elif robot is None:
            why = OUTSIDE
        elif apex is None or apex.received < 2:
            why = NO_STRIDE
        else:
            missing.append(name)
            continue
        quiet.setdefault(why, []).append(name)
    return missing, quiet
