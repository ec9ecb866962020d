"""The sim's commands: one window per apex, the arbitration of what arrives in it.

Three command topics: /slip/touchdown_angle (std_msgs/Float64, rad; thrust 0),
/slip/leg_command (sensor_msgs/JointState: position of joint leg_angle, rad, and of
leg_length, m, the rest length after the thrust, l0*(1 + u); velocity and effort are not
read) and /slip/leg_trajectory (trajectory_msgs/JointTrajectory: leg_angle and leg_length
against the time since the apex; nodes.sim.trajectory: the leg follows the angle in
flight, the leg_length sampled at the touchdown acts at maximum compression).  All share
the window: whichever arrives first and is valid is the stride's command.

A command belongs to the stride whose apex was published last before it arrived (its
window); it arrives when it reaches the sim's process (its DDS reception time), not when
the node's executor gets to it.  Lock-step: the stepping thread waits up to
command_timeout wall seconds after the apex for a valid command.  Real time: during the
descent the leg shows the angle in effect and a valid command applies if it arrives (in
sim time) before the touchdown it would give; the report of an applied command gives its
``margin_s`` (s of sim time from its arrival to that touchdown).  The descent is paced
from the apex's publication: an apex published late (the sim behind wall time on a
loaded machine) restarts the pacing there, so the window is the whole descent in wall
time and sim time falls that much behind wall time.  A NaN, infinite or out-of-range
command (for a leg command also: joints other than leg_angle and leg_length, a thrust
beyond max_thrust; for a trajectory what nodes.sim.trajectory lists) is reported and
ignored, so a valid one later in the same window still applies; commands after the
applied one, and those that arrive after their stride was decided (reported at the next
apex), are ignored.
Missing or refused: the fallback rule's angle with thrust 0, reported on /diagnostics.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass
from typing import Callable

from diagnostic_msgs.msg import DiagnosticStatus

from ...model.flight import ScheduleSI
from ...model.hopper import Hopper, StrideTimeline
from ...model.robot import Robot
from .control import Control
from .params import check_command, check_leg_command
from .trajectory import (
    TRAJECTORY_TOPIC,
    check_trajectory,
    describe_trajectory,
    parse_trajectory,
    touchdown_after,
)

__all__ = [
    "Command",
    "CommandArbiter",
    "Choice",
    "arrival_time",
    "reception_stamp",
    "applied_source",
    "trajectory_source",
    "fallback_source",
]


#: s: a command's arrival is its DDS reception time, taken as at most this long before
#: its callback ran (a wall-clock step in between cannot move it further)
MAX_RECEPTION_DELAY = 1.0


def reception_stamp(info) -> float | None:
    """The ``received_timestamp`` of an rclpy MessageInfo in s of the ``system`` clock
    (time.time), or None when there is none."""
    received = (info or {}).get("received_timestamp", 0)
    return received * 1e-9 if received else None


def arrival_time(
    info, clock: Callable[[], float] = time.monotonic, system: Callable[[], float] = time.time
) -> float:
    """``clock()`` (time.monotonic) at which a message reached this process: its
    :func:`reception_stamp` (``system`` clock), or now when there is none."""
    now = clock()
    received = reception_stamp(info)
    if received is None:
        return now
    return now - min(max(system() - received, 0.0), MAX_RECEPTION_DELAY)


@dataclass
class Command:
    """One command as it arrived."""

    value: float | str  # /slip/touchdown_angle: the angle (rad); the others: their text
    window: int | None  # apex window it arrived in (None: no window open)
    wall: float  # time.monotonic() at arrival (arrival_time)
    leg: tuple | None = None  # /slip/leg_command: (joint names, positions)
    trajectory: tuple | None = None  # /slip/leg_trajectory: (joint names, [(s, positions)])
    schedule: ScheduleSI | None = None  # a trajectory's schedule, once checked valid

    @property
    def topic(self) -> str:
        if self.trajectory is not None:
            return TRAJECTORY_TOPIC
        return "/slip/touchdown_angle" if self.leg is None else "/slip/leg_command"


@dataclass
class Choice:
    """What a lock-step window's commands gave: ``applied`` (angle rad, thrust, Command)
    or None; ``refused`` (reason, value) of the last refused one, or None."""

    applied: tuple[float, float, Command] | None
    refused: tuple[str, object] | None


def applied_source(
    angle: float,
    thrust: float,
    topic: str,
    stride: int,
    leg_length: float,
    margin: float | None = None,
) -> dict:
    """The "sim: command" report of an applied command (level, message, values): angle
    rad, thrust (fraction of ``leg_length``, m); ``margin``: real time, s of sim time from
    its arrival to the touchdown it gives (``margin_s``)."""
    values = {
        "stride": stride,
        "topic": topic,
        "applied_angle": angle,
        "applied_angle_deg": math.degrees(angle),
        "applied_thrust": thrust,
        "applied_leg_length": leg_length * (1.0 + thrust),
    }
    if margin is not None:
        values["margin_s"] = margin
    return {"level": DiagnosticStatus.OK, "message": "command applied", "values": values}


def trajectory_source(
    tl: StrideTimeline, c: Command, hopper: Hopper, offset: float, margin: float | None = None
) -> dict:
    """The "sim: command" report of an applied /slip/leg_trajectory: applied_source of the
    touchdown angle (rad, without the angle noise ``offset``) and thrust the schedule gave,
    with ``touchdown_after_apex_s`` (s from the apex it answers; NaN: no touchdown) and
    its ``points``."""
    source = applied_source(
        tl.angle - offset, tl.thrust, c.topic, hopper.index, hopper.robot.leg_length, margin
    )
    source["values"].update(
        touchdown_after_apex_s=touchdown_after(hopper.answer_time, tl),
        points=int(c.schedule.time.size),
    )
    return source


def fallback_source(rule: str, reason: str, value, angle: float, stride: int) -> dict:
    """The "sim: command" report of the fallback ``rule``'s ``angle`` (rad, thrust 0)
    applied for ``reason`` (``value``: the refused command's, or None)."""
    values = {
        "stride": stride,
        "reason": reason,
        "fallback": rule,
        "applied_angle": angle,
        "applied_angle_deg": math.degrees(angle),
        "applied_thrust": 0.0,
    }
    if value is not None:
        values["value"] = value
    return {
        "level": DiagnosticStatus.WARN,
        "message": f"fallback {rule} applied: {reason}",
        "values": values,
    }


class CommandArbiter:
    """The command windows and what arrives in them (module docstring).

    ``on_command`` / ``on_leg_command`` (executor threads) hand a command to the stepping
    thread, notifying ``control.cv``; its arrival is taken on ``clock`` (time.monotonic;
    ``system``: the clock of DDS reception stamps, time.time).  The stepping thread
    opens a window per apex (:meth:`open_window`), takes the window's commands
    (:meth:`take`; in lock-step :meth:`lockstep` waits for them) and checks each against
    the robot's limits (:meth:`check`).  What it refuses or ignores goes to
    ``diagnose(name, level, message, values, t)``.
    """

    def __init__(
        self,
        control: Control,
        diagnose: Callable[..., None],
        clock: Callable[[], float] = time.monotonic,
        system: Callable[[], float] = time.time,
    ):
        self._control = control
        self._cv = control.cv
        self._diagnose = diagnose
        self._clock, self._system = clock, system
        self._commands: deque[Command] = deque()
        self._window: int | None = None  # open command window (apex token)
        self._window_counter = 0
        self._apex_wall: float | None = None  # clock() of the last apex published
        self._apex_system: float | None = None  # system() of the same moment
        #: the last applied angle of the run (rad), the fallback 'hold' holds; None: the start's
        self.held: float | None = None

    @property
    def window(self) -> int | None:
        """The open window (None: closed)."""
        return self._window

    @property
    def apex_wall(self) -> float | None:
        """clock() at which the last window opened (its apex went out), or None."""
        return self._apex_wall

    @property
    def commands(self) -> list[Command]:
        """The commands not taken yet, in arrival order."""
        with self._cv:
            return list(self._commands)

    # -- executor threads -----------------------------------------------------------------
    # (msg, info): rclpy passes the MessageInfo to a callback that takes two arguments
    def on_command(self, msg, info) -> None:
        """A /slip/touchdown_angle message (std_msgs/Float64)."""
        self.add(float(msg.data), **self._arrival(info))

    def on_leg_command(self, msg, info) -> None:
        """A /slip/leg_command message (sensor_msgs/JointState)."""
        names, positions = list(msg.name), [float(p) for p in msg.position]
        self.add(f"name={names} position={positions}", (names, positions), **self._arrival(info))

    def on_leg_trajectory(self, msg, info) -> None:
        """A /slip/leg_trajectory message (trajectory_msgs/JointTrajectory)."""
        names, points = parse_trajectory(msg)
        self.add(
            describe_trajectory(names, points),
            trajectory=(names, points),
            **self._arrival(info),
        )

    def _arrival(self, info) -> dict:
        """``arrival`` (clock()) and ``received`` (system clock) of a message's MessageInfo."""
        return {
            "arrival": arrival_time(info, self._clock, self._system),
            "received": reception_stamp(info),
        }

    def add(
        self,
        value,
        leg=None,
        arrival: float | None = None,
        trajectory=None,
        received: float | None = None,
    ) -> None:
        """A command that arrived at ``arrival`` (clock(); None: now), DDS reception stamp
        ``received`` (s, system clock; None: none).  Arrived before the open window's apex
        was published, it belongs to no window: it is reported as late at the next apex.
        With a reception stamp that is decided on the system clock alone, against the
        window's opening on it: ``arrival`` converts between the two clocks, and a thread
        preempted between its two readings would move it back by the preemption."""
        arrival = self._clock() if arrival is None else arrival
        with self._cv:
            if received is not None and self._apex_system is not None:
                early = received < self._apex_system
            else:
                early = self._apex_wall is not None and arrival < self._apex_wall
            window = None if early else self._window
            self._commands.append(Command(value, window, arrival, leg, trajectory))
            self._cv.notify_all()

    # -- the stepping thread --------------------------------------------------------------
    def open_window(self, open_window: bool, stride: int, t: float) -> None:
        """At the apex of ``stride`` (sim time t s): report the commands that missed their
        window (late), then open the next one if ``open_window``.  (What arrives while the
        reports go out has no window: reported at the next apex.)"""
        with self._cv:
            stale = list(self._commands)
            self._commands.clear()
        for c in stale:
            self._diagnose(
                "sim: command",
                DiagnosticStatus.WARN,
                "late command ignored",
                {
                    "value": c.value,
                    "topic": c.topic,
                    "stride": stride - 1,
                    "reason": "arrived after the touchdown of the stride it was sent "
                    "for had been decided",
                },
                t,
            )
        with self._cv:
            self._window_counter += 1
            self._window = self._window_counter if open_window else None
            self._apex_wall = self._clock()  # the window opens as the apex goes out
            self._apex_system = self._system()

    def take(self) -> list[Command]:
        """The commands of the open window, taken."""
        with self._cv:
            mine = [c for c in self._commands if c.window == self._window]
            for c in mine:
                self._commands.remove(c)
            return mine

    def waiting(self) -> bool:
        """True if a command of the open window waits to be taken."""
        with self._cv:
            return any(c.window == self._window for c in self._commands)

    def close_window(self) -> None:
        with self._cv:
            self._window = None

    def check(self, c: Command, robot: Robot) -> tuple[float, float, str | None]:
        """(angle rad, thrust, None) of a command, or (.., .., why ``robot`` cannot apply it);
        a valid trajectory: (NaN, NaN, None), its schedule set on ``c.schedule``."""
        if c.trajectory is not None:
            c.schedule, reason = check_trajectory(*c.trajectory, robot)
            return math.nan, math.nan, reason
        if c.leg is None:
            return c.value, 0.0, check_command(c.value)
        return check_leg_command(*c.leg, robot)

    def refuse(self, c: Command, reason: str, stride: int, t: float, **values) -> None:
        """Report a command refused (sim time t s); ``values``: more to report."""
        self._diagnose(
            "sim: command",
            DiagnosticStatus.WARN,
            f"command refused: {reason}",
            {"stride": stride, "value": c.value, "topic": c.topic, "reason": reason, **values},
            t,
        )

    def fallback_angle(self, rule: str, hopper: Hopper) -> float:
        """The fallback's angle (rad); 'hold' holds the last applied angle (without its
        noise), the others are the hopper's (model.hopper.Hopper.fallback_angle)."""
        if rule == "hold" and self.held is not None:
            return self.held
        return hopper.fallback_angle(rule)

    def lockstep(self, timeout: float, robot: Robot, stride: int, t: float) -> Choice:
        """Wait up to ``timeout`` s of clock() for a valid command of the open window, then
        close it.  A NaN, infinite or out-of-range command is reported and ignored: a valid
        one later in the window still applies; commands after the applied one are reported
        (``stride``, sim time t s: the apex's).  Interrupted by a stop or reset request."""
        deadline = self._clock() + timeout
        applied, refused, extra = None, None, []
        with self._cv:
            while applied is None:
                self._control.check()
                for c in self.take():
                    if applied is not None:
                        extra.append(c)
                        continue
                    angle, thrust, reason = self.check(c, robot)
                    if reason is None:
                        applied = (angle, thrust, c)
                    else:
                        refused = (reason, c.value)
                        self.refuse(c, reason, stride, t)
                if applied is not None:
                    break
                remaining = deadline - self._clock()
                if remaining <= 0:
                    break
                self._cv.wait(remaining)
            self._window = None
        for c in extra:
            self._diagnose(
                "sim: command",
                DiagnosticStatus.WARN,
                "extra command ignored",
                {
                    "stride": stride,
                    "value": c.value,
                    "topic": c.topic,
                    "reason": "another command of this apex was applied",
                },
                t,
            )
        return Choice(applied, refused)

    def lockstep_decision(
        self, choice: Choice, hopper: Hopper, rule: str, timeout: float
    ) -> tuple[float, float, dict]:
        """(angle rad, thrust, report) of the stride from the hopper's apex: the applied
        command of ``choice``, else the fallback ``rule``'s angle, thrust 0.  An applied
        trajectory has no angle before its stride is integrated: ValueError (its report
        is trajectory_source's of the stride World.preview_schedule gives)."""
        if choice.applied is not None and choice.applied[2].schedule is not None:
            raise ValueError("a trajectory's stride decides its angle: use trajectory_source")
        if choice.applied is not None:
            angle, thrust, c = choice.applied
            return (
                angle,
                thrust,
                applied_source(angle, thrust, c.topic, hopper.index, hopper.robot.leg_length),
            )
        if choice.refused is not None:
            reason, value = choice.refused
            reason = f"{reason} (no valid command within command_timeout={timeout:g} s)"
        else:
            reason = f"missing: no command within command_timeout={timeout:g} s of the apex"
            value = None
        angle = self.fallback_angle(rule, hopper)
        return angle, 0.0, fallback_source(rule, reason, value, angle, hopper.index)
