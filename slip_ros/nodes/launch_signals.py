"""Signals from `ros2 launch` to its processes without reaping them (CPython gh-87744)."""

from __future__ import annotations

import os
import signal
import sys
from asyncio import base_subprocess

__all__ = ["signal_without_reaping"]


def _pid_signal(transport, sig: int) -> None:
    transport._check_proc()
    try:
        os.kill(transport._proc.pid, sig)
    except ProcessLookupError:  # exited: its child watcher reports how
        pass


def signal_without_reaping(cls=base_subprocess.BaseSubprocessTransport) -> bool:
    """Make asyncio's subprocess transports signal their process with ``os.kill``, as
    CPython 3.13 does.  Before 3.13 they signal through ``subprocess.Popen``, whose
    ``poll()`` reaps a process that has just exited before asyncio's child watcher can:
    launch then reports a node that finished cleanly as died, exit code 255 ("Unknown
    child process pid").  It happens when launch's shutdown signals a node that is
    already exiting (the second SIGINT after a Ctrl-C).  True if installed on ``cls``;
    False where there is nothing to mend (Windows, Python >= 3.13)."""
    if sys.platform == "win32" or sys.version_info >= (3, 13):
        return False
    cls.send_signal = lambda self, sig: _pid_signal(self, sig)
    cls.terminate = lambda self: _pid_signal(self, signal.SIGTERM)
    cls.kill = lambda self: _pid_signal(self, signal.SIGKILL)
    return True
