"""1st-order fixed points of the apex return map (paper Sect. III).

For an apex (speed, height) a touchdown angle is a 1st-order fixed point when the next
apex equals this one: same height and the same signed speed.  By energy conservation
equal speed implies equal height, so the root function is v_next(gamma) - v.  Friction is
checked after detection, as in the paper: every root is reported with its friction ratio.
Non-dimensional units; angles in rad from the vertical.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.batch import stride_batch
from ..model.robot import Robot
from .roots import find_brackets, refine_brackets

__all__ = [
    "DEFAULT_ANGLES",
    "FixedPoints",
    "fixed_points",
    "fixed_point_angles",
    "fixed_point_angles_si",
]

#: touchdown angles searched (rad): -80 deg .. 80 deg in 0.5 deg steps
DEFAULT_ANGLES = np.radians(np.arange(-80.0, 80.0 + 1e-9, 0.5))


@dataclass
class FixedPoints:
    """Every fixed point found: ``index`` (k, ndim) into the broadcast input shape, and per
    root its angle (rad), liftoff angle (rad), friction ratio (CoF needed) and
    ``residual`` = v_next - v."""

    index: np.ndarray
    angle: np.ndarray
    liftoff_angle: np.ndarray
    friction_ratio: np.ndarray
    residual: np.ndarray

    def feasible(self, cof: float) -> np.ndarray:
        return self.friction_ratio <= cof

    def at(self, *index) -> np.ndarray:
        """Angles (sorted) of the fixed points at one input index."""
        sel = np.all(self.index == np.asarray(index, dtype=int), axis=1) if self.index.size else []
        return np.sort(self.angle[sel]) if len(sel) else np.empty(0)


def fixed_points(speed, height, R, angles: np.ndarray = DEFAULT_ANGLES) -> FixedPoints:
    """All 1st-order fixed points for arrays of apex states and stiffnesses.

    speed, height, R broadcast to a shape S; every touchdown angle of ``angles`` is tried
    for every element (one batch stride map over S x len(angles)), sign changes of
    v_next - v are bracketed and all brackets refined together.
    """
    v, y, r = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (speed, height, R)))
    shape = v.shape
    v, y, r = (np.atleast_1d(a) for a in (v, y, r))
    grid = stride_batch(v[..., None], y[..., None], angles, r[..., None])
    resid = grid.apex_speed - v[..., None]
    br = find_brackets(resid)
    cell, j = tuple(br[:, :-1].T), br[:, -1]
    vk, yk, rk = v[cell], y[cell], r[cell]

    def fun(x, i):
        return stride_batch(vk[i], yk[i], x, rk[i]).apex_speed - vk[i]

    lo, hi = angles[j], angles[j + 1]
    x, fx, conv = refine_brackets(fun, lo, hi, resid[cell + (j,)], resid[cell + (j + 1,)])
    x, fx, idx = x[conv], fx[conv], br[conv, :-1]
    final = stride_batch(vk[conv], yk[conv], x, rk[conv])
    return FixedPoints(
        index=idx[:, : len(shape)],
        angle=x,
        liftoff_angle=final.liftoff_angle,
        friction_ratio=final.friction_ratio,
        residual=fx,
    )


def fixed_point_angles(
    speed: float, height: float, R: float, angles: np.ndarray = DEFAULT_ANGLES
) -> list[float]:
    """Fixed-point touchdown angles (rad, ascending) for one non-dimensional apex."""
    fp = fixed_points(speed, height, R, angles)
    return sorted(float(a) for a in fp.angle)


def fixed_point_angles_si(robot: Robot, speed: float, height: float) -> list[float]:
    """Fixed-point touchdown angles (deg, ascending) for an apex in m/s and m; ValueError
    for an apex outside the stride map's limits (Robot.check_apex)."""
    robot.check_apex(speed, height)
    return [
        math.degrees(a)
        for a in fixed_point_angles(
            speed / robot.velocity_scale, height / robot.leg_length, robot.R
        )
    ]
