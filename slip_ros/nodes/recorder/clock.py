"""The recorder's clock of log times: what time a message without a stamp of its own is
logged at, and which subscription feeds it.  No ROS here (the recorder's intake feeds it
the ``/clock`` messages it takes).

``clock:=sim`` (default).  The recording clock is the simulation's: every ``/clock``
message taken is kept as (middleware reception time, publisher's source time, sim time).

- *Receive time* of a message (one without a stamp of its own, or a /sim/push stamped 0:
  "at the next flight", see :data:`.topics.ZERO_STAMP_TOPICS`): the sim time of
  the last ``/clock`` received before it
  (reception time stamps compared, so the order of takes does not matter); a message
  received before the first ``/clock`` is logged at the first ``/clock``'s time.
- *Publication time* of a latched (transient-local) message: the sim time of the last
  ``/clock`` published before it (source time stamps compared).  A latched message is
  in force from its publication, and one published before the recorder matched its
  publisher arrives late, from the publisher's history: by its reception it would be
  logged strides after the strides it applies to.  One published before the first
  ``/clock`` the recorder received (before the sim started, or before the recorder
  did) is logged at that first ``/clock``'s time.

Before the first ``/clock`` no sim time is known: :meth:`LogClock.receive_time` and
:meth:`LogClock.publication_time` return None, and the recorder holds such messages
back until the first ``/clock`` arrives (so ``starting_time`` in metadata.yaml is a
sim time of the run, never 0 for a recorder started mid-run).

A ``/clock`` going backwards (a sim restarted during the recording) is reported by
:meth:`LogClock.on_clock`; log times stay those of each run (monotonic within a run).

``clock:=wall``.  Receive time = the middleware's wall-clock reception time;
publication time of a latched message = its source time stamp, but not before the
recorder started (a message published before that is logged at the recorder's start).

Source time stamps are the publishers' wall clocks: comparing them with each other is
exact on one host and off by the clock skew across hosts.
"""

from __future__ import annotations

import bisect
import time

__all__ = ["LogClock", "ClockSource", "CLOCK_HISTORY"]

#: /clock messages kept for the look-ups (the oldest half is dropped past this)
CLOCK_HISTORY = 100_000


class LogClock:
    """Log times for messages without a stamp of their own (see the module docstring)."""

    def __init__(self, sim: bool, start_wall_ns: int | None = None):
        self.sim = sim
        self.start_wall_ns = time.time_ns() if start_wall_ns is None else start_wall_ns
        self._rx: list[int] = []  # reception times of /clock messages, sorted
        self._rx_sim: list[int] = []  # their sim times
        self._src: list[int] = []  # source times of /clock messages, sorted
        self._src_sim: list[int] = []  # their sim times
        self.first: int | None = None  # the first /clock value received
        self.latest: int | None = None  # the last /clock value received
        self.restarts: list[tuple[int, int]] = []  # (from, to) sim ns where /clock went back

    @property
    def known(self) -> bool:
        """A time is known: the wall clock, or at least one /clock received."""
        return not self.sim or self.first is not None

    @staticmethod
    def _insert(keys: list[int], values: list[int], key: int, value: int) -> None:
        if not keys or key >= keys[-1]:
            keys.append(key)
            values.append(value)
        else:  # two subscriptions overlapping while the recorder switches: keep the order
            i = bisect.bisect_right(keys, key)
            keys.insert(i, key)
            values.insert(i, value)
        if len(keys) > CLOCK_HISTORY:
            del keys[: CLOCK_HISTORY // 2]
            del values[: CLOCK_HISTORY // 2]

    def on_clock(
        self, value: int, received: int, source: int, previous: int | None = None
    ) -> tuple[int, int] | None:
        """Keep one /clock message (all ns).  ``previous``: the value the same
        subscription delivered before it.  Returns (previous, value) when the clock went
        backwards (a restarted sim), else None."""
        if self.first is None:
            self.first = value
        self.latest = value
        if received:
            self._insert(self._rx, self._rx_sim, received, value)
        if source:
            self._insert(self._src, self._src_sim, source, value)
        if previous is not None and value < previous:
            self.restarts.append((previous, value))
            return previous, value
        return None

    def now(self) -> int:
        """The latest time known (for the recorder's own stamps): the last /clock value
        (0 before any), or the wall clock."""
        if not self.sim:
            return time.time_ns()
        return self.latest if self.latest is not None else 0

    def receive_time(self, received: int) -> int | None:
        """Log time of a message received at ``received`` (wall ns, 0: unknown); None
        while no sim time is known."""
        if not self.sim:
            return received or time.time_ns()
        if self.first is None:
            return None
        if not received:  # no reception stamp: the sim time known last
            return self.latest
        i = bisect.bisect_right(self._rx, received)
        return self._rx_sim[i - 1] if i else self._rx_sim[0]

    def publication_time(self, source: int, received: int) -> int | None:
        """Log time of a latched message published at ``source`` (wall ns of its
        publisher, 0: unknown); None while no sim time is known."""
        if not source:
            return self.receive_time(received)
        if not self.sim:
            return max(source, self.start_wall_ns)
        if self.first is None:
            return None
        if not self._src:
            return self.receive_time(received)
        i = bisect.bisect_right(self._src, source)
        return self._src_sim[i - 1] if i else self._src_sim[0]


class ClockSource:
    """The recording clock (``sim``: ``/clock``; else the wall clock) and the subscription
    that feeds it.

    The recorded ``/clock`` topic feeds the :class:`LogClock` once it is subscribed;
    until then (``clock:=sim`` and ``/clock`` not recorded, or not found yet) a
    *tracker*, a subscription of ``/clock`` kept for the clock alone, does.
    ``topic`` and ``tracker`` are :class:`~.topics.RecordedTopic` objects.
    """

    def __init__(self, name: str, sim: bool, start_wall_ns: int | None = None):
        self.name = name  # the resolved /clock topic name
        self.log_clock = LogClock(sim, start_wall_ns)
        self.topic = None  # the topic whose messages feed log_clock
        self.tracker = None  # a /clock subscription not recorded

    @property
    def sim(self) -> bool:
        return self.log_clock.sim

    def wants_tracker(self, subscribed) -> bool:
        """Whether a tracker is needed: the sim clock, and ``/clock`` not among
        ``subscribed`` (the recorded topic names)."""
        return self.sim and self.name not in subscribed

    def track(self, tracker) -> None:
        """Feed the clock from ``tracker`` until the recorded ``/clock`` is subscribed."""
        self.topic = self.tracker = tracker

    def follow(self, topic):
        """The recorded ``/clock`` ``topic`` is subscribed: it feeds the clock from now on.
        Returns the tracker it replaces (to unsubscribe), or None."""
        tracker, self.tracker = self.tracker, None
        self.topic = topic
        return tracker

    def feeds(self, topic) -> bool:
        """Whether messages of ``topic`` are /clock messages that feed the clock."""
        return topic is self.topic or topic is self.tracker
