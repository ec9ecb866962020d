"""Recorder node: every slip_ros topic into a rosbag2-compatible MCAP bag.

Subscribes serialized (raw CDR, no deserialization) with QoS that loses nothing:
reliable, KEEP_ALL history, transient-local for the latched topics
(``slip_ros.topics.LATCHED_TOPICS``) or when every publisher offers it; a topic whose
publishers are incompatible (e.g. best-effort) is re-subscribed with QoS adapted to
their offers, as rosbag2 does.  The recorded subscriptions are taken by an intake
thread (:mod:`.recorder_intake`) and written by a writer thread
(:mod:`.recorder_writer`); the discovery timer and the stop service run on the node's
executor as usual.

Time stamps (ns).  ``timestamp:=header`` (default) stores as MCAP ``log_time`` the
message's own stamp when its first field is a ``std_msgs/Header`` or
``builtin_interfaces/Time`` (Odometry, JointState, WrenchStamped, DiagnosticArray,
Clock), and for the others (Float64, String, MarkerArray) a time on the recording clock
(:mod:`.recorder_clock`): the receive time, or for latched topics the publication time.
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

import argparse
import importlib
import json
import sys
import threading
import time
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (IntegerRange, ParameterDescriptor, ParameterType,
                                SetParametersResult)
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from std_srvs.srv import Trigger

from slip_ros.bag import BagWriter
from slip_ros.bag.definitions import DefinitionError, first_field_type
from slip_ros.bag.writer import DEFAULT_CHUNK_SIZE
from slip_ros.nodes.common import (accept_integer_literals, event_qos, parameter_error_text,
                                   spin_until, split_ros_args, stop_on_signals)
from slip_ros.nodes.recorder_clock import LogClock
from slip_ros.nodes.recorder_intake import (Intake, IntakeGroup, RecordedTopic, bag_qos,
                                            not_spun)
from slip_ros.nodes.recorder_writer import WriterThread
from slip_ros.topics import (DEFAULT_RECORD_TOPICS, LATCHED_TOPICS, ROOT, SERVICES, TOPICS,
                             base_name, relative)

__all__ = ["Recorder", "main", "default_output", "bag_qos", "message_class",
           "RECORDING_KEY"]

STOP_SERVICE = "/recorder/stop"
CLOCK_TOPIC = "/clock"
DIAGNOSTICS_TOPIC = "/diagnostics"
assert STOP_SERVICE in SERVICES
TIMESTAMPS = ("header", "receive")
COMPRESSION = ("zstd", "none")
_STAMPED_FIRST_FIELDS = ("std_msgs/msg/Header", "builtin_interfaces/msg/Time")
CLOCKS = ("sim", "wall")
#: metadata.yaml custom_data key of the recording's losses and clock restarts (JSON)
RECORDING_KEY = "slip_ros.recording"
_CLOCK_WARNINGS = 10  # /clock restarts logged one by one; later ones counted


def default_output(namespace: str = ROOT) -> Path:
    """``./slip_YYYY_MM_DD-HH_MM_SS`` (local wall time), like ``ros2 bag record``'s default;
    in a namespace ``/robot1``: ``./slip_robot1_YYYY_...`` (two robots started together)."""
    robot = namespace.strip("/").replace("/", "_")
    return Path.cwd() / time.strftime(f"slip_{robot + '_' if robot else ''}%Y_%m_%d-%H_%M_%S")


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


class Recorder(Node):
    """Record topics into one bag (module docstring: QoS, time stamps, losses, closing).

    Parameters (read-only after start): ``output`` (bag directory, created; default
    ``./slip_YYYY_MM_DD-HH_MM_SS``), ``topics`` (names, relative ones resolved in the
    recorder's namespace, or ``["all"]``; default every topic of ``slip_ros.topics``,
    relative: under ``-r __ns:=/robot1`` /robot1/slip/apex, ...), ``compression`` (zstd |
    none), ``chunk_size``
    (bytes, default 786432 as rosbag2), ``timestamp`` (header | receive), ``clock``
    (sim | wall: the recording clock) and ``discovery_period`` (s of wall time).
    """

    def __init__(self, **kwargs):
        super().__init__("recorder", **kwargs)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        accept_integer_literals(self, ("discovery_period",))
        ro = {"read_only": True}
        self.declare_parameter("output", "", ParameterDescriptor(
            description="bag directory to create (never overwritten); empty: "
                        "./slip_YYYY_MM_DD-HH_MM_SS", **ro))
        self.declare_parameter("topics", [relative(t) for t in DEFAULT_RECORD_TOPICS],
                               ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING_ARRAY,
            description='topic names (relative: in the recorder\'s namespace), or ["all"]: '
                        'every topic as it appears', **ro))
        self.declare_parameter("compression", "zstd", ParameterDescriptor(
            description="MCAP chunk compression: zstd | none", **ro))
        self.declare_parameter("chunk_size", DEFAULT_CHUNK_SIZE, ParameterDescriptor(
            description="MCAP chunk size before compression, bytes", **ro,
            integer_range=[IntegerRange(from_value=1024, to_value=1 << 30, step=1)]))
        self.declare_parameter("timestamp", "header", ParameterDescriptor(
            description="log time: header (message stamp if it has one, else the recording "
                        "clock) | receive (the recording clock)", **ro))
        self.declare_parameter("clock", "sim", ParameterDescriptor(
            description="recording clock: sim (/clock: the last one received before the "
                        "message, published before it for latched topics) | wall (the "
                        "middleware's reception time)", **ro))
        self.declare_parameter("discovery_period", 0.5, ParameterDescriptor(
            type=ParameterType.PARAMETER_DOUBLE,
            description="graph polling period for topics not yet subscribed, s (wall time)",
            **ro))

        self._timestamp = self.get_parameter("timestamp").value
        topics = list(self.get_parameter("topics").value)
        self._all = topics == ["all"]
        if not self._all:                      # relative names: in this node's namespace
            topics = [self.resolve_topic_name(t) for t in topics]
        self._clock_topic = self.resolve_topic_name(relative(CLOCK_TOPIC))
        output = self.get_parameter("output").value
        self.output = (Path(output).expanduser() if output
                       else default_output(self.get_namespace()))

        self.stop_requested = threading.Event()
        self._topics: dict[str, RecordedTopic] = {}
        self._sim_time = self.get_parameter("clock").value == "sim"
        self._log_clock = LogClock(self._sim_time)
        self._pending: set[str] = set() if self._all else set(topics)
        self._resubscribe: set[str] = set()
        self._summary = None
        self._clock_backs = 0
        self._held_at_close = 0
        self._held_diagnostics: list[DiagnosticArray] = []  # found before any sim time

        self._writer = BagWriter(self.output,
                                 compression=self.get_parameter("compression").value,
                                 chunk_size=self.get_parameter("chunk_size").value)
        self._writing = WriterThread(self._writer)
        self._diagnostics = self.create_publisher(DiagnosticArray, relative(DIAGNOSTICS_TOPIC),
                                                  event_qos())
        self._intake_group = IntakeGroup()
        self._intake = Intake(self, self._topics, self._log_clock, self._writing,
                              header_stamps=self._timestamp == "header",
                              on_loss=self._on_loss, on_clock_back=self._on_clock_back,
                              on_first_clock=self._publish_held_diagnostics)

        for name in topics if not self._all else ():
            if base_name(name) in TOPICS:
                self._subscribe(name, TOPICS[base_name(name)])
        if self._sim_time and self._clock_topic not in self._topics:
            # /clock not recorded (yet): follow it anyway for the receive times
            tracker = RecordedTopic(self._clock_topic, TOPICS[CLOCK_TOPIC], True, record=False)
            tracker.subscription = self.create_subscription(
                message_class(TOPICS[CLOCK_TOPIC]), self._clock_topic, not_spun,
                QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1000,
                           reliability=ReliabilityPolicy.BEST_EFFORT), raw=True,
                callback_group=self._intake_group,
                event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
            self._intake.tracker = self._intake.clock_topic = tracker
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._discovery = self.create_timer(self.get_parameter("discovery_period").value,
                                            self._discover, clock=self._steady)
        self._stop_service = self.create_service(Trigger, relative(STOP_SERVICE), self._on_stop)
        self._intake.start()
        self.get_logger().info(
            f"recording {'all topics' if self._all else f'{len(topics)} topic(s)'} to "
            f"{self.output} (log time: {self._timestamp}, recording clock: "
            f"{self.get_parameter('clock').value})")

    # -- parameters ---------------------------------------------------------------------
    def _on_set_parameters(self, params):
        for p in params:
            v = p.value
            if p.name == "topics":
                names = list(v)
                if not names:
                    return SetParametersResult(successful=False, reason="topics: empty list")
                if "all" in names and names != ["all"]:
                    return SetParametersResult(successful=False,
                                               reason='topics: "all" must be the only entry')
                for n in names:
                    try:
                        if n != "all":
                            self.resolve_topic_name(n)
                    except Exception as exc:  # noqa: BLE001 - rclpy's invalid-name errors
                        why = str(exc).splitlines()[0].split(", at ")[0]
                        why = why.removeprefix("failed to resolve name: ")
                        return SetParametersResult(
                            successful=False, reason=f"topics: {n!r} is not a topic name ({why})")
                if len({n if n == "all" else self.resolve_topic_name(n) for n in names}) \
                        != len(names):
                    return SetParametersResult(successful=False, reason="topics: duplicates")
            elif p.name == "compression" and v not in COMPRESSION:
                return SetParametersResult(
                    successful=False, reason=f"compression {v!r} is not one of {COMPRESSION}")
            elif p.name == "timestamp" and v not in TIMESTAMPS:
                return SetParametersResult(
                    successful=False, reason=f"timestamp {v!r} is not one of {TIMESTAMPS}")
            elif p.name == "clock" and v not in CLOCKS:
                return SetParametersResult(
                    successful=False, reason=f"clock {v!r} is not one of {CLOCKS}")
            elif p.name == "output" and v:
                path = Path(v).expanduser()
                if path.exists():
                    return SetParametersResult(
                        successful=False, reason=f"output {path} already exists; refusing to "
                                                 "overwrite a bag")
            elif p.name == "discovery_period" and not (0.01 <= float(v) <= 60.0):
                return SetParametersResult(
                    successful=False, reason=f"discovery_period {v} s outside [0.01, 60]")
        return SetParametersResult(successful=True)

    # -- subscriptions ------------------------------------------------------------------
    def _request_qos(self, name: str) -> QoSProfile:
        """Reliable KEEP_ALL; best effort / volatile only if a publisher needs it."""
        offers = [i.qos_profile for i in self.get_publishers_info_by_topic(name)]
        reliability = ReliabilityPolicy.RELIABLE
        if any(o.reliability == ReliabilityPolicy.BEST_EFFORT for o in offers):
            reliability = ReliabilityPolicy.BEST_EFFORT
            self.get_logger().warning(f"{name}: a publisher is best effort; recording best "
                                      "effort, messages can be lost")
        if offers:
            latched = all(o.durability == DurabilityPolicy.TRANSIENT_LOCAL for o in offers)
        else:
            latched = base_name(name) in LATCHED_TOPICS
        return QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1000, reliability=reliability,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                          else DurabilityPolicy.VOLATILE)

    def _subscribe(self, name: str, type_name: str) -> None:
        try:
            cls = message_class(type_name)
            stamped = first_field_type(type_name) in _STAMPED_FIRST_FIELDS
        except (ImportError, ValueError, DefinitionError) as exc:
            self.get_logger().error(f"cannot record {name}: {exc}")
            self._pending.discard(name)
            return
        topic = self._topics.get(name)
        if topic is None:
            topic = self._topics[name] = RecordedTopic(name, type_name, stamped)
        elif topic.subscription is not None:
            self._unsubscribe(topic)

        def on_lost(event, _topic=topic):
            _topic.lost_events += event.total_count_change
            self.get_logger().warning(f"{_topic.name}: middleware lost "
                                      f"{event.total_count_change} message(s)")

        def on_incompatible(event, _name=name):
            self.get_logger().warning(f"{_name}: publisher QoS incompatible with the recorder "
                                      f"(policy {event.last_policy_kind}); re-subscribing")
            self._resubscribe.add(_name)

        qos = self._request_qos(name)
        subscription = self.create_subscription(
            cls, name, not_spun, qos, raw=True,
            callback_group=self._intake_group,
            event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
        events = SubscriptionEventCallbacks(message_lost=on_lost, incompatible_qos=on_incompatible,
                                            use_default_callbacks=False)
        topic.event_handlers = events.create_event_handlers(self._intake_group,
                                                            subscription.handle, name)
        topic.latched = qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
        topic.subscription = subscription
        self._pending.discard(name)
        if name == self._clock_topic:
            tracker = self._intake.tracker
            self._intake.clock_topic = topic
            if tracker is not None:
                self._intake.tracker = None
                self._unsubscribe(tracker)

    def _unsubscribe(self, topic: RecordedTopic) -> None:
        for handler in topic.event_handlers:
            handler.destroy()
        topic.event_handlers = []
        subscription, topic.subscription = topic.subscription, None
        self.destroy_subscription(subscription)

    def _discover(self) -> None:
        for name in list(self._resubscribe):
            self._resubscribe.discard(name)
            if name in self._topics and not self._intake.closing:
                self._subscribe(name, self._topics[name].type)
        if not (self._pending or self._all) or self._intake.closing:
            return
        for name, types in self.get_topic_names_and_types():
            if name in self._topics or not (self._all or name in self._pending):
                continue
            if self._all and any(part.startswith("_") for part in name.split("/")):
                continue  # hidden topics, as rosbag2 without --include-hidden-topics
            if len(types) != 1:
                self.get_logger().error(f"cannot record {name}: published with several types "
                                        f"{types}")
                self._pending.discard(name)
                continue
            self._subscribe(name, types[0])
            self.get_logger().info(f"recording {name} ({types[0]})")

    # -- losses and clock restarts (called by the intake with its lock held) ------------
    def _diagnose(self, name: str, message: str, values: dict) -> None:
        status = DiagnosticStatus(level=DiagnosticStatus.WARN, name=name,
                                  hardware_id="recorder", message=message,
                                  values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
        self._held_diagnostics.append(DiagnosticArray(status=[status]))
        if self._log_clock.known:
            self._publish_held_diagnostics()

    def _publish_held_diagnostics(self) -> None:
        """Publish the diagnostics found so far, stamped with the latest time known (those
        found before the first /clock wait for it)."""
        held, self._held_diagnostics = self._held_diagnostics, []
        for array in held:
            array.header.stamp.sec, array.header.stamp.nanosec = divmod(
                self._log_clock.now(), 1_000_000_000)
            try:
                self._diagnostics.publish(array)
            except Exception as exc:  # noqa: BLE001 - shutting down: the log line stays
                self.get_logger().debug(f"cannot publish diagnostics: {exc}")

    def _on_loss(self, topic: RecordedTopic, kind: str, count: int, seq: int) -> None:
        if kind == "start":
            message = (f"{count} message(s) published before the recorder matched the "
                       "publisher are not in the bag")
        else:
            message = f"{count} message(s) missing before publication #{seq}"
        self.get_logger().warning(f"{topic.name}: {message}")
        self._diagnose("recorder: loss", f"{topic.name}: {message}",
                       {"topic": topic.name, "kind": "missed at start" if kind == "start"
                        else "lost in transport", "count": count, "sequence": seq,
                        "missed_at_start": topic.missed_at_start, "lost": topic.lost})

    def _on_clock_back(self, topic: RecordedTopic, from_ns: int, to_ns: int) -> None:
        self._clock_backs += 1
        message = (f"/clock went back from {from_ns * 1e-9:.6f} s to {to_ns * 1e-9:.6f} s "
                   "(the sim restarted?); recording on, log times of each run as they are")
        if self._clock_backs <= _CLOCK_WARNINGS:
            self.get_logger().warning(message + ("" if self._clock_backs < _CLOCK_WARNINGS
                                                 else "; further restarts only counted"))
            self._diagnose("recorder: clock", message,
                           {"from_ns": from_ns, "to_ns": to_ns, "restart": self._clock_backs})

    @property
    def recording_report(self) -> dict:
        """What metadata.yaml's custom_data[RECORDING_KEY] holds (JSON): per topic the
        messages lost in transport and those missed at the start (published before the
        recorder matched their publisher), and every /clock restart (from, to ns)."""
        topics = self._topics.values()
        return {"lost_in_transport": {t.name: t.lost for t in topics},
                "missed_at_start": {t.name: t.missed_at_start for t in topics},
                "clock_restarts": [list(r) for r in self._log_clock.restarts],
                "logged_at_zero_without_clock": self._held_at_close}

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
            drained, self._held_at_close = self._intake.drain()
            self._writing.finish()
            if drained:
                self.get_logger().info(f"took {drained} waiting message(s) before closing")
        self._summary = self._writer.close(
            custom_data={RECORDING_KEY: json.dumps(self.recording_report, sort_keys=True)})
        self._report()
        return self._summary

    def _report(self) -> None:
        s = self._summary
        log = self.get_logger()
        log.info(f"closed bag {s.path}: {s.message_count} messages on "
                 f"{len(s.message_counts)} topic(s), {s.duration_ns * 1e-9:.3f} s of log time")
        for t in self._topics.values():
            written = s.message_counts.get(t.name, 0)
            if t.lost or written != t.received:
                log.warning(f"{t.name}: received {t.received}, written {written}, "
                            f"lost in transport {t.lost}")
            if t.missed_at_start:
                log.warning(f"{t.name}: {t.missed_at_start} message(s) published before the "
                            "recorder matched the publisher are missing at the start")
            if t.unstamped:
                log.warning(f"{t.name}: {t.unstamped} message(s) with negative header stamp "
                            "logged at their receive time")
        if self._held_at_close:
            log.warning(f"no /clock received: {self._held_at_close} message(s) without a stamp "
                        "logged at time 0")
        if self._clock_backs:
            log.warning(f"/clock went backwards {self._clock_backs} time(s) (sim restarts): "
                        "the bag holds one run after the other")
        quiet = sorted(set(self._pending) | {t.name for t in self._topics.values() if not t.received})
        # A topic nobody publishes (a command topic no node uses in this run) is news, not
        # a fault; one whose publisher sent nothing the recorder received is a warning.
        silent = [name for name in quiet if self._published(name)]
        unpublished = [name for name in quiet if name not in silent]
        if unpublished:
            log.info(f"not published during the recording: {', '.join(unpublished)}")
        if silent:
            log.warning(f"no messages received on {', '.join(silent)}")
        if self._intake.error is not None:
            log.error(f"the intake thread failed ({self._intake.error!r}); messages waiting "
                      "in the subscriptions were taken at close")
        if self._writing.error is not None:
            log.error(f"writing failed: {self._writing.error}; "
                      f"{self._writing.dropped_after_error} message(s) not written")

    def _published(self, name: str) -> bool:
        """Whether a publisher of ``name`` is in the graph (True when that cannot be asked
        any more, so that a silent topic is still warned about)."""
        try:
            return self.count_publishers(name) > 0
        except Exception:  # noqa: BLE001 - the context is already shut down
            return True

    @property
    def writer_error(self) -> BaseException | None:
        """The exception that stopped writing (disk full, ...), None if all went well."""
        return self._writing.error

    @property
    def lost_counts(self) -> dict[str, int]:
        """Per topic: messages known lost in transport (sequence gaps + message-lost events)."""
        return {t.name: t.lost for t in self._topics.values()}

    @property
    def missed_at_start(self) -> dict[str, int]:
        """Per topic: messages published before the recorder matched their publisher."""
        return {t.name: t.missed_at_start for t in self._topics.values()}

    @property
    def received_counts(self) -> dict[str, int]:
        return {t.name: t.received for t in self._topics.values()}

    def _on_stop(self, request, response):
        try:
            s = self.close()
        except Exception as exc:
            response.success = False
            response.message = f"closing {self.output} failed: {exc}"
            return response
        response.success = self.writer_error is None
        response.message = (f"closed {s.path}: {s.message_count} messages on "
                            f"{len(s.message_counts)} topic(s)")
        if self.writer_error is not None:
            response.message += f"; writing failed: {self.writer_error}"
        self.stop_requested.set()
        return response

    def destroy_node(self):
        try:
            self.close()
        finally:
            # the event handlers are not the node's waitables (the intake waits on them):
            # destroy them here, or they keep their subscriptions' readers alive, matched
            # and never acknowledging, until the context ends
            for topic in self._intake.all_topics():
                for handler in topic.event_handlers:
                    handler.destroy()
                topic.event_handlers = []
            super().destroy_node()


def _parse(argv: list[str], prog: str | None) -> tuple[argparse.Namespace, list[Parameter]]:
    parser = argparse.ArgumentParser(
        prog=prog, description="Record slip_ros topics to a rosbag2 MCAP bag (closes on "
        "Ctrl-C, SIGTERM or the /recorder/stop service). ROS parameters can also be given "
        "after --ros-args -p NAME:=VALUE.")
    parser.add_argument("-o", "--output", help="bag directory to create (default "
                        "./slip_YYYY_MM_DD-HH_MM_SS)")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC",
                        help='topics to record, or "all" (default: every slip_ros topic)')
    parser.add_argument("--compression", choices=COMPRESSION)
    parser.add_argument("--chunk-size", type=int, metavar="BYTES")
    parser.add_argument("--timestamp", choices=TIMESTAMPS)
    parser.add_argument("--clock", choices=CLOCKS, help="recording clock (default sim)")
    ns = parser.parse_args(argv)
    overrides = []
    for name, value in (("output", ns.output), ("topics", ns.topics),
                        ("compression", ns.compression), ("chunk_size", ns.chunk_size),
                        ("timestamp", ns.timestamp), ("clock", ns.clock)):
        if value is not None:
            overrides.append(Parameter(name, value=value))
    return ns, overrides


def main(args=None, prog=None) -> int:
    name = prog or "recorder"
    argv = list(sys.argv if args is None else [name, *args])
    own, error = split_ros_args(argv, name)
    if error is not None:
        print(error, file=sys.stderr)
        return 2
    _, overrides = _parse(own, prog)
    stop = threading.Event()
    stop_on_signals(stop)      # before the node exists: a signal while it starts is no traceback
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        try:
            node = Recorder(parameter_overrides=overrides)
        except Exception as exc:  # invalid parameter, existing output, ...
            print(f"{name}: error: {parameter_error_text(exc)}", file=sys.stderr)
            return 2
        spin_until(node, lambda: stop.is_set() or node.stop_requested.is_set())
        node.close()
        return 0 if node.writer_error is None else 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
