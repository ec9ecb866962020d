"""The recorder node: every slip_ros topic into a rosbag2-compatible MCAP bag.

Subscribes serialized (raw CDR, no deserialization) with QoS that loses nothing:
reliable, KEEP_ALL history, transient-local for the latched topics
(``slip_ros.topics.LATCHED_TOPICS``) or when every publisher offers it; a topic whose
publishers are incompatible (e.g. best-effort) is re-subscribed with QoS adapted to
their offers, as rosbag2 does.  The recorded subscriptions are taken by an intake
thread (:mod:`.intake`) and written by a writer thread
(:mod:`.writer`); the discovery timer and the stop service run on the node's
executor as usual.

Time stamps (ns).  ``timestamp:=header`` (default) stores as MCAP ``log_time`` the
message's own stamp when its first field is a ``std_msgs/Header`` or
``builtin_interfaces/Time`` (Odometry, JointState, WrenchStamped, DiagnosticArray,
Clock), and for the others (Float64, String, MarkerArray) a time on the recording clock
(:mod:`.clock`): the receive time, or for latched topics the publication time.
``timestamp:=receive`` uses that for every message, like ``ros2 bag record
--use-sim-time``.  ``clock:=sim`` (default): the recording clock is ``/clock``,
followed with the recorder's own subscription (the one that records it; no
``use_sim_time``, which would subscribe ``/clock`` a second time); messages arriving
before the first ``/clock`` are logged at its time.  ``clock:=wall``: the middleware's
wall-clock reception time.  ``publish_time`` is the publisher's source time stamp (wall
clock, as rosbag2's send time stamp); the MCAP ``sequence`` is the publication sequence
number.

Losses are reported (log at close, ``/diagnostics`` when found, and the bag's
metadata.yaml ``custom_data["slip_ros.recording"]``, JSON): per topic, messages lost in
transport (sequence gaps, the middleware's message-lost events) and messages published
before the recorder matched their publisher (the sequence numbers before the first
received).  A ``/clock`` going backwards (a sim restarted while recording) is warned
about (log and ``/diagnostics`` status ``recorder: clock``) and recorded on: each run
keeps its own sim times.

The bag is closed (summary, indexes, metadata.yaml) by the ``/recorder/stop``
service (std_srvs/Trigger), on SIGINT or SIGTERM, and by :meth:`Recorder.close`
(idempotent; also called from ``destroy_node``).  Before closing, messages already
waiting in the subscriptions are taken and written.  A ``kill -9`` leaves a file
readable up to the last complete chunk (see :class:`slip_ros.bag.BagReader`).
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_srvs.srv import Trigger

from slip_ros.topics import ROOT, SERVICES, relative

from ..common import event_qos
from . import params
from .clock import ClockSource
from .intake import Intake, IntakeGroup
from .report import Findings
from .subscriptions import CLOCK_TOPIC, Subscriptions
from .topics import TopicSelection
from .writer import WriterThread

__all__ = ["Recorder", "default_output", "RECORDING_KEY", "STOP_SERVICE"]

STOP_SERVICE = "/recorder/stop"
DIAGNOSTICS_TOPIC = "/diagnostics"
assert STOP_SERVICE in SERVICES
#: metadata.yaml custom_data key of the recording's losses and clock restarts (JSON)
RECORDING_KEY = "slip_ros.recording"


def default_output(namespace: str = ROOT) -> Path:
    """``./slip_YYYY_MM_DD-HH_MM_SS`` (local wall time), like ``ros2 bag record``'s default;
    in a namespace ``/robot1``: ``./slip_robot1_YYYY_...`` (two robots started together)."""
    robot = namespace.strip("/").replace("/", "_")
    return Path.cwd() / time.strftime(f"slip_{robot + '_' if robot else ''}%Y_%m_%d-%H_%M_%S")


class Recorder(Node):
    """Record topics into one bag (module docstring: QoS, time stamps, losses, closing).

    Parameters (read-only after start): ``output`` (bag directory, created; default
    ``./slip_YYYY_MM_DD-HH_MM_SS``), ``topics`` (names, relative ones resolved in the
    recorder's namespace, or ``["all"]``; default every topic of ``slip_ros.topics``,
    relative: under ``-r __ns:=/robot1`` /robot1/slip/apex, ...), ``compression`` (zstd |
    none), ``chunk_size``
    (bytes, default 786432 as rosbag2), ``timestamp`` (header | receive), ``clock``
    (sim | wall: the recording clock) and ``discovery_period`` (s of wall time).

    Its parts: the :class:`~.topics.TopicSelection` of the topics to record, the
    :class:`~.clock.ClockSource` of log times, the :class:`~.writer.WriterThread` of the
    bag, the :class:`~.report.Findings` of losses and clock restarts, the
    :class:`~.intake.Intake` that takes the messages and the
    :class:`~.subscriptions.Subscriptions` it takes them from.
    """

    def __init__(self, **kwargs):
        super().__init__("recorder", **kwargs)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        params.declare(self)
        options = params.read(self)
        self._timestamp = options.timestamp
        self._clock_name = options.clock
        topics = list(options.topics)
        everything = topics == ["all"]
        if not everything:  # relative names: in this node's namespace
            topics = [self.resolve_topic_name(t) for t in topics]
        self.output = (
            Path(options.output).expanduser()
            if options.output
            else default_output(self.get_namespace())
        )

        self.stop_requested = threading.Event()
        self._summary = None
        self._held_at_close = 0
        self._selection = TopicSelection(None if everything else topics)
        self._clock_source = ClockSource(
            self.resolve_topic_name(relative(CLOCK_TOPIC)), sim=options.clock == "sim"
        )
        self._writing = WriterThread(
            self.output, compression=options.compression, chunk_size=options.chunk_size
        )
        diagnostics = self.create_publisher(
            DiagnosticArray, relative(DIAGNOSTICS_TOPIC), event_qos()
        )
        self._findings = Findings(
            self.get_logger(), diagnostics.publish, self._clock_source.log_clock
        )
        group = IntakeGroup()
        self._recorded = Subscriptions(self, self._selection, self._clock_source, group)
        self._intake = Intake(
            self.context,
            self.get_logger(),
            self._recorded.topics,
            self._clock_source,
            self._writing,
            header_stamps=options.timestamp == "header",
            publishers_info=self.get_publishers_info_by_topic,
            on_loss=self._findings.on_loss,
            on_clock_back=self._findings.on_clock_back,
            on_first_clock=self._findings.publish_held,
        )
        self._recorded.start()
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._discovery = self.create_timer(
            options.discovery_period, self._discover, clock=self._steady
        )
        self._stop_service = self.create_service(Trigger, relative(STOP_SERVICE), self._on_stop)
        self._intake.start()
        self.get_logger().info(
            f"recording {'all topics' if everything else f'{len(topics)} topic(s)'} to "
            f"{self.output} (log time: {self._timestamp}, recording clock: "
            f"{self._clock_name})"
        )

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        for p in parameters:
            reason = params.problem(p.name, p.value, self.resolve_topic_name)
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _discover(self) -> None:
        if not self._intake.closing:
            self._recorded.note_publishers()
            self._recorded.discover()

    # -- what was recorded --------------------------------------------------------------
    @property
    def topics(self) -> dict:
        """The topics subscribed so far: name -> :class:`~.topics.RecordedTopic`."""
        return self._recorded.topics

    @property
    def pending(self) -> set[str]:
        """The named topics not subscribed yet (waiting for a publisher)."""
        return set(self._selection.pending)

    @property
    def recording_report(self) -> dict:
        """What metadata.yaml's custom_data[RECORDING_KEY] holds (JSON): per topic the
        messages lost in transport and those missed at the start (published before the
        recorder matched their publisher), and every /clock restart (from, to ns)."""
        return self._findings.recording(self.topics.values(), self._held_at_close)

    @property
    def writer_error(self) -> BaseException | None:
        """The exception that stopped writing (disk full, ...), None if all went well."""
        return self._writing.error

    @property
    def lost_counts(self) -> dict[str, int]:
        """Per topic: messages known lost in transport (sequence gaps + message-lost events)."""
        return {t.name: t.lost for t in self.topics.values()}

    @property
    def missed_at_start(self) -> dict[str, int]:
        """Per topic: messages published before the recorder matched their publisher."""
        return {t.name: t.missed_at_start for t in self.topics.values()}

    @property
    def received_counts(self) -> dict[str, int]:
        return {t.name: t.received for t in self.topics.values()}

    # -- closing ------------------------------------------------------------------------
    @property
    def closed(self) -> bool:
        return self._summary is not None

    def close(self):
        """Write what was received, close the bag (summary + metadata.yaml); idempotent.

        Call it from the thread that spins this node, or after its executor stopped.
        Returns the :class:`slip_ros.bag.BagSummary`."""
        if self._summary is not None:
            return self._summary
        if not self._intake.closing:
            self._recorded.note_publishers()
            drained, self._held_at_close = self._intake.drain()
            self._writing.finish()
            if drained:
                self.get_logger().info(f"took {drained} waiting message(s) before closing")
        self._summary = self._writing.close(
            custom_data={RECORDING_KEY: json.dumps(self.recording_report, sort_keys=True)}
        )
        self._report()
        return self._summary

    def _report(self) -> None:
        self._findings.closing(
            self._summary,
            self.topics.values(),
            self._selection.pending,
            self._held_at_close,
        )
        log = self.get_logger()
        if self._intake.error is not None:
            log.error(
                f"the intake thread failed ({self._intake.error!r}); messages waiting "
                "in the subscriptions were taken at close"
            )
        if self._writing.error is not None:
            log.error(
                f"writing failed: {self._writing.error}; "
                f"{self._writing.dropped_after_error} message(s) not written"
            )

    def _on_stop(self, request, response):
        try:
            s = self.close()
        except Exception as exc:
            response.success = False
            response.message = f"closing {self.output} failed: {exc}"
            return response
        response.success = self.writer_error is None
        response.message = (
            f"closed {s.path}: {s.message_count} messages on {len(s.message_counts)} topic(s)"
        )
        if self.writer_error is not None:
            response.message += f"; writing failed: {self.writer_error}"
        self.stop_requested.set()
        return response

    def destroy_node(self):
        try:
            self.close()
        finally:
            self._recorded.destroy_event_handlers()
            super().destroy_node()
