"""The sim's two pacings: lock-step (real_time_factor 0) and real time.

Lock-step: nothing a reliable subscriber has not acknowledged is pushed out of the
publishers' keep-last histories, wherever the subscriber runs.

The sim publishes a stride's stream (some hundred messages) as fast as it can and, before
it publishes the next stride's, waits until every matched reliable subscriber has
acknowledged everything published so far (``rmw``'s ``wait_for_all_acked``).  So a
slower subscriber, such as the recorder, throttles the sim instead of losing messages.

Two things make that wait short:

* **Pipelining.**  The wait comes just before the next stride is published, not right
  after this one: the acknowledgements arrive while the sim publishes the apex, waits
  for the planner's command and integrates the next stance.
* **A short heartbeat.**  Fast DDS acknowledges a reliable writer's samples to a reader
  in another process only when the writer asks, with its periodic heartbeat: every 3 s by
  default, i.e. one stride per 3 s.  The sim's Fast DDS profile (nodes.dds_profile)
  sets it to 10 ms.  Readers in the same process acknowledge at once and need neither.

A subscriber that never acknowledges (stopped, vanished without a goodbye) holds a
stride back at most ``timeout`` seconds; the sim then goes on and reports it
(:class:`LockstepPacer`).

The start gate (``common.StartGate``) holds the first /clock and apex back until the
expected subscribers have matched (the sim's ``wait_for_subscribers``): what is published
before a subscriber matched never reaches it, reliable or not.

Real time (real_time_factor > 0, :class:`RealTimePacer`): sim time t is due at wall time
wall0 + (t - sim0) / real_time_factor from an anchor (wall0, sim0).  The anchor is set
when the pacing (re)starts and moves to an apex published late, so that the descent
after it keeps its whole length in wall time (nodes.sim.commands); the pacing re-anchors
when it falls more than BEHIND s behind.  Work that can wait (the stance integration of
a commanded stride) runs in the gaps of the stream.
"""

from __future__ import annotations

import time
from collections import deque
from typing import Callable, Iterable

from rclpy.duration import Duration

__all__ = ["LockstepPacer", "RealTimePacer", "PACE_TIMEOUT", "IDLE_MARGIN", "BEHIND"]

PACE_TIMEOUT = 2.0  # s of wall time a stride waits at most for the acknowledgements
#: s of wall time before the next message is due that a job in a gap of the real-time
#: stream may start (a stance integration takes 2-3 ms here)
IDLE_MARGIN = 0.004
#: s of wall time behind its due time beyond which the real-time pacing re-anchors
BEHIND = 0.25


class LockstepPacer:
    """Waits, with one deadline, until every subscriber of ``publishers`` has acknowledged
    all that was published.  ``report(names, waited)`` is called when some did not
    within ``timeout`` s; ``waits`` and ``waited`` accumulate the count and wall time."""

    def __init__(
        self,
        publishers: Iterable,
        timeout: float = PACE_TIMEOUT,
        report: Callable[[list[str], float], None] | None = None,
    ):
        self.publishers = list(publishers)
        self.timeout = timeout
        self.report = report
        self.waits = 0
        self.waited = 0.0
        self.timeouts = 0

    def wait(self) -> bool:
        """True if everything was acknowledged in time."""
        t0 = time.monotonic()
        deadline = t0 + self.timeout
        late = []
        for pub in self.publishers:
            remaining = max(deadline - time.monotonic(), 0.0)
            if not pub.wait_for_all_acked(Duration(nanoseconds=int(remaining * 1e9))):
                late.append(pub.topic_name)
        waited = time.monotonic() - t0
        self.waits += 1
        self.waited += waited
        if late:
            self.timeouts += 1
            if self.report is not None:
                self.report(late, waited)
        return not late


class RealTimePacer:
    """Sim time paced to ``clock`` (time.monotonic, s) at a real-time factor (module
    docstring).  ``anchor``: (wall s, sim s) or None until the pacing starts;
    ``idle_jobs``: callables run in the gaps of the stream (:meth:`wait_until`)."""

    def __init__(self, clock: Callable[[], float] = time.monotonic):
        self.clock = clock
        self.anchor: tuple[float, float] | None = None
        self.idle_jobs: deque = deque()

    def restart(self) -> None:
        """The pacing starts again from the next wait (start, reset, lock-step)."""
        self.anchor = None

    def sim_now(self, rtf: float, wall: float | None = None) -> float:
        """The sim time (s) due at ``wall`` (clock(); None: now)."""
        wall0, sim0 = self.anchor
        return sim0 + ((self.clock() if wall is None else wall) - wall0) * rtf

    def anchor_at_apex(self, apex_wall: float | None, t: float, rtf: float) -> None:
        """An apex at sim time t s went out at ``apex_wall`` (clock()): the descent is paced
        from its publication, so a command has the whole descent in wall time.  An apex
        published late (the sim behind wall time: the machine loaded) moves the anchor
        there; sim time then runs that much behind wall time instead of the descent being
        played faster to catch up, which would take the time from the planner's window."""
        if self.anchor is None or apex_wall is None:
            self.anchor = (self.clock(), t)
            return
        wall0, sim0 = self.anchor
        if apex_wall > wall0 + (t - sim0) / rtf:
            self.anchor = (apex_wall, t)

    def wait_until(
        self, t: float, rtf: float, start: float, cv, interrupted: Callable[[], bool]
    ) -> bool:
        """Wait with ``cv`` (a threading.Condition) until sim time t s is due (the pacing
        starts at sim time ``start`` s if it has not), running idle jobs while the wait
        is longer than IDLE_MARGIN.  False at once when ``interrupted()`` (checked with
        ``cv`` held, at first and at every wake-up); True when t is due."""
        if self.anchor is None:
            self.anchor = (self.clock(), start)
        wall0, sim0 = self.anchor
        due = wall0 + (t - sim0) / rtf
        while self.idle_jobs and due - self.clock() >= IDLE_MARGIN:
            self.idle_jobs.popleft()()
        with cv:
            while True:
                if interrupted():
                    return False
                delay = due - self.clock()
                if delay <= 0:
                    break
                cv.wait(delay)
        if delay < -BEHIND:  # too far behind wall time to catch up: re-anchor
            self.anchor = (self.clock(), t)
        return True
