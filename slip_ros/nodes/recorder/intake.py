"""The recorder's intake: a thread that waits on the recorded subscriptions, takes every
message waiting in them and turns it into a bag record.

No executor spins the recorded subscriptions (an rclpy executor rebuilds its wait set
over every entity of the node, QoS event handlers included, at each wake-up, which
costs as much as dozens of takes): the intake thread waits on them and their QoS events
alone (an event waited on apart from its subscription's data keeps Fast DDS's wait from
blocking), takes what is waiting topic by topic in rounds, and queues the batch for the
writer thread.

Per message: the log time (its own stamp, or the :class:`~.clock.LogClock`'s receive or
publication time; messages arriving before the first ``/clock`` are held back until
it comes; a stamp of 0 on a topic of :data:`~.topics.ZERO_STAMP_TOPICS`, where 0 means
"no time":
the receive time, as for a message without a stamp), the publication sequence number,
and the losses it reveals.  Losses on a
topic with one publisher: a gap in the sequence numbers (lost in transport), and the
sequence numbers before the first message received from a publisher (published before
the recorder matched it: a publisher started before the recorder, or a sim restarted
while recording, whose numbers start at 1 again).  rclpy's message info does not say
which publisher sent a message, so neither is counted while a topic has several.
The history a latched topic's publisher keeps is its last message only; the ones it
replaced before the recorder matched are not losses.
"""

from __future__ import annotations

import contextlib
import struct
import threading
from typing import Callable

from rclpy.callback_groups import CallbackGroup
from rclpy.exceptions import InvalidHandle

# the wait set rclpy.wait_for_message waits on: the intake waits on subscriptions alone
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from slip_ros.bag import QosProfile

from .clock import ClockSource
from .topics import RecordedTopic
from .writer import WriterThread

__all__ = ["IntakeGroup", "not_spun", "Intake", "stamp_of", "bag_qos"]

_BATCH = 2000  # messages taken per intake wake-up before the intake waits (and sees events) again
_ROUND = 16  # messages taken per topic in one round of a wake-up
_CDR_STAMP = {1: struct.Struct("<iI"), 0: struct.Struct(">iI")}  # by CDR encapsulation byte 1
_WAIT_NS = 20_000_000  # wait timeout: new subscriptions and stop seen this late
_INFINITE_NS = 9223372036854775807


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
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


class IntakeGroup(CallbackGroup):
    """Callback group of the recorded subscriptions: no executor waits on or takes them
    (the intake thread does)."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


def not_spun(*_):
    """The callback of the recorded subscriptions, which no executor calls (IntakeGroup)."""
    raise RuntimeError("the recorder's subscriptions are taken by its intake thread only")


def stamp_of(data: bytes) -> int | None:
    """Header / Time stamp at CDR offset 4 (ns), None if negative or too short."""
    if len(data) < 12:
        return None
    # CDR encapsulation: 0x0001 little endian, 0x0000 big endian
    sec, nsec = _CDR_STAMP[data[1] & 1].unpack_from(data, 4)
    stamp = sec * 1_000_000_000 + nsec
    return stamp if stamp >= 0 else None


class Intake:
    """Takes the recorded subscriptions' messages in a thread (module docstring).

    ``context``: the rclpy context of the subscriptions (the thread ends with it);
    ``logger``: where its errors go; ``topics`` (name -> RecordedTopic): the recorded
    topics, read as they are subscribed; ``clock``: the recording clock and the topic
    that feeds it (its tracker is taken as well); ``writer``: where the records go;
    ``header_stamps``: log stamped messages at their stamp; ``publishers_info(name)``:
    the publishers of a topic (their QoS and type hash go to the bag with its channel).
    ``on_loss(topic, kind, count, seq)`` (kind "gap" or "start"),
    ``on_clock_back(topic, from_ns, to_ns)`` and ``on_first_clock()`` are called with
    the lock held.
    """

    def __init__(
        self,
        context,
        logger,
        topics: dict[str, RecordedTopic],
        clock: ClockSource,
        writer: WriterThread,
        header_stamps: bool,
        publishers_info: Callable[[str], list],
        on_loss: Callable,
        on_clock_back: Callable,
        on_first_clock: Callable,
    ):
        self.context = context
        self.logger = logger
        self.topics = topics
        self.source = clock
        self.clock = clock.log_clock
        self.writer = writer
        self.header_stamps = header_stamps
        self.publishers_info = publishers_info
        self.on_loss = on_loss
        self.on_clock_back = on_clock_back
        self.on_first_clock = on_first_clock
        self.lock = threading.RLock()  # one thread takes at a time (intake, close)
        self.closing = False
        self.error: BaseException | None = None
        self._batch: list[tuple] = []  # records taken, not yet queued for the writer
        self._held: list[tuple] = []  # (record, latched, source, received) before any /clock
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="recorder-intake", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)

    def all_topics(self) -> list[RecordedTopic]:
        topics = list(self.topics.values())
        if self.source.tracker is not None:
            topics.append(self.source.tracker)
        return topics

    @property
    def held(self) -> int:
        """Messages held back for want of a sim time (no /clock received yet)."""
        return len(self._held)

    # -- the thread ---------------------------------------------------------------------
    def _loop(self) -> None:
        """Wait on the recorded subscriptions (GIL released), take what is waiting, repeat."""
        context = self.context
        try:
            while not self._stop.is_set() and context.ok():
                topics = [t for t in self.all_topics() if t.subscription is not None]
                ready = []
                with contextlib.ExitStack() as held:
                    handles, handlers = [], []
                    for t in topics:
                        try:
                            held.enter_context(t.subscription.handle)
                            for handler in t.event_handlers:
                                held.enter_context(handler)
                        except InvalidHandle:  # destroyed meanwhile (re-subscribing)
                            continue
                        handles.append(t.subscription.handle)
                        handlers.extend(t.event_handlers)
                    held.enter_context(context.handle)
                    wait_set = _rclpy.WaitSet(
                        len(handles), 0, 0, 0, 0, len(handlers), context.handle
                    )
                    wait_set.clear_entities()
                    for handle in handles:
                        wait_set.add_subscription(handle)
                    for handler in handlers:
                        handler.add_to_wait_set(wait_set)
                    wait_set.wait(_WAIT_NS)
                    ready = [(h, h.take_data()) for h in handlers if h.is_ready(wait_set)]
                for handler, event in ready:
                    if event:
                        handler.callback(event)
                with self.lock:
                    self._take_waiting(_BATCH)
                    self.flush()
        except Exception as exc:  # noqa: BLE001 - reported at close unless shutting down
            if context.ok() and not self._stop.is_set():
                self.error = exc
                self.logger.error(f"intake stopped: {exc!r}")

    # -- takes --------------------------------------------------------------------------
    def flush(self) -> None:
        """Queue the records taken so far for the writer (lock held)."""
        if self._batch:
            batch, self._batch = self._batch, []
            self.writer.put_messages(batch)

    def take(self, topic: RecordedTopic, limit: int | None) -> int:
        """Take up to ``limit`` (None: all) messages waiting in a topic's subscription
        into the batch (lock held)."""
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
            self.logger.debug(f"{topic.name}: cannot take messages ({exc})")
        return taken

    def _take_waiting(self, budget: int) -> int:
        """Take up to ``budget`` messages waiting in all subscriptions, topic by topic in
        rounds of ``_ROUND`` (messages arrive spread over the topics: one wake-up serves
        the whole burst, roughly in arrival order)."""
        taken = 0
        while taken < budget:
            got = sum(self.take(t, _ROUND) for t in self.all_topics())
            if not got:
                break
            taken += got
        return taken

    def drain(self) -> int:
        """Stop the thread; take and queue every message already waiting; from then on
        nothing more is taken.  Messages still held for want of a /clock are logged at
        time 0.  Returns (messages taken, messages logged at 0)."""
        self.stop()
        with self.lock:
            taken = sum(self.take(topic, None) for topic in list(self.topics.values()))
            at_zero = len(self._held)
            for record, *_ in self._held:
                record[2] = 0
                self._batch.append(tuple(record))
            self._held = []
            self.flush()
            self.closing = True
        return taken, at_zero

    # -- one message --------------------------------------------------------------------
    def _on_message(self, topic: RecordedTopic, data: bytes, info: dict) -> None:
        """Book-keep one taken message and add its record to the batch (lock held)."""
        if self.closing:
            return
        received = info.get("received_timestamp") or 0
        source = info.get("source_timestamp") or 0
        if self.source.feeds(topic):
            value = stamp_of(data)
            if value is not None:
                first = self.clock.first is None
                back = self.clock.on_clock(value, received, source, topic.last_clock)
                topic.last_clock = value
                if first:
                    self.on_first_clock()
                if back is not None:
                    self.on_clock_back(topic, *back)
                if self._held:
                    self._release_held()
            if not topic.record:
                return
        log_time = None
        if self.header_stamps and topic.stamped:
            log_time = stamp_of(data)
            if log_time is None:
                topic.unstamped += 1
            elif log_time == 0 and topic.zero_is_unset:
                log_time = None  # the receive time below
        if log_time is None:
            if topic.latched:
                log_time = self.clock.publication_time(source, received)
            else:
                feed = self.source.topic
                if topic is not feed and feed is not None and received:
                    # every /clock message received before this one is already in the reader
                    self.take(feed, None)
                log_time = self.clock.receive_time(received)
        seq = info.get("publication_sequence_number") or 0
        if not topic.announced:
            infos = self.publishers_info(topic.name)
            offers = tuple(bag_qos(i.qos_profile) for i in infos)
            hashes = {str(i.topic_type_hash) for i in infos}
            type_hash = hashes.pop() if len(hashes) == 1 else None
            self.flush()  # the channel before its first message
            self.writer.put_topic(topic.name, topic.type, offers, type_hash)
            topic.announced = True
        topic.received += 1
        if log_time is None:  # no sim time known yet: held until the first /clock
            self._held.append(
                ([topic.name, data, None, source, seq], topic.latched, source, received)
            )
        else:
            self._batch.append((topic.name, data, log_time, source or log_time, seq))
        if seq:
            self._count_sequence(topic, seq)

    def _release_held(self) -> None:
        """The first /clock came: log what was held back at the sim time it now has."""
        for record, latched, source, received in self._held:
            t = (
                self.clock.publication_time(source, received)
                if latched
                else self.clock.receive_time(received)
            )
            record[2] = t
            record[3] = source or t
            self._batch.append(tuple(record))
        self._held = []

    def _count_sequence(self, topic: RecordedTopic, seq: int) -> None:
        last, topic.last_seq = topic.last_seq, seq
        if last is not None and seq == last + 1:
            return
        if last is None or seq <= last:  # the first message of a publisher
            if seq == 1 or topic.latched:
                return
            kind, count = "start", seq - 1
        else:
            kind, count = "gap", seq - last - 1
        if topic.subscription.get_publisher_count() != 1:
            return  # which publisher sent it is not known
        if kind == "start":
            topic.missed_at_start += count
        else:
            topic.seq_gaps += count
        self.on_loss(topic, kind, count, seq)
