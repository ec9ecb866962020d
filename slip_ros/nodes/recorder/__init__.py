"""The recorder node: every slip_ros topic into a rosbag2-compatible MCAP bag.

Its parts, each handed what it uses: :mod:`.params` (parameters and command line),
:mod:`.topics` (the topics to record, their book-keeping), :mod:`.clock` (the recording
clock), :mod:`.subscriptions`, :mod:`.intake` (the thread that takes the messages),
:mod:`.writer` (the thread that writes the bag), :mod:`.report` (losses and clock
restarts); :mod:`.node` composes them, :mod:`.process` runs it.  The names below are
imported when first used, so that the parts without ROS (:mod:`.topics`,
:mod:`.clock`) import without rclpy.
"""

from __future__ import annotations

from ...lazy import lazy_exports

__all__ = ["Recorder", "main", "default_output", "bag_qos", "message_class", "RECORDING_KEY"]

_HOMES = {
    "Recorder": "node",
    "default_output": "node",
    "RECORDING_KEY": "node",
    "main": "process",
    "bag_qos": "intake",
    "message_class": "topics",
}

__getattr__, __dir__ = lazy_exports(__name__, _HOMES)
