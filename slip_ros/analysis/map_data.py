"""The computed part of the strides' Fig. 7 map (:mod:`.map_plot` draws it): the map on a
grid that holds every stride and its lines, strides of the stance kernel and no
matplotlib, so that `analyze` computes it where the kernel is loaded and the drawing
process draws it.

Each stride is a point (start speed |v0| m/s, touchdown angle sign(v0) gamma deg from the
vertical), mirrored when it starts backwards.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..planning.behavior_map import BehaviorMap, behavior_map, succeeding_lines
from .stride_table import StrideTable

__all__ = ["MapData", "map_data", "stride_points"]


@dataclass
class MapData:
    """The Fig. 7 map ``m``, its lines where the first stride succeeds (``lines``, by
    name), the largest speed of its grid (m/s), its angles (deg) and the obstacle height
    (m) of its dark green line."""

    m: BehaviorMap
    lines: dict
    vmax: float
    angles: np.ndarray
    obstacle_height: float


def stride_points(table: StrideTable):
    """(px, py, have, sign): each stride's point (|v0| m/s, sign(v0) gamma deg; gamma the
    touchdown angle, else the command's), whether it has one, and the sign of v0."""
    v0 = table.column("speed_mps").astype(float)
    gamma = np.where(
        np.isfinite(table.column("touchdown_deg").astype(float)),
        table.column("touchdown_deg").astype(float),
        table.column("command_deg").astype(float),
    )
    sign = np.where(v0 < 0, -1.0, 1.0)
    px, py = np.abs(v0), gamma * sign
    return px, py, np.isfinite(px) & np.isfinite(py), sign


def map_data(table: StrideTable, grid: int = 120, obstacle_height: float = 0.1) -> MapData:
    """The map for ``table``'s robot at its first start apex height, on ``grid`` x
    ``grid`` points: speeds 0 to at least 3 m/s, angles at least -20 to 60 deg, wider to
    hold every stride.  obstacle_height (m): the dark green line.  ValueError when no map
    can be made at that height."""
    r = table.robot
    vs, l0 = r.velocity_scale, r.leg_length
    px, py, have, _ = stride_points(table)
    height = float(table.column("height_m").astype(float)[0])
    vmax = max(3.0, 1.1 * float(px[have].max()) if have.any() else 3.0)
    lo_a = min(-20.0, float(py[have].min()) - 5 if have.any() else -20.0)
    hi_a = max(60.0, float(py[have].max()) + 5 if have.any() else 60.0)
    speeds = (np.arange(grid) + 0.5) * (vmax / grid)  # cells tile [0, vmax]
    angles = np.linspace(lo_a, hi_a, grid)
    m = behavior_map(r.R, height / l0, speeds / vs, np.radians(angles), r.cof, obstacle_height / l0)
    return MapData(m, succeeding_lines(m), vmax, angles, obstacle_height)
