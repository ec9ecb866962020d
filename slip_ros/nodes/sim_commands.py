"""The sim's commands: one window per apex, the arbitration of what arrives in it.

A command belongs to the stride whose apex was published last before it arrived (its
window).  Lock-step: the stepping thread waits up to command_timeout wall seconds after
the apex for a valid command.  Real time: during the descent the leg shows the angle in
effect and a valid command applies if it arrives (in sim time) before the touchdown it
would give.  A NaN, infinite or out-of-range command is reported and ignored, so a valid
one later in the same window still applies; commands after the applied one, and those
that arrive after their stride was decided (reported at the next apex), are ignored.
Missing or refused: the fallback rule's angle, reported on /diagnostics.
"""
from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticStatus

from ..model.hopper import Hopper, StrideTimeline
from .sim_params import check_command

__all__ = ["Command", "CommandArbitration"]


@dataclass
class Command:
    value: float
    window: int | None   # apex window it arrived in (None: no window open)
    wall: float          # time.monotonic() at arrival


class CommandArbitration:
    """The command half of :class:`slip_ros.nodes.sim.SlipSim` (a mixin).

    The node provides ``_cv`` (the condition of the stepping thread), ``_hopper``,
    ``_stream``, ``_anchor`` ((wall, sim) of the real-time pacing), ``_last_clock``,
    ``_p(name)``, ``_check_control()``, ``_play(...)`` and ``_diagnose(...)``; :meth:`_init_commands` sets up the rest.
    """

    def _init_commands(self) -> None:
        self._commands: deque[Command] = deque()
        self._window: int | None = None          # open command window (apex token)
        self._window_counter = 0

    def _on_command(self, msg) -> None:
        with self._cv:
            self._commands.append(Command(float(msg.data), self._window, time.monotonic()))
            self._cv.notify_all()

    def _publish_apex(self, open_window: bool) -> None:
        """Report commands that missed their window, open the next one, publish the apex."""
        with self._cv:
            stale = list(self._commands)
            self._commands.clear()
            self._window_counter += 1
            self._window = self._window_counter if open_window else None
        for c in stale:
            self._diagnose("sim: command", DiagnosticStatus.WARN, "late command ignored",
                           {"value": c.value, "stride": self._hopper.index - 1,
                            "reason": "arrived after the touchdown of the stride it was sent "
                                      "for had been decided"},
                           self._hopper.time)
        self._apex_published = True
        apex = self._hopper.apex
        self._stream.clock(apex.time)
        self._stream.event(apex, orientation=False)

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
                    reason = check_command(c.value)
                    if reason is None:
                        applied = c.value
                    else:
                        refused = (reason, c.value)
                        self._diagnose("sim: command", DiagnosticStatus.WARN,
                                       f"command refused: {reason}",
                                       {"stride": hop.index, "value": c.value, "reason": reason},
                                       hop.time)
                if applied is not None:
                    break
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    break
                self._cv.wait(remaining)
            self._window = None
        for c in extra:
            self._diagnose("sim: command", DiagnosticStatus.WARN, "extra command ignored",
                           {"stride": hop.index, "value": c.value,
                            "reason": "another command of this apex was applied"}, hop.time)
        if applied is not None:
            return hop.preview(applied), self._applied(applied)
        rule = self._p("fallback")
        if refused is not None:
            reason, value = refused
            return self._fallback(hop, rule, f"{reason} (no valid command within "
                                             f"command_timeout={timeout:g} s)", value)
        return self._fallback(hop, rule, f"missing: no command within command_timeout="
                                         f"{timeout:g} s of the apex", None)

    def _fallback(self, hop: Hopper, rule: str, reason: str, value) -> tuple[StrideTimeline, dict]:
        angle = hop.fallback_angle(rule)
        source = {"level": DiagnosticStatus.WARN, "message": f"fallback {rule} applied: {reason}",
                  "values": {"stride": hop.index, "reason": reason, "fallback": rule,
                             "applied_angle": angle, "applied_angle_deg": math.degrees(angle)}}
        if value is not None:
            source["values"]["value"] = value
        self._diagnose("sim: command", source["level"], source["message"], source["values"], hop.time)
        return hop.preview(angle), source

    def _applied(self, value: float) -> dict:
        source = {"level": DiagnosticStatus.OK, "message": "command applied",
                  "values": {"stride": self._hopper.index, "applied_angle": value,
                             "applied_angle_deg": math.degrees(value)}}
        self._diagnose("sim: command", source["level"], source["message"], source["values"],
                       self._hopper.time)
        return source

    def _sim_now(self, rtf: float, wall: float | None = None) -> float:
        wall0, sim0 = self._anchor
        return sim0 + ((time.monotonic() if wall is None else wall) - wall0) * rtf

    def _paced_descent(self, rtf: float) -> tuple[StrideTimeline, dict]:
        """Real-time descent from the apex: commands change the angle until touchdown."""
        hop = self._hopper
        if self._anchor is None:
            self._anchor = (time.monotonic(), max(self._last_clock, hop.time))
        rule = self._p("fallback")
        angle, commanded, refused = hop.fallback_angle(rule), False, None
        descent = hop.descent(angle)
        while True:
            if self._play(descent, self._last_clock, descent.t_end, include_end=False,
                          rtf=rtf, interrupt_on_command=True):
                break                                     # reached touchdown
            with self._cv:
                commands = self._take_commands()
            for c in commands:
                t_arrival = max(self._sim_now(rtf, c.wall), hop.time)
                reason = check_command(c.value)
                if reason is None:
                    new = hop.descent(c.value)
                    t_new = math.inf if new.stumbles else new.touchdown_time
                    if t_arrival >= t_new:
                        reason = (f"late: arrived at t={t_arrival:.6f} s, after its touchdown "
                                  f"time t={t_new:.6f} s")
                if reason:
                    refused = (reason, c.value)
                    self._diagnose("sim: command", DiagnosticStatus.WARN, f"command refused: {reason}",
                                   {"stride": hop.index, "value": c.value, "reason": reason,
                                    "angle_in_effect": angle}, t_arrival)
                    continue
                angle, commanded = c.value, True
                descent = hop.descent(angle)
        self._close_window()
        if commanded:
            return hop.preview(angle), self._applied(angle)
        reason, value = refused if refused else ("missing: no command before touchdown", None)
        return self._fallback(hop, rule, reason, value)

    def _wait_until(self, t: float, rtf: float, interrupt_on_command: bool) -> bool:
        """Real time: wait until sim time t is due; False at once if interrupt_on_command
        and a command of the open window is waiting."""
        if self._anchor is None:
            self._anchor = (time.monotonic(), max(self._last_clock, self._hopper.time))
        wall0, sim0 = self._anchor
        due = wall0 + (t - sim0) / rtf
        with self._cv:
            while True:
                self._check_control()
                if interrupt_on_command and any(c.window == self._window for c in self._commands):
                    return False
                delay = due - time.monotonic()
                if delay <= 0:
                    break
                self._cv.wait(delay)
        if delay < -0.25:            # too far behind wall time to catch up: re-anchor
            self._anchor = (time.monotonic(), t)
        return True
