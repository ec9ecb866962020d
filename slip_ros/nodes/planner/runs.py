"""When a new run begins (the planner's docstring, "A new run"), without ROS.

The sim publishes its robot on /slip/robot at start and after every /sim/reset: each such
message after the first begins a new run; should the reset's first apex (back at x = 0)
come before that message, the apex begins it, and the message that follows is the same
reset, not another one.
"""

from __future__ import annotations

__all__ = ["Runs", "ROBOT_RESET", "STREAM_RESTART"]

#: why a new run began: the words of the log line and of "planner: reset"
ROBOT_RESET = "the sim was reset: a new /slip/robot"
STREAM_RESTART = "the apex stream restarted at x = 0"


class Runs:
    """Tell the /slip/robot messages and apexes that begin a new run."""

    def __init__(self):
        self.robots = 0  # /slip/robot messages received (after the first: a new run)
        self.last_x: float | None = None  # x of the last apex (m)
        self.fresh = True  # no apex yet in this run
        self._stream_restart = False  # this run was noticed on the apex stream before /slip/robot

    @property
    def since_reset(self) -> bool:
        """No apex yet since a reset (the first run's start is no reset)."""
        return self.robots > 1 and self.fresh

    def robot(self) -> str | None:
        """A /slip/robot message: why it begins a new run, or None."""
        self.robots += 1
        if self.robots == 1:
            return None
        if self._stream_restart:  # already begun at this run's first apex
            self._stream_restart = False
            return None
        self.fresh = True
        return ROBOT_RESET

    def apex(self, x: float) -> str | None:
        """An apex at ``x`` (m): why it begins a new run (an apex back at x = 0 before the
        reset's /slip/robot), or None."""
        restarted = x == 0.0 and self.last_x is not None and self.last_x != 0.0 and not self.fresh
        self._stream_restart = restarted
        self.fresh = False
        self.last_x = x
        return STREAM_RESTART if restarted else None
