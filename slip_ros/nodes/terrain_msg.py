"""/slip/terrain (nav_msgs/Path) <-> model.Terrain: the sim publishes the ground profile,
the planner reads it back; and ``set_stamp``, the sim time of a message's stamp.

The message: frame world, poses at (x, 0, z), orientation identity, each step as two
poses at its x (the height before it, then after it), from PROFILE_MARGIN leg lengths
before the first step (or x = 0) to as many after the last (beyond them the ground keeps
the end heights).  Flat ground: two poses at its height.
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path

from ..model.terrain import Terrain

__all__ = [
    "terrain_message",
    "terrain_from_message",
    "terrain_profile",
    "set_stamp",
    "PROFILE_MARGIN",
]

#: leg lengths of ground /slip/terrain shows beyond the first and last step
PROFILE_MARGIN = 20.0


def set_stamp(stamp, t: float) -> None:
    """Set a builtin_interfaces/Time in place to t s (rounded to the ns)."""
    ns = int(round(t * 1e9))
    stamp.sec, stamp.nanosec = divmod(ns, 1_000_000_000)


def terrain_profile(terrain: Terrain, x_lo: float, x_hi: float) -> list[tuple[float, float]]:
    """The ground over [x_lo, x_hi] as a polyline (x, z) (m): each step inside it as two
    points at its x, the height before it and after it."""
    edges = terrain.edges
    inside = np.flatnonzero((edges > x_lo) & (edges < x_hi))
    z_lo = float(terrain.height(x_lo))
    points = [(float(x_lo), z_lo)]
    before = z_lo
    for k in inside.tolist():
        x, after = float(edges[k]), float(terrain.heights[k])
        points += [(x, before), (x, after)]
        before = after
    points.append((float(x_hi), before))
    return points


def terrain_message(terrain: Terrain | None, leg_length: float, t: float) -> Path:
    """/slip/terrain: the profile of ``terrain`` (m; None: flat at 0) as a nav_msgs/Path
    stamped t s (module docstring); ``leg_length`` (m) scales the margins."""
    margin = PROFILE_MARGIN * leg_length
    if terrain is None or terrain.edges.size == 0:
        base = 0.0 if terrain is None else terrain.base
        lo, hi = -margin, margin
        points = [(lo, base), (hi, base)]
    else:
        lo = min(0.0, float(terrain.edges[0])) - margin
        hi = max(0.0, float(terrain.edges[-1])) + margin
        points = terrain_profile(terrain, lo, hi)
    msg = Path()
    msg.header.frame_id = "world"
    set_stamp(msg.header.stamp, t)
    poses = []
    for x, z in points:
        p = PoseStamped()
        p.header = msg.header
        p.pose.position.x, p.pose.position.z = float(x), float(z)
        p.pose.orientation.w = 1.0
        poses.append(p)
    msg.poses = poses
    return msg


def terrain_from_message(msg: Path) -> Terrain:
    """The Terrain (m) of a /slip/terrain message (``Terrain.from_profile`` of its poses'
    x and z).  ValueError if the poses are not such a profile."""
    return Terrain.from_profile((p.pose.position.x, p.pose.position.z) for p in msg.poses)
