"""The sim's /slip/leg_trajectory command (trajectory_msgs/JointTrajectory): a leg schedule
of the time since the apex it answers, checked before it is used.

``joint_names``: leg_angle (rad from the vertical, + = foot ahead) and leg_length (m: the
rest length after the thrust, l0 (1 + u)), each once, in any order; each point gives
their ``positions`` in that order at ``time_from_start`` (s since the apex the command
answers; >= 0, strictly increasing); velocities, accelerations, effort and the header
are not read.  The leg follows leg_angle in flight (linear between the points, held
before the first and after the last); the leg_length sampled so at the touchdown time
is the rest length the spring takes at maximum compression (model.scheduled).  Refused
(reason with the value): other or missing joints, no points, more than MAX_POINTS, a
point whose positions are not one per joint, a non-finite value, times negative or not
strictly increasing, an angle outside (-90, 90) deg, a leg_length beyond l0 (1 +-
max_thrust) (model.flight.schedule_from_joints and ScheduleSI.check: the rules the
analysis applies to a recorded one too).
"""

from __future__ import annotations

import math

from ...model.flight import ScheduleSI, schedule_from_joints
from ...model.robot import Robot

__all__ = [
    "TRAJECTORY_TOPIC",
    "parse_trajectory",
    "check_trajectory",
    "describe_trajectory",
    "touchdown_after",
]

TRAJECTORY_TOPIC = "/slip/leg_trajectory"


def parse_trajectory(msg) -> tuple[list, list]:
    """(joint names, [(time s, [positions])]) of a JointTrajectory message."""
    points = [
        (
            int(p.time_from_start.sec) + int(p.time_from_start.nanosec) * 1e-9,
            [float(x) for x in p.positions],
        )
        for p in msg.points
    ]
    return list(msg.joint_names), points


def describe_trajectory(names, points) -> str:
    """A one-line text of a trajectory for the reports (its first and last points)."""
    if not points:
        return f"joint_names={names} points=0"
    first, last = points[0], points[-1]
    return (
        f"joint_names={names} points={len(points)} first=(t={first[0]:.9g} s, {first[1]}) "
        f"last=(t={last[0]:.9g} s, {last[1]})"
    )


def check_trajectory(names, points, robot: Robot) -> tuple[ScheduleSI | None, str | None]:
    """(the schedule, None) of a parsed /slip/leg_trajectory (module docstring), or
    (None, why ``robot`` cannot follow it): model.flight.schedule_from_joints, then
    ScheduleSI.check."""
    schedule, reason = schedule_from_joints(names, points)
    if reason is not None:
        return None, reason
    try:
        return schedule.check(robot), None
    except ValueError as exc:
        return None, str(exc).removeprefix("schedule: ")


def touchdown_after(answered: float, tl) -> float:
    """s from the apex a trajectory answers to its stride's touchdown (NaN: none)."""
    return tl.touchdown.time - answered if tl.touchdown is not None else math.nan
