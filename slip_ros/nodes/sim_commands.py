"""The sim's commands: one window per apex, the arbitration of what arrives in it.

Two command topics: /slip/touchdown_angle (std_msgs/Float64, rad; thrust 0) and
/slip/leg_command (sensor_msgs/JointState: position of joint leg_angle, rad, and of
leg_length, m, the rest length after the thrust, l0*(1 + u); velocity and effort are not
read).  Both share the window: whichever arrives first and is valid is the stride's command.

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
beyond max_thrust) is reported and ignored, so a valid one later in the same window still
applies; commands after the applied one, and those that arrive after their stride was
decided (reported at the next apex), are ignored.
Missing or refused: the fallback rule's angle with thrust 0, reported on /diagnostics.
"""
from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticStatus

from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ..model.hopper import Hopper, StrideTimeline
from .sim_params import check_command, check_leg_command

__all__ = ["Command", "CommandArbitration", "arrival_time"]


#: s of wall time before the next message is due that a job in a gap of the real-time
#: stream may start (a stance integration takes 2-3 ms here)
IDLE_MARGIN = 0.004
#: s: a command's arrival is its DDS reception time, taken as at most this long before
#: its callback ran (a wall-clock step in between cannot move it further)
MAX_RECEPTION_DELAY = 1.0


def arrival_time(info) -> float:
    """time.monotonic() at which a message reached this process: the ``received_timestamp``
    (ns, system clock) of its rclpy MessageInfo, or now when there is none."""
    now = time.monotonic()
    received = (info or {}).get("received_timestamp", 0)
    if not received:
        return now
    return now - min(max(time.time() - received * 1e-9, 0.0), MAX_RECEPTION_DELAY)


@dataclass
class Command:
    value: float | str   # /slip/touchdown_angle: the angle (rad); /slip/leg_command: the message as text
    window: int | None   # apex window it arrived in (None: no window open)
    wall: float          # time.monotonic() at arrival (arrival_time)
    leg: tuple | None = None   # /slip/leg_command: (joint names, positions)

    @property
    def topic(self) -> str:
        return "/slip/touchdown_angle" if self.leg is None else "/slip/leg_command"


class CommandArbitration:
    """The command half of :class:`slip_ros.nodes.sim.SlipSim` (a mixin).

    The node provides ``_cv`` (the condition of the stepping thread), ``_hopper``,
    ``_stream``, ``_anchor`` ((wall, sim) of the real-time pacing), ``_last_clock``,
    ``_p(name)``, ``_check_control()``, ``_play(...)`` and ``_diagnose(...)``, and
    (nodes.sim_world) ``_preview``/``_descent``/``_fallback_angle`` (the applied angle
    with its noise), ``_publish_apex_event``, ``_push_due``/``_apply_pushes`` and
    ``_push_at``; :meth:`_init_commands` sets up the rest.  A push due during a
    real-time descent moves the apex (and the descent) before the stride is decided.
    """

    def _init_commands(self) -> None:
        # Real time: work to do in the gaps of the stream (the stance integration of the
        # stride a command asks for), run where the next message is due in IDLE_MARGIN
        # or later, so that deciding the stride at touchdown holds no message back.
        self._idle_jobs: deque = deque()
        self._commands: deque[Command] = deque()
        self._window: int | None = None          # open command window (apex token)
        self._window_counter = 0
        self._apex_wall: float | None = None      # time.monotonic() of the last apex published

    def _subscribe_commands(self) -> None:
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self._command_sub = self.create_subscription(Float64, "slip/touchdown_angle",
                                                     self._on_command, qos)
        self._leg_command_sub = self.create_subscription(JointState, "slip/leg_command",
                                                         self._on_leg_command, qos)

    # (msg, info): rclpy passes the MessageInfo to a callback that takes two arguments
    def _on_command(self, msg, info) -> None:
        self._add_command(float(msg.data), arrival=arrival_time(info))

    def _on_leg_command(self, msg, info) -> None:
        names, positions = list(msg.name), [float(p) for p in msg.position]
        self._add_command(f"name={names} position={positions}", (names, positions),
                          arrival_time(info))

    def _add_command(self, value, leg=None, arrival: float | None = None) -> None:
        """A command that arrived at ``arrival`` (time.monotonic(); None: now).  Arrived
        before the open window's apex was published, it belongs to no window: it is
        reported as late at the next apex."""
        arrival = time.monotonic() if arrival is None else arrival
        with self._cv:
            early = self._apex_wall is not None and arrival < self._apex_wall
            self._commands.append(Command(value, None if early else self._window, arrival, leg))
            self._cv.notify_all()

    def _check(self, c: Command) -> tuple[float, float, str | None]:
        """(angle rad, thrust, None) of a command, or (.., .., why it cannot be applied)."""
        if c.leg is None:
            return c.value, 0.0, check_command(c.value)
        return check_leg_command(*c.leg, self._hopper.robot)

    def _publish_apex(self, open_window: bool) -> None:
        """Report commands that missed their window, open the next one, publish the apex.
        (What arrives while the reports go out has no window: reported at the next apex.)"""
        with self._cv:
            stale = list(self._commands)
            self._commands.clear()
        for c in stale:
            self._diagnose("sim: command", DiagnosticStatus.WARN, "late command ignored",
                           {"value": c.value, "topic": c.topic, "stride": self._hopper.index - 1,
                            "reason": "arrived after the touchdown of the stride it was sent "
                                      "for had been decided"},
                           self._hopper.time)
        with self._cv:
            self._window_counter += 1
            self._window = self._window_counter if open_window else None
            self._apex_wall = time.monotonic()     # the window opens as the apex goes out
        self._apex_published = True
        apex = self._hopper.apex
        self._stream.clock(apex.time)
        self._publish_apex_event(apex)             # measured (and true), nodes.sim_world

    def _take_commands(self) -> list[Command]:
        """Commands of the open window (call with the lock held)."""
        mine = [c for c in self._commands if c.window == self._window]
        for c in mine:
            self._commands.remove(c)
        return mine

    def _close_window(self) -> None:
        with self._cv:
            self._window = None

    def _lockstep_command(self) -> tuple[StrideTimeline, dict]:
        """Wait up to command_timeout wall s for a valid command; (preview timeline, source
        info).  A NaN, infinite or out-of-range command is reported and ignored: a valid one
        later in the window still applies; commands after the applied one are reported."""
        hop = self._hopper
        timeout = float(self._p("command_timeout"))
        deadline = time.monotonic() + timeout
        applied, refused, extra = None, None, []
        with self._cv:
            while applied is None:
                self._check_control()
                commands = self._take_commands()
                for c in commands:
                    if applied is not None:
                        extra.append(c)
                        continue
                    angle, thrust, reason = self._check(c)
                    if reason is None:
                        applied = (angle, thrust, c)
                    else:
                        refused = (reason, c.value)
                        self._diagnose("sim: command", DiagnosticStatus.WARN,
                                       f"command refused: {reason}",
                                       {"stride": hop.index, "value": c.value, "topic": c.topic,
                                        "reason": reason}, hop.time)
                if applied is not None:
                    break
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    break
                self._cv.wait(remaining)
            self._window = None
        for c in extra:
            self._diagnose("sim: command", DiagnosticStatus.WARN, "extra command ignored",
                           {"stride": hop.index, "value": c.value, "topic": c.topic,
                            "reason": "another command of this apex was applied"}, hop.time)
        if applied is not None:
            return self._preview(applied[0], applied[1]), self._applied(*applied)
        rule = self._p("fallback")
        if refused is not None:
            reason, value = refused
            return self._fallback(hop, rule, f"{reason} (no valid command within "
                                             f"command_timeout={timeout:g} s)", value)
        return self._fallback(hop, rule, f"missing: no command within command_timeout="
                                         f"{timeout:g} s of the apex", None)

    def _fallback(self, hop: Hopper, rule: str, reason: str, value,
                  timeline: StrideTimeline | None = None) -> tuple[StrideTimeline, dict]:
        """The fallback stride (``timeline``: its preview, if already integrated)."""
        angle = self._fallback_angle(rule)
        source = {"level": DiagnosticStatus.WARN, "message": f"fallback {rule} applied: {reason}",
                  "values": {"stride": hop.index, "reason": reason, "fallback": rule,
                             "applied_angle": angle, "applied_angle_deg": math.degrees(angle),
                             "applied_thrust": 0.0}}
        if value is not None:
            source["values"]["value"] = value
        self._noise_values(source["values"], angle)
        self._diagnose("sim: command", source["level"], source["message"], source["values"], hop.time)
        return (timeline if timeline is not None else self._preview(angle)), source

    def _applied(self, angle: float, thrust: float, c: Command,
                 margin: float | None = None) -> dict:
        """The report of an applied command; margin: real time, s of sim time from its
        arrival to the touchdown it gives (``margin_s``)."""
        l0 = self._hopper.robot.leg_length
        source = {"level": DiagnosticStatus.OK, "message": "command applied",
                  "values": {"stride": self._hopper.index, "topic": c.topic, "applied_angle": angle,
                             "applied_angle_deg": math.degrees(angle), "applied_thrust": thrust,
                             "applied_leg_length": l0 * (1.0 + thrust)}}
        if margin is not None:
            source["values"]["margin_s"] = margin
        self._noise_values(source["values"], angle)
        self._diagnose("sim: command", source["level"], source["message"], source["values"],
                       self._hopper.time)
        return source

    def _sim_now(self, rtf: float, wall: float | None = None) -> float:
        wall0, sim0 = self._anchor
        return sim0 + ((time.monotonic() if wall is None else wall) - wall0) * rtf

    def _anchor_at_apex(self, rtf: float) -> None:
        """Real time: the descent is paced from the apex's publication, so a command has
        the whole descent in wall time.  An apex published late (the sim behind wall time:
        the machine loaded) moves the anchor there; sim time then runs that much behind
        wall time instead of the descent being played faster to catch up, which would
        take the time from the planner's window."""
        t = max(self._last_clock, self._hopper.time)
        if self._anchor is None or self._apex_wall is None:
            self._anchor = (time.monotonic(), t)
            return
        wall0, sim0 = self._anchor
        if self._apex_wall > wall0 + (t - sim0) / rtf:
            self._anchor = (self._apex_wall, t)

    def _paced_descent(self, rtf: float) -> tuple[StrideTimeline, dict]:
        """Real-time descent from the apex: commands change the angle until touchdown."""
        hop = self._hopper
        self._anchor_at_apex(rtf)
        rule = self._p("fallback")
        angle, thrust, commanded, refused = self._fallback_angle(rule), 0.0, None, None
        margin = None                            # s of sim time, arrival -> its touchdown
        previews: dict = {}                      # (angle, thrust) -> the stride, once integrated

        def ahead(a: float, u: float) -> None:   # integrate it in a gap of the stream
            def job():
                try:
                    previews[a, u] = self._preview(a, u)
                except Exception:  # noqa: BLE001 - integrated again at touchdown, raising there
                    pass
            if (a, u) not in previews:
                previews[a, u] = None
                self._idle_jobs.append(job)

        def stride(a: float, u: float) -> StrideTimeline:
            return previews.get((a, u)) or self._preview(a, u)
        descent = self._descent(angle)
        while True:
            if self._play(descent, self._last_clock, descent.t_end, include_end=False,
                          rtf=rtf, interrupt_on_command=True):
                break                                     # reached touchdown
            if self._push_at is not None:                 # a push moved the apex: a new descent
                self._apply_pushes(self._push_at, angle=self._actuate(angle))
                self._push_at = None
                previews.clear()
                self._idle_jobs.clear()
                if commanded is not None:
                    ahead(angle, thrust)
                descent = self._descent(angle)
            with self._cv:
                commands = self._take_commands()
            for c in commands:
                t_arrival = max(self._sim_now(rtf, c.wall), hop.time)
                new_angle, new_thrust, reason = self._check(c)
                if reason is None:
                    new = self._descent(new_angle)
                    t_new = new.deadline
                    if t_arrival >= t_new:
                        reason = (f"late: arrived at t={t_arrival:.6f} s, after its touchdown "
                                  f"time t={t_new:.6f} s")
                if reason:
                    refused = (reason, c.value)
                    self._diagnose("sim: command", DiagnosticStatus.WARN, f"command refused: {reason}",
                                   {"stride": hop.index, "value": c.value, "topic": c.topic,
                                    "reason": reason, "angle_in_effect": angle,
                                    "thrust_in_effect": thrust}, t_arrival)
                    continue
                angle, thrust, commanded = new_angle, new_thrust, c
                margin = t_new - t_arrival
                descent = self._descent(angle)
                ahead(angle, thrust)
        self._close_window()
        self._idle_jobs.clear()
        if commanded is not None:
            return stride(angle, thrust), self._applied(angle, thrust, commanded, margin)
        reason, value = refused if refused else ("missing: no command before touchdown", None)
        return self._fallback(hop, rule, reason, value, stride(self._fallback_angle(rule), 0.0))

    def _wait_until(self, t: float, rtf: float, interrupt_on_command: bool) -> bool:
        """Real time: wait until sim time t is due; False at once if interrupt_on_command
        and a command of the open window is waiting."""
        if self._anchor is None:
            self._anchor = (time.monotonic(), max(self._last_clock, self._hopper.time))
        wall0, sim0 = self._anchor
        due = wall0 + (t - sim0) / rtf
        while self._idle_jobs and due - time.monotonic() >= IDLE_MARGIN:
            self._idle_jobs.popleft()()
        with self._cv:
            while True:
                self._check_control()
                if self._push_due(t):
                    self._push_at = t
                    return False
                if interrupt_on_command and any(c.window == self._window for c in self._commands):
                    return False
                delay = due - time.monotonic()
                if delay <= 0:
                    break
                self._cv.wait(delay)
        if delay < -0.25:            # too far behind wall time to catch up: re-anchor
            self._anchor = (time.monotonic(), t)
        return True
