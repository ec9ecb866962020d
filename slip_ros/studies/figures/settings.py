"""What every figure is computed for: the robot and start apex, the resolutions, and the
1st-order fixed point the response figures start from."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...model.robot import Robot
from ...planning.fixed_points import fixed_points

__all__ = ["FigureSettings", "FIXED_POINT_START", "principal_fixed_points", "fixed_point_angle"]

#: start points of the paper's two-stride response figures: (speed m/s, angle deg)
FIXED_POINT_START = (1.0, 6.13)


@dataclass(frozen=True)
class FigureSettings:
    """What the figures are computed for.

    height: start apex height (m); obstacle_height: Fig. 7's dark green line (m);
    grid: Fig. 7 points per axis; fig2_grid: (n_R, n_speed) of Fig. 2; fig3_points:
    speeds of Fig. 3; energy_grid: target points per axis of the energy figure;
    table: lookup table file of the energy figure (None: the shipped one); jobs: worker
    processes of the energy figure's plans.
    """

    robot: Robot
    height: float = 0.35
    obstacle_height: float = 0.1
    grid: int = 300
    fig2_grid: tuple = (26, 50)
    fig3_points: int = 100
    dpi: int = 120
    energy_grid: int = 25
    table: str | None = None
    jobs: int = 1

    def __post_init__(self):
        if not (math.isfinite(self.height) and self.height > self.robot.leg_length):
            raise ValueError(
                f"apex height must exceed the leg length {self.robot.leg_length} m, "
                f"got {self.height!r} m"
            )
        if not (math.isfinite(self.obstacle_height) and self.obstacle_height > 0):
            raise ValueError(f"obstacle height must be positive, got {self.obstacle_height!r} m")
        if not (isinstance(self.grid, int) and self.grid >= 10):
            raise ValueError(f"grid must be an integer of at least 10, got {self.grid!r}")
        if not (isinstance(self.energy_grid, int) and self.energy_grid >= 3):
            raise ValueError(
                f"energy grid must be an integer of at least 3, got {self.energy_grid!r}"
            )
        if not (isinstance(self.jobs, int) and self.jobs >= 1):
            raise ValueError(f"jobs must be a positive integer, got {self.jobs!r}")

    @property
    def y0(self) -> float:
        """Start apex height, non-dimensional."""
        return self.height / self.robot.leg_length


def principal_fixed_points(speed, height, R, angles) -> tuple[np.ndarray, np.ndarray]:
    """Per element of broadcast(speed, height, R): the fixed-point angle nearest the
    vertical (rad, NaN if none) and its friction ratio."""
    fp = fixed_points(speed, height, R, angles)
    shape = np.broadcast_shapes(np.shape(speed), np.shape(height), np.shape(R))
    angle = np.full(shape, np.nan)
    fric = np.full(shape, np.nan)
    best = np.full(shape, np.inf)
    for idx, a, f in zip(map(tuple, fp.index), fp.angle, fp.friction_ratio, strict=True):
        if abs(a) < best[idx]:
            best[idx], angle[idx], fric[idx] = abs(a), a, f
    return angle, fric


def fixed_point_angle(settings: FigureSettings, speed: float) -> float:
    """The 1st-order fixed-point angle nearest the vertical at (speed m/s, settings.height), deg."""
    r = settings.robot
    a, _ = principal_fixed_points(
        np.array([speed / r.velocity_scale]),
        settings.y0,
        r.R,
        np.radians(np.arange(-80.0, 80.0 + 1e-9, 0.5)),
    )
    if not np.isfinite(a[0]):
        raise ValueError(
            f"no 1st-order fixed point at {speed} m/s, {settings.height} m for this robot"
        )
    return math.degrees(a[0])
