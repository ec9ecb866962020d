"""The command that applied in each stride: among the stride window's /slip/touchdown_angle,
/slip/leg_command and /slip/leg_trajectory messages, the one the sim reports applying
(else the report's own values), or without reports the first valid one (the sim's
lock-step rule).  A trajectory's angle and rest length are its schedule sampled at the
stride's recorded touchdown (s since the window's apex), as the sim samples it."""

from __future__ import annotations

import math

import numpy as np

from ..model.flight import schedule_from_joints
from ..model.robot import Robot
from .events import BagEvents
from .windows import window_of

__all__ = ["applied_commands", "THRUST_ROUNDING"]

#: a commanded rest length within this fraction of l0 beyond l0 (1 +- max_thrust) is the
#: limit itself (as the sim takes it: the sender's rounding of l0 (1 + u))
THRUST_ROUNDING = 1e-12
#: a command matches the sim's report of the command it applied within these (rad; m per m of l0)
_MATCH_ANGLE, _MATCH_LENGTH = 1e-12, 1e-9
#: a trajectory sampled at a recorded touchdown (stamps to the ns) matches within these
_MATCH_TRAJECTORY_ANGLE, _MATCH_TRAJECTORY_LENGTH = 1e-6, 1e-6
_TOPICS = ("/slip/touchdown_angle", "/slip/leg_command", "/slip/leg_trajectory")


def _trajectories(ev: BagEvents, A, robot: Robot):
    """(angle rad, rest length m, valid) of each /slip/leg_trajectory message: its schedule
    (checked as the sim checks it) sampled at the first recorded touchdown of its window,
    NaN (still valid) where the window has none."""
    n = len(ev.leg_trajectory)
    angle, length, valid = np.full(n, np.nan), np.full(n, np.nan), np.zeros(n, bool)
    if n == 0:
        return angle, length, valid
    window = window_of(ev.leg_trajectory_t, A.t) if len(A) else np.full(n, -1)
    td = ev.touchdown.t
    td_window = window_of(td, A.t) if len(A) and td.size else np.full(td.size, -1)
    for i, (names, points) in enumerate(ev.leg_trajectory):
        schedule, reason = schedule_from_joints(names, points)
        if reason is not None:
            continue
        try:
            schedule = schedule.check(robot)
        except ValueError:
            continue
        valid[i] = True
        k = int(window[i])
        mine = td[td_window == k] if k >= 0 else td[:0]
        if mine.size:
            angle[i], length[i] = schedule.sample(float(mine[0]) - float(A.t[k]))
    return angle, length, valid


def applied_commands(ev: BagEvents, A, robot: Robot, applied: dict, fell_back: set, notes: list):
    """Per stride: the touchdown angle (deg) and thrust (fraction of l0) of the command that
    applied, and its topic ('' = none applied); and how many strides took them from the
    sim's report for want of a matching message.

    The command topics share the stride's window [t_k, t_(k+1)); a message's time is its
    log time (/slip/touchdown_angle) or header stamp (/slip/leg_command,
    /slip/leg_trajectory: its angle and rest length sampled at the window's recorded
    touchdown, matched to the sim's report within 1e-6 rad and 1e-6 l0).  Where the sim's
    report "sim: command: command applied" of the window was recorded, the applied command
    is the window's message that matches it (topic, angle, rest length), or, where none
    does (a message not recorded, or stamped outside its window), the report's own values;
    without a report, the first valid message of the window (the lock-step rule; valid as
    the sim checks it: angle in (-90, 90) deg, a leg command with exactly the joints
    leg_angle and leg_length and |u| <= max_thrust of the robot assumed).  No command (or the
    sim reports its fallback): the first message of the window for the angle (a refused
    one), thrust 0 (the fallback's)."""
    n = len(A)
    l0, limit = robot.leg_length, robot.max_thrust
    na, nl, nt = ev.command_t.size, ev.leg_command_t.size, ev.leg_trajectory_t.size
    t = np.concatenate((ev.command_t, ev.leg_command_t, ev.leg_trajectory_t))
    kind = np.concatenate((np.zeros(na, int), np.ones(nl, int), np.full(nt, 2)))
    is_leg = kind > 0
    t_angle, t_length, t_valid = _trajectories(ev, A, robot)
    angle = np.concatenate((ev.command, ev.leg_command_angle, t_angle))
    length = np.concatenate((np.full(na, np.nan), ev.leg_command_length, t_length))
    key = np.concatenate(
        (
            ev.command_key.reshape(-1, 3),
            ev.leg_command_key.reshape(-1, 3),
            ev.leg_trajectory_key.reshape(-1, 3),
        )
    )
    if key.shape[0] != t.size:  # events built without write keys
        key = np.zeros((t.size, 3), np.int64)
    shape_ok = np.concatenate(
        (np.ones(na, bool), np.asarray(ev.leg_command_shape_ok, bool), np.ones(nt, bool))
    )
    with np.errstate(invalid="ignore"):
        u = np.where(is_leg, length / l0 - 1.0, 0.0)
        valid = (
            np.isfinite(angle)
            & (np.abs(angle) < 0.5 * np.pi)
            & (~is_leg | (shape_ok & np.isfinite(u) & (np.abs(u) <= limit + THRUST_ROUNDING)))
        )
        valid[kind == 2] &= t_valid
    u = np.where(valid, np.clip(u, -limit, limit), np.nan)
    window = window_of(t, A.t) if n else np.full(t.size, -1)
    order = np.lexsort((key[:, 2], key[:, 1], key[:, 0], t, window))
    order = order[window[order] >= 0]
    first_any = np.full(n, -1)
    first_valid = np.full(n, -1)
    if order.size:
        w = window[order]
        at = np.flatnonzero(np.r_[True, w[1:] != w[:-1]])
        first_any[w[at]] = order[at]
        good = order[valid[order]]
        if good.size:
            wg = window[good]
            at = np.flatnonzero(np.r_[True, wg[1:] != wg[:-1]])
            first_valid[wg[at]] = good[at]

    chosen = first_valid.copy()
    chosen[[k for k in fell_back if 0 <= k < n and k not in applied]] = -1
    cmd_deg = np.full(n, np.nan)
    thrust = np.zeros(n)
    topic = [""] * n

    def matches(i, rep_kind: int, rep_angle: float, rep_length: float) -> bool:
        """Message i is the command the sim reports (topic, angle rad, leg length m)."""
        da, dl = (
            (_MATCH_TRAJECTORY_ANGLE, _MATCH_TRAJECTORY_LENGTH)
            if rep_kind == 2
            else (_MATCH_ANGLE * (1.0 + abs(rep_angle)), _MATCH_LENGTH)
        )
        return (
            kind[i] == rep_kind
            and valid[i]
            and abs(angle[i] - rep_angle) <= da
            and (rep_kind == 0 or abs(length[i] - rep_length) <= dl * l0)
        )

    for k, values in applied.items():
        if not 0 <= k < n:
            continue
        rep_topic = values.get("topic")
        rep_kind = _TOPICS.index(rep_topic) if rep_topic in _TOPICS else 0
        rep_angle = _number(values, "applied_angle")
        report = rep_kind, rep_angle, _number(values, "applied_leg_length")
        if chosen[k] >= 0 and matches(chosen[k], *report):
            continue
        mine = order[window[order] == k]
        hit = [int(i) for i in mine if matches(i, *report)]
        if hit:
            chosen[k] = hit[0]  # real time: a later command may have replaced the first
            continue
        chosen[k] = -2  # from the report
        cmd_deg[k] = math.degrees(rep_angle)
        rep_u = _number(values, "applied_thrust")
        thrust[k] = rep_u if math.isfinite(rep_u) else 0.0
        topic[k] = _TOPICS[rep_kind]
        notes[k].append(
            f"no recorded {topic[k]} message in the stride's window matches the "
            "command the sim applied: angle and thrust from its report"
        )
    use = chosen >= 0
    cmd_deg[use] = np.degrees(angle[chosen[use]])
    thrust[use] = u[chosen[use]]
    for k in np.flatnonzero(use):
        topic[k] = _TOPICS[kind[chosen[k]]]
    none = (chosen == -1) & (first_any >= 0)
    cmd_deg[none] = np.degrees(angle[first_any[none]])
    return cmd_deg, thrust, topic, int(np.sum(chosen == -2))


def _number(values: dict, key: str) -> float:
    try:
        return float(values[key])
    except (KeyError, ValueError, TypeError):
        return math.nan
