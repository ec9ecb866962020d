"""The simulator node ``sim``: the SLIP hopper stride by stride over ROS 2 (nodes.sim.node).

Its parts, each handed what it uses in its constructor:

* :mod:`.params`: the parameters' descriptors, checks and usage; :class:`.params.Settings`,
  what a stride reads; :mod:`.node_params`: them declared on the node, read into a hopper;
* :mod:`.outputs`: the publishers, the stride's stream (:mod:`.stream`), /diagnostics
  (:mod:`.report`);
* :mod:`.commands`: the command windows and the choice among what arrives in them;
* :mod:`.world`: the terrain topic and the noise; :mod:`.pushes`: /sim/push;
* :mod:`.pacing`: lock-step and real-time pacing; :mod:`.realtime`: the real-time descent;
* :mod:`.control`: what the stepping thread waits on; :mod:`.stepping`: that thread;
* :mod:`.node` composes them (:class:`SlipSim`), :mod:`.process` runs it (:func:`main`).

The names below are imported when first used, so that the parts without a node
(params, commands, world, pushes, pacing, control) import alone.
"""

from __future__ import annotations

from ...lazy import lazy_exports

__all__ = ["SlipSim", "main", "ON_FAULT", "check_command", "robot_message"]

_HOMES = {
    "SlipSim": "node",
    "main": "process",
    "ON_FAULT": "params",
    "check_command": "params",
    "robot_message": "outputs",
}

__getattr__, __dir__ = lazy_exports(__name__, _HOMES)
