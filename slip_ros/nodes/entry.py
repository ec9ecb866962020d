"""The executables' entry points: a stop signal that lands while one still imports ends it.

A node's modules take a second or more to import (rclpy, scipy, numba); a Ctrl-C or a
SIGTERM in that time ends the process at once with exit status 0 and no traceback:
nothing is open yet.  ``run_node`` puts its own handlers in before anything opens.

The sim and the bringup, which integrate every stride with the scalar stride map, start
importing its integrator, scipy.integrate, in a thread of their own first thing
(``model.stride.preload_integrator``): it is ready by their first stride instead of
holding their start up.  The planner preloads it once its stance kernel is ready
(``nodes.planner.kernel``): beside the kernel's load it held the planner's start up by
about 1.3 s under ``ros2 launch`` (three threads sharing the GIL), while after the kernel
(numba loads much of what scipy.integrate needs) it takes 0.3 s of CPU instead of 0.8.
"""

from __future__ import annotations

import importlib
import os
import signal

__all__ = [
    "quiet_import",
    "NODE_MODULES",
    "INTEGRATING",
    "sim",
    "planner",
    "recorder",
    "replay",
    "bringup",
]

#: each executable's module holding its ``main(args=None, prog=None)``
NODE_MODULES = {
    "sim": "slip_ros.nodes.sim.process",
    "planner": "slip_ros.nodes.planner.process",
    "recorder": "slip_ros.nodes.recorder.process",
    "replay": "slip_ros.nodes.replay",
    "bringup": "slip_ros.nodes.bringup",
}
#: the executables' modules whose processes integrate strides (scipy.integrate preloaded)
INTEGRATING = {NODE_MODULES[name] for name in ("sim", "bringup")}


def _nothing_open(signum, frame) -> None:
    os._exit(0)


def quiet_import(module: str):
    """MODULE imported with SIGINT and SIGTERM ending the process at once (exit 0); for an
    executable in INTEGRATING, scipy.integrate is imported beside it."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _nothing_open)
    if module in INTEGRATING:
        from ..model.stride import preload_integrator

        preload_integrator()
    return importlib.import_module(module)


def _run(name: str) -> int:
    return quiet_import(NODE_MODULES[name]).main()


def sim() -> int:
    return _run("sim")


def planner() -> int:
    return _run("planner")


def recorder() -> int:
    return _run("recorder")


def replay() -> int:
    return _run("replay")


def bringup() -> int:
    return _run("bringup")
