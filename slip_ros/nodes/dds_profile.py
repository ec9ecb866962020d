"""The Fast DDS profile of every executable's process (``fastdds_sim.xml``; nodes.run).

Fast DDS acknowledges a reliable writer's samples to a reader in another process only
when the writer asks, with its periodic heartbeat: every 3 s by default, i.e. one stride
per 3 s of the sim's lock-step pacing (nodes.sim.pacing).  :func:`use_sim_profile`
points Fast DDS at the shipped profile (writers' heartbeat every 10 ms) before rclpy
starts; it leaves a user's own Fast DDS profile alone.

The same profile takes shared memory out of the process (UDPv4 on loopback only).  A
write into a Fast DDS shared-memory port takes a lock that every process writing to that
reader shares; beside ``ros2`` command-line calls (each a short-lived DDS participant)
writes blocked there for 0.2-0.35 s with the GIL held, the whole process froze, and a
real-time command missed its window (bench/bench_margin.py: stalls and fallbacks with
shared memory, none without).  The price is lock-step throughput with a recorder in
another process (about a quarter fewer strides/s here).

Each participant also announces itself every 100 ms for its first 4 s (Fast DDS: five
times), so that processes started a few seconds apart, as ``ros2 launch`` starts them,
discover one another at once rather than at the next 3 s announcement.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["PROFILE_FILE", "PROFILE_ENV", "CWD_PROFILE", "use_sim_profile"]

PROFILE_FILE = Path(__file__).resolve().with_name("fastdds_sim.xml")
#: the variables Fast DDS 2.x reads its default profile file from, and the file it loads
#: from the working directory without them
PROFILE_ENV = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
CWD_PROFILE = "DEFAULT_FASTRTPS_PROFILES.xml"
_FASTRTPS = ("rmw_fastrtps_cpp", "rmw_fastrtps_dynamic_cpp")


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
            return (
                f"Fast DDS profile of {name}={environ[name]} kept: lock-step waits for "
                "the acknowledgements at its writers' heartbeat period"
            ), False
    if Path(CWD_PROFILE).is_file():
        return (
            f"Fast DDS profile ./{CWD_PROFILE} kept: lock-step waits for the "
            "acknowledgements at its writers' heartbeat period"
        ), False
    if not profile.is_file():
        return (
            f"{profile} is missing from the installation: reliable subscribers in "
            "other processes acknowledge only every 3 s, one stride each in lock-step, "
            "and shared memory stays on"
        ), True
    environ[PROFILE_ENV[0]] = str(profile)
    return f"Fast DDS profile {profile} (UDPv4 only, writers' heartbeat 10 ms)", False
