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

from ...lazy import lazy_exports

__all__ = ["Planner", "main"]

_HOMES = {"Planner": "node", "main": "process"}

__getattr__, __dir__ = lazy_exports(__name__, _HOMES)
