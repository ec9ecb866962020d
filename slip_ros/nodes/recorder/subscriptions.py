"""The recorder's subscriptions: serialized, with QoS that loses nothing, taken by the
intake; found in the graph by the discovery timer, re-subscribed when a publisher's QoS
is incompatible, and the ``/clock`` tracker while ``/clock`` is not recorded."""

from __future__ import annotations

from typing import Iterable

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from slip_ros.bag.definitions import DefinitionError
from slip_ros.topics import LATCHED_TOPICS, TOPICS, base_name

from .clock import ClockSource
from .intake import IntakeGroup, not_spun
from .topics import RecordedTopic, TopicSelection, has_stamp, message_class

__all__ = ["Subscriptions", "request_qos", "CLOCK_TOPIC"]

CLOCK_TOPIC = "/clock"


def request_qos(name: str, offers: Iterable[QoSProfile]) -> tuple[QoSProfile, bool]:
    """The QoS to subscribe ``name`` with, given its publishers' ``offers``: reliable
    KEEP_ALL, transient-local for a latched topic (every publisher offers it, or none is
    known and the topic is one of ``LATCHED_TOPICS``); best effort / volatile only if a
    publisher needs it.  Returns (profile, whether best effort was forced)."""
    offers = list(offers)
    reliability = ReliabilityPolicy.RELIABLE
    best_effort = any(o.reliability == ReliabilityPolicy.BEST_EFFORT for o in offers)
    if best_effort:
        reliability = ReliabilityPolicy.BEST_EFFORT
    if offers:
        latched = all(o.durability == DurabilityPolicy.TRANSIENT_LOCAL for o in offers)
    else:
        latched = base_name(name) in LATCHED_TOPICS
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL,
        depth=1000,
        reliability=reliability,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    ), best_effort


class Subscriptions:
    """The recorded topics' subscriptions on ``node``.

    ``selection``: which topics to record; ``clock``: the recording clock, told when the
    recorded ``/clock`` is subscribed; ``group``: the callback group no executor spins
    (the intake takes the messages).  ``topics`` (name -> RecordedTopic) holds every
    topic subscribed so far, for the intake and the report.
    """

    def __init__(self, node, selection: TopicSelection, clock: ClockSource, group: IntakeGroup):
        self.node = node
        self.selection = selection
        self.clock = clock
        self.group = group
        self.log = node.get_logger()
        self.topics: dict[str, RecordedTopic] = {}
        self._resubscribe: set[str] = set()

    def start(self) -> None:
        """Subscribe the named topics of known types, and the /clock tracker if needed."""
        for name, type_name in self.selection.known():
            self.subscribe(name, type_name)
        if self.clock.wants_tracker(self.topics):
            # /clock not recorded (yet): follow it anyway for the receive times
            tracker = RecordedTopic(self.clock.name, TOPICS[CLOCK_TOPIC], True, record=False)
            tracker.subscription = self.node.create_subscription(
                message_class(TOPICS[CLOCK_TOPIC]),
                self.clock.name,
                not_spun,
                QoSProfile(
                    history=HistoryPolicy.KEEP_ALL,
                    depth=1000,
                    reliability=ReliabilityPolicy.BEST_EFFORT,
                ),
                raw=True,
                callback_group=self.group,
                event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False),
            )
            self.clock.track(tracker)

    def subscribe(self, name: str, type_name: str) -> None:
        """Subscribe ``name`` (again, if it was: the QoS adapted to the publishers now)."""
        try:
            cls = message_class(type_name)
            stamped = has_stamp(type_name)
        except (ImportError, ValueError, DefinitionError) as exc:
            self.log.error(f"cannot record {name}: {exc}")
            self.selection.settled(name)
            return
        topic = self.topics.get(name)
        if topic is None:
            topic = self.topics[name] = RecordedTopic(name, type_name, stamped)
        elif topic.subscription is not None:
            self.unsubscribe(topic)

        def on_lost(event, _topic=topic):
            _topic.lost_events += event.total_count_change
            self.log.warning(
                f"{_topic.name}: middleware lost {event.total_count_change} message(s)"
            )

        def on_incompatible(event, _name=name):
            self.log.warning(
                f"{_name}: publisher QoS incompatible with the recorder "
                f"(policy {event.last_policy_kind}); re-subscribing"
            )
            self._resubscribe.add(_name)

        offers = [i.qos_profile for i in self.node.get_publishers_info_by_topic(name)]
        qos, best_effort = request_qos(name, offers)
        if best_effort:
            self.log.warning(
                f"{name}: a publisher is best effort; recording best effort, messages can be lost"
            )
        subscription = self.node.create_subscription(
            cls,
            name,
            not_spun,
            qos,
            raw=True,
            callback_group=self.group,
            event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False),
        )
        events = SubscriptionEventCallbacks(
            message_lost=on_lost, incompatible_qos=on_incompatible, use_default_callbacks=False
        )
        topic.event_handlers = events.create_event_handlers(self.group, subscription.handle, name)
        topic.latched = qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
        topic.subscription = subscription
        self.selection.settled(name)
        if name == self.clock.name:
            tracker = self.clock.follow(topic)
            if tracker is not None:
                self.unsubscribe(tracker)

    def unsubscribe(self, topic: RecordedTopic) -> None:
        """Destroy a topic's event handlers and subscription."""
        for handler in topic.event_handlers:
            handler.destroy()
        topic.event_handlers = []
        subscription, topic.subscription = topic.subscription, None
        self.node.destroy_subscription(subscription)

    def discover(self) -> None:
        """Re-subscribe the topics a publisher was incompatible with; subscribe the topics
        to record that appeared in the graph."""
        for name in list(self._resubscribe):
            self._resubscribe.discard(name)
            if name in self.topics:
                self.subscribe(name, self.topics[name].type)
        if not self.selection.looking:
            return
        graph = self.node.get_topic_names_and_types()
        for name, type_name, why in self.selection.choose(graph, self.topics):
            if why is not None:
                self.log.error(f"cannot record {name}: {why}")
                continue
            self.subscribe(name, type_name)
            self.log.info(f"recording {name} ({type_name})")

    def note_publishers(self) -> None:
        """Keep, per subscribed topic, the most publishers of other nodes matched at once
        (``RecordedTopic.publishers_seen``; the recorder's own /diagnostics publisher
        left out): whether a topic with nothing recorded had anyone to send it."""
        own: dict[str, int] = {}
        for publisher in self.node.publishers:
            own[publisher.topic_name] = own.get(publisher.topic_name, 0) + 1
        for topic in list(self.topics.values()):
            subscription = topic.subscription
            if subscription is None:
                continue
            try:
                count = subscription.get_publisher_count() - own.get(topic.name, 0)
            except Exception:  # noqa: BLE001 - destroyed meanwhile (re-subscribing, closing)
                continue
            topic.publishers_seen = max(topic.publishers_seen, count)

    def destroy_event_handlers(self) -> None:
        """Destroy every topic's QoS event handlers (the tracker's too): they are not the
        node's waitables, and would keep their subscriptions' readers alive, matched and
        never acknowledging, until the context ends."""
        topics = list(self.topics.values())
        if self.clock.tracker is not None:
            topics.append(self.clock.tracker)
        for topic in topics:
            for handler in topic.event_handlers:
                handler.destroy()
            topic.event_handlers = []
