"""Lock-step pacing of the sim: nothing a reliable subscriber has not acknowledged is
pushed out of the publishers' keep-last histories, wherever the subscriber runs.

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
stride back at most ``timeout`` seconds; the sim then goes on and reports it.

The start gate (``common.StartGate``) holds the first /clock and apex back until the
expected subscribers have matched (the sim's ``wait_for_subscribers``): what is published
before a subscriber matched never reaches it, reliable or not.
"""
from __future__ import annotations

import time
from typing import Callable, Iterable

from rclpy.duration import Duration

__all__ = ["LockstepPacer", "PACE_TIMEOUT"]

PACE_TIMEOUT = 2.0      # s of wall time a stride waits at most for the acknowledgements


class LockstepPacer:
    """Waits, with one deadline, until every subscriber of ``publishers`` has acknowledged
    all that was published.  ``report(names, waited)`` is called when some did not
    within ``timeout`` s; ``waits`` and ``waited`` accumulate the count and wall time."""

    def __init__(self, publishers: Iterable, timeout: float = PACE_TIMEOUT,
                 report: Callable[[list[str], float], None] | None = None):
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
