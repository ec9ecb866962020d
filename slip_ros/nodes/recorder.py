"""Recorder node: every slip_ros topic into a rosbag2-compatible MCAP bag.

Subscribes serialized (raw CDR, no deserialization) with QoS that loses nothing:
reliable, KEEP_ALL history, transient-local for the latched topics
(``slip_ros.topics.LATCHED_TOPICS``) or when every publisher offers it; a topic whose
publishers are incompatible (e.g. best-effort) is re-subscribed with QoS adapted to
their offers, as rosbag2 does.  The subscriptions are not spun by an executor: an
intake thread of the node waits on them alone (an rclpy executor rebuilds its wait set
over every entity of the node, QoS event handlers included, at each wake-up, which
costs as much as dozens of takes) and takes every message waiting in any of them; the
batch goes through a queue to a writer thread, so slow disk or chunk compression never
blocks the intake.  The subscriptions' QoS events (message lost, incompatible QoS) are
in the intake's wait set too (an event waited on apart from its subscription's data
keeps Fast DDS's wait from blocking); the discovery timer and the stop service run on
the node's executor as usual.

Time stamps (ns).  ``timestamp:=header`` (default) stores as MCAP
``log_time`` the message's own stamp when its first field is a ``std_msgs/Header``
or ``builtin_interfaces/Time`` (Odometry, JointState, WrenchStamped,
DiagnosticArray, Clock), and the receive time for the others (Float64, String,
MarkerArray); ``timestamp:=receive`` uses the receive time for every message, like
``ros2 bag record --use-sim-time``.  With ``clock:=sim`` (default) the receive time is
the simulation time at the moment the middleware received the message: the value of
the last ``/clock`` message received before it (compared on the middleware's reception
time stamps, so it does not depend on the order in which messages are taken), 0
before the first ``/clock``.  The recorder follows ``/clock`` with its own
subscription (the one that records it), so it needs no ``use_sim_time``, which would
subscribe ``/clock`` a second time for the node's clock.  With ``clock:=wall`` the
receive time is the middleware's wall-clock reception time.
``publish_time`` is the publisher's source time stamp (wall clock, as rosbag2's
send time stamp); the MCAP ``sequence`` is the publication sequence number.

Lost messages are reported: gaps in the publication sequence numbers of a topic
with one publisher, and the middleware's message-lost events.

The bag is closed (summary, indexes, metadata.yaml) by the ``/recorder/stop``
service (std_srvs/Trigger), on SIGINT or SIGTERM, and by :meth:`Recorder.close`
(idempotent; also called from ``destroy_node``).  Before closing, messages already
waiting in the subscriptions are taken and written.  A ``kill -9`` leaves a file
readable up to the last complete chunk (see :class:`slip_ros.bag.BagReader`).
"""
from __future__ import annotations

import argparse
import bisect
import contextlib
import importlib
import queue
import struct
import sys
import threading
import time
from pathlib import Path

import rclpy
from rcl_interfaces.msg import (IntegerRange, ParameterDescriptor, ParameterType,
                                SetParametersResult)
from rclpy.callback_groups import CallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import InvalidHandle
# the wait set rclpy.wait_for_message waits on: the intake waits on subscriptions alone
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args
from std_srvs.srv import Trigger

from slip_ros.bag import BagWriter, QosProfile
from slip_ros.bag.definitions import DefinitionError, first_field_type
from slip_ros.bag.writer import DEFAULT_CHUNK_SIZE
from slip_ros.nodes.common import spin_until, stop_on_signals
from slip_ros.topics import DEFAULT_RECORD_TOPICS, LATCHED_TOPICS, SERVICES, TOPICS

__all__ = ["Recorder", "main", "default_output", "bag_qos", "message_class"]

STOP_SERVICE = "/recorder/stop"
CLOCK_TOPIC = "/clock"
assert STOP_SERVICE in SERVICES
TIMESTAMPS = ("header", "receive")
COMPRESSION = ("zstd", "none")
_STAMPED_FIRST_FIELDS = ("std_msgs/msg/Header", "builtin_interfaces/msg/Time")
CLOCKS = ("sim", "wall")
_INFINITE_NS = 9223372036854775807
_BATCH = 2000  # messages taken per intake wake-up before the intake waits (and sees events) again
_ROUND = 16    # messages taken per topic in one round of a wake-up
_CDR_STAMP = {1: struct.Struct("<iI"), 0: struct.Struct(">iI")}  # by CDR encapsulation byte 1
_INTAKE_WAIT_NS = 20_000_000  # intake wait timeout: new subscriptions and stop seen this late
_CLOCK_HISTORY = 100_000  # /clock (reception time, sim time) pairs kept for receive times


def default_output() -> Path:
    """``./slip_YYYY_MM_DD-HH_MM_SS`` (local wall time), like ``ros2 bag record``'s default."""
    return Path.cwd() / time.strftime("slip_%Y_%m_%d-%H_%M_%S")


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


def _duration(d) -> tuple[int, int]:
    ns = int(d.nanoseconds)
    if ns < 0:
        ns = _INFINITE_NS
    return ns // 1_000_000_000, ns % 1_000_000_000


def bag_qos(profile: QoSProfile) -> QosProfile:
    """rclpy QoSProfile (e.g. a discovered publisher's) -> the profile rosbag2 stores."""
    return QosProfile(
        history=HistoryPolicy(profile.history).name.lower(),
        depth=int(profile.depth),
        reliability=ReliabilityPolicy(profile.reliability).name.lower(),
        durability=DurabilityPolicy(profile.durability).name.lower(),
        deadline=_duration(profile.deadline),
        lifespan=_duration(profile.lifespan),
        liveliness=LivelinessPolicy(profile.liveliness).name.lower(),
        liveliness_lease_duration=_duration(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


class _IntakeGroup(CallbackGroup):
    """Callback group of the recorded subscriptions: no executor waits on or takes them
    (the recorder's intake thread does)."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


def _not_spun(*_):
    """The callback of the recorded subscriptions, which no executor calls (_IntakeGroup)."""
    raise RuntimeError("the recorder's subscriptions are taken by its intake thread only")


class _Topic:
    """Book-keeping of one recorded topic."""

    def __init__(self, name: str, type_name: str, stamped: bool, record: bool = True):
        self.name = name
        self.type = type_name
        self.stamped = stamped
        self.record = record
        self.subscription = None
        self.event_handlers = []   # its QoS event handlers, waited on by the intake
        self.announced = False     # channel queued for the writer
        self.received = 0
        self.last_seq: int | None = None
        self.seq_gaps = 0          # messages missing from publication sequence numbers
        self.lost_events = 0       # middleware message-lost events
        self.unstamped = 0         # header mode: negative stamp, receive time used instead


class Recorder(Node):
    """Record topics into one bag (module docstring: QoS, time stamps, closing).

    Parameters (read-only after start): ``output`` (bag directory, created; default
    ``./slip_YYYY_MM_DD-HH_MM_SS``), ``topics`` (absolute names or ``["all"]``; default
    every topic of ``slip_ros.topics``), ``compression`` (zstd | none), ``chunk_size``
    (bytes, default 786432 as rosbag2), ``timestamp`` (header | receive), ``clock``
    (sim | wall: the clock of receive times) and ``discovery_period`` (s of wall time).
    """

    def __init__(self, **kwargs):
        super().__init__("recorder", **kwargs)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        ro = {"read_only": True}
        self.declare_parameter("output", "", ParameterDescriptor(
            description="bag directory to create (never overwritten); empty: "
                        "./slip_YYYY_MM_DD-HH_MM_SS", **ro))
        self.declare_parameter("topics", list(DEFAULT_RECORD_TOPICS), ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING_ARRAY,
            description='absolute topic names, or ["all"]: every topic as it appears', **ro))
        self.declare_parameter("compression", "zstd", ParameterDescriptor(
            description="MCAP chunk compression: zstd | none", **ro))
        self.declare_parameter("chunk_size", DEFAULT_CHUNK_SIZE, ParameterDescriptor(
            description="MCAP chunk size before compression, bytes", **ro,
            integer_range=[IntegerRange(from_value=1024, to_value=1 << 30, step=1)]))
        self.declare_parameter("timestamp", "header", ParameterDescriptor(
            description="log time: header (message stamp if it has one, else the receive "
                        "time) | receive (the receive time)", **ro))
        self.declare_parameter("clock", "sim", ParameterDescriptor(
            description="clock of receive times: sim (the last /clock received before the "
                        "message) | wall (the middleware's reception time)", **ro))
        self.declare_parameter("discovery_period", 0.5, ParameterDescriptor(
            description="graph polling period for topics not yet subscribed, s (wall time)",
            **ro))

        self._timestamp = self.get_parameter("timestamp").value
        topics = list(self.get_parameter("topics").value)
        self._all = topics == ["all"]
        output = self.get_parameter("output").value
        self.output = Path(output).expanduser() if output else default_output()

        self.stop_requested = threading.Event()
        self._topics: dict[str, _Topic] = {}
        self._sim_time = self.get_parameter("clock").value == "sim"
        self._clock_rx: list[int] = []   # reception times (wall ns) of /clock messages
        self._clock_sim: list[int] = []  # their values (sim ns)
        self._clock_topic: _Topic | None = None  # the subscription the /clock values come from
        self._clock_tracker = None
        self._pending: set[str] = set() if self._all else set(topics)
        self._resubscribe: set[str] = set()
        self._intake_lock = threading.RLock()  # one thread takes at a time (intake, close)
        self._batch: list[tuple] = []           # records taken, not yet queued for the writer
        self._closing = False
        self._summary = None
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._writer_error: BaseException | None = None
        self._dropped_after_error = 0
        self._written = 0

        self._writer = BagWriter(self.output,
                                 compression=self.get_parameter("compression").value,
                                 chunk_size=self.get_parameter("chunk_size").value)
        self._thread = threading.Thread(target=self._write_loop, name="recorder-writer",
                                        daemon=True)
        self._thread.start()
        self._intake_group = _IntakeGroup()
        self._intake_stop = threading.Event()
        self._intake_error: BaseException | None = None
        self._intake = threading.Thread(target=self._intake_loop, name="recorder-intake",
                                        daemon=True)

        for name in topics if not self._all else ():
            if name in TOPICS:
                self._subscribe(name, TOPICS[name])
        if self._sim_time and CLOCK_TOPIC not in self._topics:
            # /clock not recorded (yet): follow it anyway for the receive times
            self._clock_tracker = _Topic(CLOCK_TOPIC, TOPICS[CLOCK_TOPIC], True, record=False)
            self._clock_tracker.subscription = self.create_subscription(
                message_class(TOPICS[CLOCK_TOPIC]), CLOCK_TOPIC,
                _not_spun,
                QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1000,
                           reliability=ReliabilityPolicy.BEST_EFFORT), raw=True,
                callback_group=self._intake_group,
                event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
            self._clock_topic = self._clock_tracker
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._discovery = self.create_timer(self.get_parameter("discovery_period").value,
                                            self._discover, clock=self._steady)
        self._stop_service = self.create_service(Trigger, STOP_SERVICE, self._on_stop)
        self._intake.start()
        self.get_logger().info(
            f"recording {'all topics' if self._all else f'{len(topics)} topic(s)'} to "
            f"{self.output} (log time: {self._timestamp}, receive times on the "
            f"{self.get_parameter('clock').value} clock)")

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
                    if n != "all" and (not n.startswith("/") or n.endswith("/") or " " in n):
                        return SetParametersResult(
                            successful=False, reason=f"topics: {n!r} is not an absolute topic name")
                if len(set(names)) != len(names):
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
            latched = name in LATCHED_TOPICS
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
            topic = self._topics[name] = _Topic(name, type_name, stamped)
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

        subscription = self.create_subscription(
            cls, name, _not_spun, self._request_qos(name), raw=True,
            callback_group=self._intake_group,
            event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
        events = SubscriptionEventCallbacks(message_lost=on_lost, incompatible_qos=on_incompatible,
                                            use_default_callbacks=False)
        topic.event_handlers = events.create_event_handlers(self._intake_group,
                                                            subscription.handle, name)
        topic.subscription = subscription
        self._pending.discard(name)
        if name == CLOCK_TOPIC:
            self._clock_topic = topic
            if self._clock_tracker is not None:
                self._unsubscribe(self._clock_tracker)
                self._clock_tracker = None

    def _unsubscribe(self, topic: _Topic) -> None:
        for handler in topic.event_handlers:
            handler.destroy()
        topic.event_handlers = []
        subscription, topic.subscription = topic.subscription, None
        self.destroy_subscription(subscription)

    def _discover(self) -> None:
        for name in list(self._resubscribe):
            self._resubscribe.discard(name)
            if name in self._topics and not self._closing:
                self._subscribe(name, self._topics[name].type)
        if not (self._pending or self._all) or self._closing:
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

    # -- messages -----------------------------------------------------------------------
    @staticmethod
    def _stamp(data: bytes) -> int | None:
        """Header / Time stamp at CDR offset 4 (ns), None if negative or too short."""
        if len(data) < 12:
            return None
        # CDR encapsulation: 0x0001 little endian, 0x0000 big endian
        sec, nsec = _CDR_STAMP[data[1] & 1].unpack_from(data, 4)
        stamp = sec * 1_000_000_000 + nsec
        return stamp if stamp >= 0 else None

    def _receive_time(self, topic: _Topic, info: dict) -> int:
        """Simulation time when the middleware received the message (see module docstring)."""
        received = info.get("received_timestamp") or 0
        if not self._sim_time:
            return received or time.time_ns()
        clock = self._clock_topic
        if clock is None or not received:   # no reception stamp: the sim time known last
            return self._clock_sim[-1] if self._clock_sim else 0
        if topic is not clock:
            # every /clock message received before this one is already in the reader
            self._take(clock, None)  # (under the intake lock: intake loop, _drain)
        i = bisect.bisect_right(self._clock_rx, received)
        return self._clock_sim[i - 1] if i else 0

    def _intake_topics(self) -> list[_Topic]:
        topics = list(self._topics.values())
        if self._clock_tracker is not None:
            topics.append(self._clock_tracker)
        return topics

    def _intake_loop(self) -> None:
        """Wait on the recorded subscriptions (GIL released), take what is waiting, repeat."""
        context = self.context
        try:
            while not self._intake_stop.is_set() and context.ok():
                topics = [t for t in self._intake_topics() if t.subscription is not None]
                ready = []
                with contextlib.ExitStack() as held:
                    handles, handlers = [], []
                    for t in topics:
                        try:
                            held.enter_context(t.subscription.handle)
                            for handler in t.event_handlers:
                                held.enter_context(handler)
                        except InvalidHandle:      # destroyed meanwhile (re-subscribing)
                            continue
                        handles.append(t.subscription.handle)
                        handlers.extend(t.event_handlers)
                    held.enter_context(context.handle)
                    wait_set = _rclpy.WaitSet(len(handles), 0, 0, 0, 0, len(handlers),
                                              context.handle)
                    wait_set.clear_entities()
                    for handle in handles:
                        wait_set.add_subscription(handle)
                    for handler in handlers:
                        handler.add_to_wait_set(wait_set)
                    wait_set.wait(_INTAKE_WAIT_NS)
                    ready = [(h, h.take_data()) for h in handlers if h.is_ready(wait_set)]
                for handler, event in ready:
                    if event:
                        handler.callback(event)
                with self._intake_lock:
                    self._take_waiting(_BATCH)
                    self._flush()
        except Exception as exc:  # noqa: BLE001 - reported at close unless shutting down
            if context.ok() and not self._intake_stop.is_set():
                self._intake_error = exc
                self.get_logger().error(f"intake stopped: {exc!r}")

    def _stop_intake(self) -> None:
        self._intake_stop.set()
        if self._intake.is_alive() and self._intake is not threading.current_thread():
            self._intake.join(timeout=5.0)

    def _flush(self) -> None:
        """Queue the records taken so far for the writer (call with the intake lock held)."""
        if self._batch:
            batch, self._batch = self._batch, []
            self._queue.put(("msgs", batch))

    def _on_message(self, topic: _Topic, data: bytes, info: dict) -> None:
        """Book-keep one taken message and add its record to the batch (intake lock held)."""
        if self._closing:
            return
        if topic is self._clock_topic:
            value = self._stamp(data)
            received = info.get("received_timestamp") or 0
            if value is not None and received:
                if not self._clock_rx or received >= self._clock_rx[-1]:
                    self._clock_rx.append(received)
                    self._clock_sim.append(value)
                else:  # two subscriptions overlapped while switching: keep the order
                    i = bisect.bisect_right(self._clock_rx, received)
                    self._clock_rx.insert(i, received)
                    self._clock_sim.insert(i, value)
                if len(self._clock_rx) > _CLOCK_HISTORY:
                    del self._clock_rx[:_CLOCK_HISTORY // 2]
                    del self._clock_sim[:_CLOCK_HISTORY // 2]
            if not topic.record:
                return
        log_time = None
        if self._timestamp == "header" and topic.stamped:
            log_time = self._stamp(data)
            if log_time is None:
                topic.unstamped += 1
        if log_time is None:
            log_time = self._receive_time(topic, info)
        seq = info.get("publication_sequence_number") or 0
        publish_time = info.get("source_timestamp") or log_time
        if not topic.announced:
            infos = self.get_publishers_info_by_topic(topic.name)
            offers = tuple(bag_qos(i.qos_profile) for i in infos)
            hashes = {str(i.topic_type_hash) for i in infos}
            type_hash = hashes.pop() if len(hashes) == 1 else None
            self._flush()  # the channel before its first message
            self._queue.put(("topic", topic.name, topic.type, offers, type_hash))
            topic.announced = True
        topic.received += 1
        self._batch.append((topic.name, data, log_time, publish_time, seq))
        if seq:
            if topic.last_seq is not None and seq > topic.last_seq + 1 and \
                    topic.subscription.get_publisher_count() == 1:
                topic.seq_gaps += seq - topic.last_seq - 1
                self.get_logger().warning(f"{topic.name}: {seq - topic.last_seq - 1} message(s) "
                                          f"missing before publication #{seq}")
            topic.last_seq = seq

    def _write_loop(self) -> None:
        writer = self._writer
        while True:
            item = self._queue.get()
            if item is None:
                return
            batch = item[1] if item[0] == "msgs" else ()
            if self._writer_error is not None:
                self._dropped_after_error += len(batch)
                continue
            try:
                if item[0] == "msgs":
                    writer.write_many(batch)
                    self._written += len(batch)
                else:
                    _, name, type_name, offers, type_hash = item
                    writer.add_topic(name, type_name, offers, topic_type_hash=type_hash)
            except Exception as exc:  # disk full, bad type...: stop writing, report at close
                self._writer_error = exc
                if batch:
                    written = sum(writer.message_counts.values()) - self._written
                    self._dropped_after_error += len(batch) - written

    def _take(self, topic: _Topic, limit: int | None) -> int:
        """Take up to ``limit`` (None: all) messages waiting in a topic's subscription
        into the batch (intake lock held)."""
        sub = topic.subscription
        taken = 0
        if sub is None:
            return 0
        try:
            with sub.handle:
                while limit is None or taken < limit:
                    got = sub.handle.take_message(sub.msg_type, sub.raw)
                    if got is None:
                        break
                    self._on_message(topic, got[0], got[1])
                    taken += 1
        except Exception as exc:  # context already shut down, handle destroyed
            self.get_logger().debug(f"{topic.name}: cannot take messages ({exc})")
        return taken

    def _take_waiting(self, budget: int) -> int:
        """Take up to ``budget`` messages waiting in all subscriptions, topic by topic in
        rounds of ``_ROUND`` (messages arrive spread over the topics: one wake-up serves
        the whole burst, roughly in arrival order)."""
        taken = 0
        while taken < budget:
            topics = self._intake_topics()
            got = sum(self._take(t, _ROUND) for t in topics)
            if not got:
                break
            taken += got
        return taken

    def _drain(self) -> int:
        """Take and queue every message already waiting in the subscriptions."""
        with self._intake_lock:
            taken = sum(self._take(topic, None) for topic in list(self._topics.values()))
            self._flush()
        return taken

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
        if not self._closing:
            self._stop_intake()
            with self._intake_lock:
                drained = self._drain()
                self._closing = True
                self._queue.put(None)
            if drained:
                self.get_logger().info(f"took {drained} waiting message(s) before closing")
        self._thread.join()
        self._summary = self._writer.close()
        self._report()
        return self._summary

    def _report(self) -> None:
        s = self._summary
        log = self.get_logger()
        log.info(f"closed bag {s.path}: {s.message_count} messages on "
                 f"{len(s.message_counts)} topic(s), {s.duration_ns * 1e-9:.3f} s of log time")
        for t in self._topics.values():
            written = s.message_counts.get(t.name, 0)
            lost = t.seq_gaps + t.lost_events
            if lost or written != t.received:
                log.warning(f"{t.name}: received {t.received}, written {written}, "
                            f"lost in transport {lost}")
            if t.unstamped:
                log.warning(f"{t.name}: {t.unstamped} message(s) with negative header stamp "
                            "logged at their receive time")
        silent = sorted(set(self._pending) | {t.name for t in self._topics.values()
                                               if not t.received})
        if silent:
            log.warning(f"no messages received on {', '.join(silent)}")
        if self._intake_error is not None:
            log.error(f"the intake thread failed ({self._intake_error!r}); messages waiting "
                      "in the subscriptions were taken at close")
        if self._writer_error is not None:
            log.error(f"writing failed: {self._writer_error}; {self._dropped_after_error} "
                      "message(s) not written")

    @property
    def writer_error(self) -> BaseException | None:
        """The exception that stopped writing (disk full, ...), None if all went well."""
        return self._writer_error

    @property
    def lost_counts(self) -> dict[str, int]:
        """Per topic: messages known lost in transport (sequence gaps + message-lost events)."""
        return {t.name: t.seq_gaps + t.lost_events for t in self._topics.values()}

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
        response.success = self._writer_error is None
        response.message = (f"closed {s.path}: {s.message_count} messages on "
                            f"{len(s.message_counts)} topic(s)")
        if self._writer_error is not None:
            response.message += f"; writing failed: {self._writer_error}"
        self.stop_requested.set()
        return response

    def destroy_node(self):
        try:
            self.close()
        finally:
            # the event handlers are not the node's waitables (the intake waits on them):
            # destroy them here, or they keep their subscriptions' readers alive, matched
            # and never acknowledging, until the context ends
            for topic in self._intake_topics():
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
    parser.add_argument("--clock", choices=CLOCKS, help="clock of receive times (default sim)")
    ns = parser.parse_args(argv)
    overrides = []
    for name, value in (("output", ns.output), ("topics", ns.topics),
                        ("compression", ns.compression), ("chunk_size", ns.chunk_size),
                        ("timestamp", ns.timestamp), ("clock", ns.clock)):
        if value is not None:
            overrides.append(Parameter(name, value=value))
    return ns, overrides


def main(args=None, prog=None) -> int:
    argv = list(sys.argv if args is None else [prog or "recorder", *args])
    _, overrides = _parse(remove_ros_args(argv)[1:], prog)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        try:
            node = Recorder(parameter_overrides=overrides)
        except Exception as exc:  # invalid parameter, existing output, ...
            print(f"{prog or 'recorder'}: error: {exc}", file=sys.stderr)
            return 2

        stop_on_signals(node.stop_requested)
        spin_until(node, node.stop_requested.is_set)
        node.close()
        return 0 if node.writer_error is None else 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
