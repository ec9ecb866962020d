"""The planner node's runs: a /sim/reset starts a new run (planner.Planner's docstring,
"A new run"), and the datum of a run's apex heights (a mixin of ``planner.Planner``)."""
from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticStatus

__all__ = ["PlannerRuns"]


class PlannerRuns:
    """The node provides _state, _start_behavior, _next, _ahead, _memo, _terrain and the
    rest of planner.Planner's run state."""

    def _new_run(self, why: str) -> None:
        """A new run (a /sim/reset): what was planned is dropped and the behaviour given at
        start is taken up again from the run's first apex it can be planned from; said in
        the log and on /diagnostics ("planner: reset")."""
        self._next = self._ahead = None
        self._memo.clear()
        self._last_liftoff = None
        self._stance_ground = 0.0                  # the run starts above the world datum
        self._fresh_run = True
        before = self._state.label
        start = self._start_behavior
        self._start_request = None if start == "run" else start
        self._start_refusal = None
        self._state = self._new_state("run")       # until the start behaviour can be planned
        if self.get_parameter("behavior").value != start:
            self._set_behavior_parameter(start)
        self._publish_behavior(start)
        message = (f"new run ({why}): the plan of {before} is dropped; back to the start behaviour "
                   f"{start}, planned from the run's first apex")
        self.get_logger().info(message)
        self._diagnose(DiagnosticStatus.OK, "planner: reset", message,
                       {"dropped_behavior": before, "start_behavior": start})

    def _notice_restart(self, x: float) -> None:
        """An apex back at x = 0 (the sim's start apex after a reset) before the reset's
        /slip/robot arrived begins the new run here."""
        restarted = (x == 0.0 and self._last_x is not None and self._last_x != 0.0
                     and not self._fresh_run)
        self._stream_restart = False
        if restarted:
            self._new_run("the apex stream restarted at x = 0")
            self._stream_restart = True
        self._fresh_run = False
        self._last_x = x

    def _stance(self, x: float) -> float:
        """The ground (m) of the stance before the apex at x: the one the last command's
        foot landed on; unknown (a stride without the planner's command): the ground under x."""
        if self._stance_ground is not None:
            return self._stance_ground
        return 0.0 if self._terrain is None else float(self._terrain.height(x))
