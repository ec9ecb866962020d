"""QoS profiles as rosbag2 Jazzy stores them (``offered_qos_profiles``), without rclpy.

rosbag2 records, per topic, the QoS profiles the publishers offered.  Metadata
version 9 (Jazzy) writes the policies as lower-case rmw names (``keep_last``,
``reliable``, ``transient_local``, ``automatic``, ``unknown`` for a policy the
middleware does not report) and durations as ``{sec, nsec}``; an infinite duration
is ``RMW_DURATION_INFINITE`` = 9223372036 s 854775807 ns.  In the MCAP channel
metadata the same list is one YAML string (``YAML::Dump`` of the sequence); in
metadata.yaml it is the YAML sequence itself.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping

import yaml

__all__ = [
    "QosProfile",
    "INFINITE",
    "UNSPECIFIED",
    "qos_to_yaml",
    "qos_from_yaml",
    "HISTORY",
    "RELIABILITY",
    "DURABILITY",
    "LIVELINESS",
]

#: RMW_DURATION_INFINITE as (sec, nsec)
INFINITE = (9223372036, 854775807)
#: RMW_DURATION_UNSPECIFIED / DEFAULT as (sec, nsec)
UNSPECIFIED = (0, 0)

HISTORY = ("system_default", "keep_last", "keep_all", "unknown")
RELIABILITY = ("system_default", "reliable", "best_effort", "unknown", "best_available")
DURABILITY = ("system_default", "transient_local", "volatile", "unknown", "best_available")
LIVELINESS = (
    "system_default",
    "automatic",
    "manual_by_node",
    "manual_by_topic",
    "unknown",
    "best_available",
)
# rmw enum values (rosbag2 metadata <= 8 stored these integers)
_ENUMS = {
    "history": HISTORY,
    "reliability": RELIABILITY,
    "durability": DURABILITY,
    "liveliness": LIVELINESS,
}


def _duration(value: Any, what: str) -> tuple[int, int]:
    if isinstance(value, Mapping):
        sec, nsec = int(value["sec"]), int(value["nsec"])
    else:
        sec, nsec = (int(v) for v in value)
    if sec < 0 or not 0 <= nsec:
        raise ValueError(f"QoS {what} must be a non-negative duration, got sec={sec} nsec={nsec}")
    return sec, nsec


@dataclass(frozen=True)
class QosProfile:
    """One QoS profile; policy names as in rosbag2 v9 metadata, durations (sec, nsec).

    ``depth`` is only meaningful for ``keep_last``; discovered (offered) profiles
    report history ``unknown`` and depth 0, which is what rosbag2 then stores.
    """

    history: str = "keep_last"
    depth: int = 10
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline: tuple[int, int] = field(default=INFINITE)
    lifespan: tuple[int, int] = field(default=INFINITE)
    liveliness: str = "automatic"
    liveliness_lease_duration: tuple[int, int] = field(default=INFINITE)
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self):
        for name, allowed in _ENUMS.items():
            value = getattr(self, name)
            if value not in allowed:
                raise ValueError(f"QoS {name} {value!r} is not one of {allowed}")
        if not isinstance(self.depth, int) or self.depth < 0:
            raise ValueError(f"QoS depth must be an integer >= 0, got {self.depth!r}")
        for name in ("deadline", "lifespan", "liveliness_lease_duration"):
            object.__setattr__(self, name, _duration(getattr(self, name), name))

    def to_dict(self) -> dict:
        """The mapping rosbag2 v9 writes (key order as rosbag2)."""

        def dur(d):
            return {"sec": d[0], "nsec": d[1]}

        return {
            "history": self.history,
            "depth": self.depth,
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": dur(self.deadline),
            "lifespan": dur(self.lifespan),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": dur(self.liveliness_lease_duration),
            "avoid_ros_namespace_conventions": self.avoid_ros_namespace_conventions,
        }

    @classmethod
    def from_dict(cls, d: Mapping) -> "QosProfile":
        """Parse a v9 (names) or older (rmw integers) profile mapping."""

        def policy(name):
            value = d[name]
            if isinstance(value, bool):
                raise ValueError(f"QoS {name} {value!r} is not a policy")
            if isinstance(value, int):
                allowed = _ENUMS[name]
                if not 0 <= value < len(allowed):
                    raise ValueError(f"QoS {name} value {value} is not an rmw policy")
                return allowed[value]
            return str(value).lower()

        try:
            return cls(
                history=policy("history"),
                depth=int(d["depth"]),
                reliability=policy("reliability"),
                durability=policy("durability"),
                deadline=d["deadline"],
                lifespan=d["lifespan"],
                liveliness=policy("liveliness"),
                liveliness_lease_duration=d["liveliness_lease_duration"],
                avoid_ros_namespace_conventions=bool(d["avoid_ros_namespace_conventions"]),
            )
        except KeyError as exc:
            raise ValueError(f"QoS profile lacks {exc.args[0]!r}: {dict(d)!r}") from None


def qos_to_yaml(profiles: Iterable[QosProfile]) -> str:
    """The channel-metadata string rosbag2 writes (``YAML::Dump`` layout, no final newline)."""
    from .metadata import dump_yaml

    items = [p.to_dict() for p in profiles]
    if not items:
        return "[]"
    return dump_yaml(items).rstrip("\n")


def qos_from_yaml(text: str | list | None) -> list[QosProfile]:
    """Parse ``offered_qos_profiles`` (YAML string or already-parsed list; '' -> [])."""
    if text is None or text == "":
        return []
    items = yaml.safe_load(text) if isinstance(text, str) else text
    if items is None:
        return []
    if not isinstance(items, list):
        raise ValueError(f"offered_qos_profiles is not a list: {text!r}")
    return [QosProfile.from_dict(item) for item in items]
