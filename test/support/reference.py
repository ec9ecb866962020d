"""The tests' one world-frame reference of a SLIP stride: the closed-form fall to the
touchdown, the stance integrated in world coordinates with the foot pinned on its ground
(scipy's solve_ivp, DOP853, tight tolerances; none of the package's integrators), liftoff
at the rest length and the ballistic rise to the next apex.

Any consistent units: non-dimensional (``k_over_m`` = R, ``leg_length`` = ``gravity`` = 1,
the defaults) or SI (k/m in 1/s^2, m, m/s^2).  Imported as ``from support.reference import ...``
(test/ is on the path, as for conftest).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.integrate import solve_ivp

__all__ = ["WorldStride", "world_stride"]


@dataclass(frozen=True)
class WorldStride:
    """One stride from an apex at x = 0 (times from that apex)."""

    t_touchdown: float
    foot_x: float
    t_liftoff: float
    liftoff: tuple  # (x, z, vx, vz) at the liftoff
    apex_speed: float  # the next apex
    apex_height: float
    state: Callable[[np.ndarray], np.ndarray]  # (x, z, vx, vz) in stance at times (rows)


def world_stride(
    vx: float,
    z: float,
    gamma: float,
    ground: float = 0.0,
    *,
    k_over_m: float,
    leg_length: float = 1.0,
    gravity: float = 1.0,
) -> WorldStride:
    """The stride from the apex (speed vx, height z) with the leg at ``gamma`` (rad from the
    vertical) onto the ground at height ``ground`` (the datum of z), the spring
    k (l0 - l) per unit mass ``k_over_m``."""
    l0, g = leg_length, gravity
    t_td = math.sqrt(2.0 * (z - l0 * math.cos(gamma) - ground) / g)
    foot = vx * t_td + l0 * math.sin(gamma)

    def rhs(t, s):
        dx, dz = s[0] - foot, s[1] - ground
        leg = math.hypot(dx, dz)
        f = k_over_m * (l0 - leg) / leg
        return [s[2], s[3], f * dx, f * dz - g]

    def lift(t, s):
        return math.hypot(s[0] - foot, s[1] - ground) - l0

    lift.terminal, lift.direction = True, 1  # l rising through l0: not the touchdown
    unit = math.sqrt(l0 / g)  # the time unit
    start = [vx * t_td, z - 0.5 * g * t_td**2, vx, -g * t_td]
    sol = solve_ivp(
        rhs,
        (t_td, t_td + 10.0 * unit),
        start,
        method="DOP853",
        rtol=1e-12,
        atol=1e-13,
        events=lift,
        first_step=1e-7 * unit,
        dense_output=True,
    )
    xl, zl, vxl, vzl = sol.y_events[0][-1]
    return WorldStride(
        t_touchdown=t_td,
        foot_x=foot,
        t_liftoff=float(sol.t_events[0][-1]),
        liftoff=(xl, zl, vxl, vzl),
        apex_speed=vxl,
        apex_height=zl + vzl * vzl / (2.0 * g),
        state=sol.sol,
    )
