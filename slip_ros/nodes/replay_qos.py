"""The QoS the replay offers each topic: as its publishers offered it when recorded.

From the bag's ``offered_qos_profiles`` of the topic: reliability, durability
(transient-local where it was), deadline, lifespan, liveliness.  History is KEEP_LAST
with the recorded depth for transient-local topics (1 when the middleware did not report
it) and at least 1000 for volatile ones, so bursts of messages with the same time stamp
are not overwritten before they are sent.  Mixed offers fall back to reliable volatile (with
a warning), like ``ros2 bag play``.
"""

from __future__ import annotations

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from slip_ros.bag import QosProfile
from slip_ros.bag.qos import INFINITE, UNSPECIFIED
from slip_ros.topics import LATCHED_TOPICS, base_name

__all__ = ["publisher_qos", "can_match"]

_MIN_VOLATILE_DEPTH = 1000


def _rclpy_duration(d: tuple[int, int]) -> Duration | None:
    if d in (INFINITE, UNSPECIFIED):
        return None  # leave the rmw default (infinite)
    return Duration(seconds=d[0], nanoseconds=d[1])


def publisher_qos(topic: str, offers: tuple[QosProfile, ...]) -> tuple[QoSProfile, str | None]:
    """QoS to republish ``topic`` with, from the profiles recorded for it.

    Returns (profile, warning or None)."""
    warning = None
    if not offers:
        latched = base_name(topic) in LATCHED_TOPICS
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=1 if latched else _MIN_VOLATILE_DEPTH,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        ), None
    ref = offers[0]
    same = all(
        (o.reliability, o.durability, o.deadline, o.liveliness, o.liveliness_lease_duration)
        == (
            ref.reliability,
            ref.durability,
            ref.deadline,
            ref.liveliness,
            ref.liveliness_lease_duration,
        )
        for o in offers
    )
    if not same:
        warning = f"{topic}: recorded publishers offered different QoS; replaying reliable volatile"
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=_MIN_VOLATILE_DEPTH,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.VOLATILE,
        ), warning
    latched = ref.durability == "transient_local"
    depth = max((o.depth for o in offers if o.history == "keep_last"), default=0)
    if latched:
        depth = depth or 1
    else:
        depth = max(depth, _MIN_VOLATILE_DEPTH)
    reliability = {"best_effort": ReliabilityPolicy.BEST_EFFORT}.get(
        ref.reliability, ReliabilityPolicy.RELIABLE
    )
    kwargs = {}
    for name in ("deadline", "lifespan", "liveliness_lease_duration"):
        value = _rclpy_duration(getattr(ref, name))
        if value is not None:
            kwargs[name] = value
    if ref.liveliness == "manual_by_topic":
        kwargs["liveliness"] = LivelinessPolicy.MANUAL_BY_TOPIC
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=reliability,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        **kwargs,
    ), warning


def can_match(offered: QoSProfile, requested: QoSProfile) -> bool:
    """Whether a subscription requesting ``requested`` can match a publisher offering
    ``offered``, by reliability and durability (a subscription that cannot match on its
    deadline or liveliness is waited for until the discovery timeout)."""
    if (
        requested.reliability == ReliabilityPolicy.RELIABLE
        and offered.reliability == ReliabilityPolicy.BEST_EFFORT
    ):
        return False
    return not (
        requested.durability == DurabilityPolicy.TRANSIENT_LOCAL
        and offered.durability == DurabilityPolicy.VOLATILE
    )
