"""What the sim's stepping thread waits on: one condition, and the stop and reset requests
that interrupt whatever it waits for (a command, the real-time pacing, the start gate)."""

from __future__ import annotations

import threading

__all__ = ["Control", "Interrupted", "ResetRequest"]


class Interrupted(Exception):
    """A stop or reset was requested while the stepping thread published or waited."""


class ResetRequest:
    """A /sim/reset handed to the stepping thread: ``done`` is set once it took it, with
    ``ok`` and ``message`` its answer."""

    def __init__(self):
        self.done = threading.Event()
        self.ok = False
        self.message = ""


class Control:
    """The condition ``cv`` the stepping thread waits on (everything handed to it notifies
    it: commands, pushes, requests), and the stop and reset requests.  Read and change
    the requests with ``cv`` held."""

    def __init__(self):
        self.cv = threading.Condition()
        self.stop_requested = False
        self.reset_request: ResetRequest | None = None

    def check(self) -> None:
        """Raise :class:`Interrupted` if a stop or reset is pending (lock held or not)."""
        if self.stop_requested or self.reset_request is not None:
            raise Interrupted

    def request_stop(self) -> None:
        with self.cv:
            self.stop_requested = True
            self.cv.notify_all()

    def request_reset(self) -> ResetRequest:
        request = ResetRequest()
        with self.cv:
            self.reset_request = request
            self.cv.notify_all()
        return request

    def take_reset(self) -> ResetRequest | None:
        """The pending reset request, now taken (call with ``cv`` held)."""
        request, self.reset_request = self.reset_request, None
        return request

    def wait_for_stop(self, timeout: float) -> None:
        """Wait up to ``timeout`` s of wall time, less if a stop is requested."""
        with self.cv:
            self.cv.wait_for(lambda: self.stop_requested, timeout)
