"""The planner node: one touchdown angle (or leg command) per apex, from the lookup table.

Its parts, each handed what it uses: :mod:`.params` (the parameters' declarations),
:mod:`.settings` (the parameters as a behaviour's state; the sim's robot against the
table's), :mod:`.plans` (the table's commands over the known terrain), :mod:`.runs`
(when a reset begins a new run), :mod:`.heights` (how heights are named),
:mod:`.sequencer` (the stride loop and the requests), :mod:`.outputs` (the ROS
messages); :mod:`.node` composes them, :mod:`.process` runs it.  The names below are
imported when first used, so that the parts without ROS import without rclpy.
"""

from __future__ import annotations

import importlib

__all__ = ["Planner", "main"]

_HOMES = {"Planner": "node", "main": "process"}


def __getattr__(name: str):
    if name not in _HOMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f".{_HOMES[name]}", __name__), name)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
