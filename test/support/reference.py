"""The tests' one world-frame reference of a SLIP stride: the closed-form fall to the
touchdown, the stance integrated in world coordinates with the foot pinned on its ground
(scipy's solve_ivp, DOP853, tight tolerances; none of the package's integrators), liftoff
at the rest length and the ballistic rise to the next apex.  With a thrust u the rest
length becomes l0 (1 + u) at the maximum compression (the leg length's minimum, a solver
event) and the stance goes on from there to the leg's new rest length (at once where the
leg is already longer).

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
    thrust: float = 0.0,
) -> WorldStride:
    """The stride from the apex (speed vx, height z) with the leg at ``gamma`` (rad from the
    vertical) onto the ground at height ``ground`` (the datum of z), the spring
    k (rest - l) per unit mass ``k_over_m``, rest l0 and from the maximum compression
    l0 (1 + ``thrust``)."""
    l0, g = leg_length, gravity
    t_td = math.sqrt(2.0 * (z - l0 * math.cos(gamma) - ground) / g)
    foot = vx * t_td + l0 * math.sin(gamma)
    unit = math.sqrt(l0 / g)  # the time unit

    def rhs(rest):
        def f(t, s):
            dx, dz = s[0] - foot, s[1] - ground
            leg = math.hypot(dx, dz)
            k = k_over_m * (rest - leg) / leg
            return [s[2], s[3], k * dx, k * dz - g]

        return f

    def lift(rest):
        def f(t, s):
            return math.hypot(s[0] - foot, s[1] - ground) - rest

        f.terminal, f.direction = True, 1  # l rising through the rest length
        return f

    def turn(t, s):  # l dl/dt rising through 0: the leg's shortest
        return (s[0] - foot) * s[2] + (s[1] - ground) * s[3]

    turn.terminal, turn.direction = True, 1

    def integrate(state, t0, rest, event):
        return solve_ivp(
            rhs(rest),
            (t0, t0 + 10.0 * unit),
            state,
            method="DOP853",
            rtol=1e-12,
            atol=1e-13,
            events=event,
            first_step=1e-7 * unit,
            dense_output=True,
        )

    start = [vx * t_td, z - 0.5 * g * t_td**2, vx, -g * t_td]
    if thrust == 0.0:
        sol = integrate(start, t_td, l0, lift(l0))
        t_lo, lo, state = float(sol.t_events[0][-1]), sol.y_events[0][-1], sol.sol
    else:
        first = integrate(start, t_td, l0, turn)
        t_sw, sw = float(first.t_events[0][-1]), first.y_events[0][-1]
        rest = l0 * (1.0 + thrust)
        if math.hypot(sw[0] - foot, sw[1] - ground) >= rest:  # longer already: leaves at once
            t_lo, lo, state = t_sw, sw, first.sol
        else:
            second = integrate(sw, t_sw, rest, lift(rest))
            t_lo, lo = float(second.t_events[0][-1]), second.y_events[0][-1]

            def state(t, first=first.sol, second=second.sol, t_sw=t_sw):
                t = np.asarray(t, dtype=float)
                return np.where(t <= t_sw, first(np.minimum(t, t_sw)), second(np.maximum(t, t_sw)))

    xl, zl, vxl, vzl = lo
    return WorldStride(
        t_touchdown=t_td,
        foot_x=foot,
        t_liftoff=t_lo,
        liftoff=(xl, zl, vxl, vzl),
        apex_speed=vxl,
        apex_height=zl + vzl * vzl / (2.0 * g),
        state=state,
    )
