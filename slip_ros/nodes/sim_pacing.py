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
  default, i.e. one stride per 3 s.  ``use_sim_profile`` points Fast DDS at the shipped
  profile ``fastdds_sim.xml`` (writers' heartbeat every 10 ms) before rclpy starts; it
  leaves a user's own Fast DDS profile alone.  Readers in the same process acknowledge
  at once and need neither.

A subscriber that never acknowledges (stopped, vanished without a goodbye) holds a
stride back at most ``timeout`` seconds; the sim then goes on and reports it.

The start gate (``common.StartGate``) holds the first /clock and apex back until the
expected subscribers have matched (the sim's ``wait_for_subscribers``): what is published
before a subscriber matched never reaches it, reliable or not.

The same profile takes shared memory out of the sim's and the planner's processes
(UDPv4 on loopback only).  A write into a Fast DDS shared-memory port takes a lock that
every process writing to that reader shares; beside ``ros2`` command-line calls (each a
short-lived DDS participant) writes blocked there for 0.2-0.35 s with the GIL held, the
whole process froze, and a real-time command missed its window (bench/bench_margin.py:
stalls and fallbacks with shared memory, none without).  The price is lock-step
throughput with a recorder in another process (about a quarter fewer strides/s here).
"""
from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Callable, Iterable

from rclpy.duration import Duration

__all__ = ["PROFILE_FILE", "PROFILE_ENV", "use_sim_profile", "LockstepPacer", "PACE_TIMEOUT"]

PROFILE_FILE = Path(__file__).resolve().with_name("fastdds_sim.xml")
#: the variables Fast DDS 2.x reads its default profile file from, and the file it loads
#: from the working directory without them
PROFILE_ENV = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
CWD_PROFILE = "DEFAULT_FASTRTPS_PROFILES.xml"
_FASTRTPS = ("rmw_fastrtps_cpp", "rmw_fastrtps_dynamic_cpp")
PACE_TIMEOUT = 2.0      # s of wall time a stride waits at most for the acknowledgements


def use_sim_profile(environ=os.environ, profile: Path = PROFILE_FILE) -> tuple[str, bool]:
    """Point Fast DDS at the shipped profile (the sim's and the planner's processes; call
    before rclpy.init: Fast DDS reads its profiles once per process).  Returns what was
    done, for the log, and whether it is a warning (the profile is missing from the
    installation).  A profile the user set (either variable, or a
    DEFAULT_FASTRTPS_PROFILES.xml in the working directory) is left alone, and so is any
    other RMW."""
    rmw = environ.get("RMW_IMPLEMENTATION", "")
    if rmw and rmw not in _FASTRTPS:
        return f"RMW_IMPLEMENTATION={rmw}: no Fast DDS profile set", False
    for name in PROFILE_ENV:
        if environ.get(name):
            return (f"Fast DDS profile of {name}={environ[name]} kept: lock-step waits for "
                    "the acknowledgements at its writers' heartbeat period"), False
    if Path(CWD_PROFILE).is_file():
        return (f"Fast DDS profile ./{CWD_PROFILE} kept: lock-step waits for the "
                "acknowledgements at its writers' heartbeat period"), False
    if not profile.is_file():
        return (f"{profile} is missing from the installation: reliable subscribers in "
                "other processes acknowledge only every 3 s, one stride each in lock-step, "
                "and shared memory stays on"), True
    environ[PROFILE_ENV[0]] = str(profile)
    return f"Fast DDS profile {profile} (UDPv4 only, writers' heartbeat 10 ms)", False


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
