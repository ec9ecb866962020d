"""The deadbeat design of a nominal apex and the time schedules it gives each apex.

:class:`DeadbeatDesign` solves (planning.policies.deadbeat.design) the deadbeat stride of
the nominal apex (v*, y*) for every level change d_j of LEVELS (and the design range's
ends), and the same from apex speeds v_k = v* + SPEED_OFFSETS (the speed feedback: a
stride from (v_k, y* - d_j) back to (v*, y*)); beyond the design range the thrust is
held at +-max_thrust and the angle still returns v* (the energy falls short: a height
error, which the next stride's schedule takes as a level change).  Where no angle returns
v* the nearest solved level's angle and thrust are held.

:class:`Schedule`: for an apex of speed v, the leg angle gamma(t) and the thrust u(t) as
functions of the time t since the apex, piecewise linear through the knots (t_j,
gamma_j, u_j), interpolated linearly in v between the two speed rows around it, with
t_j = sqrt(2 (y* - d_j - cos gamma_j)) the time the foot of the nominal apex meets the
level d_j; held before the first knot and after the last.  An apex higher by h than y*
above the last stance's ground meets the level d at the time the nominal meets d - h,
the very stride the design solved for d - h: the schedule needs the apex speed only.
The foot height y* - t^2/2 - cos gamma(t) must fall strictly along the schedule (then
each level is met once, at its knot): :meth:`Schedule.falling` checks the bound
-t + sin(gamma) dgamma/dt < 0 segment by segment.

Units: non-dimensional (lengths l0, speeds sqrt(g l0), time sqrt(l0/g), angles rad, the
nominal run in +x; running in -x the angles are mirrored); :meth:`Schedule.si` converts.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ....model.flight import MAX_POINTS, ScheduleSI
from ..rules import reference_angle
from .design import DESIGN_SPAN, END_REASONS, design_range, solve_strides

__all__ = [
    "DeadbeatDesign",
    "Schedule",
    "ScheduleSI",
    "LEVELS",
    "SPEED_OFFSETS",
    "HOLD_KNOTS",
    "MAX_POINTS",
]

#: the design's level changes d_j (l0; the range's ends are added)
LEVELS = np.round(np.arange(-DESIGN_SPAN, DESIGN_SPAN + 1e-9, 0.025), 12)
#: the apex speeds of the speed feedback, v* + these (sqrt(g l0)): 0.05 apart within 0.4
#: of v*, 0.1 beyond; rows without any solved level end the range there
SPEED_OFFSETS = np.round(
    np.concatenate(
        (np.arange(-1.0, -0.4, 0.1), np.arange(-0.4, 0.4, 0.05), np.arange(0.4, 1.01, 0.1))
    ),
    12,
)
#: knots of the holds before the first design knot and after the last (contact search)
HOLD_KNOTS = (8, 24)
#: the least height of the vertical leg's foot over the highest level of the design (l0)
FOOT_CLEARANCE = 0.05


class Schedule:
    """Time schedules, one per lane: knots ``time`` (n, m) increasing, ``angle`` (rad) and
    ``thrust`` (l0) at them; piecewise linear, held outside the knots."""

    def __init__(self, time, angle, thrust):
        self.time, self.angle, self.thrust = time, angle, thrust

    @property
    def size(self) -> int:
        return self.time.shape[0]

    def knots(self, t_max):
        """(T, A, U): the knots with HOLD_KNOTS more, from the apex (t = 0) to the first and
        from the last to t_max (per lane; the last knot where t_max is before it)."""
        a, b = HOLD_KNOTS
        t0, t1 = self.time[:, :1], self.time[:, -1:]
        tm = np.maximum(np.asarray(t_max, dtype=float).reshape(-1, 1), t1)
        before = t0 * np.linspace(0.0, 1.0, a + 1)[None, :-1]
        after = t1 + (tm - t1) * np.linspace(0.0, 1.0, b + 1)[None, 1:]
        T = np.concatenate((before, self.time, after), axis=1)
        A, U = (
            np.concatenate((np.repeat(k[:, :1], a, 1), k, np.repeat(k[:, -1:], b, 1)), axis=1)
            for k in (self.angle, self.thrust)
        )
        return T, A, U

    def at(self, t):
        """(angle, thrust) of each lane at times t (n,) since the apex."""
        t = np.asarray(t, dtype=float)
        j = np.clip((self.time <= t[:, None]).sum(axis=1), 1, self.time.shape[1] - 1)
        return _lerp(self.time, self.angle, t, j), _lerp(self.time, self.thrust, t, j)

    def falling(self, height: float) -> np.ndarray:
        """Per lane whether the nominal foot height height - t^2/2 - cos gamma(t) falls
        strictly over every segment (a bound: -t_a + max sin(gamma) dgamma/dt < 0 on the
        segment [t_a, t_b]; the holds fall as -t)."""
        T, A = self.time, self.angle
        dt = np.diff(T, axis=1)
        slope = np.diff(A, axis=1) / dt
        s = np.maximum(np.sin(A[:, :-1]) * slope, np.sin(A[:, 1:]) * slope)
        return (dt > 0).all(axis=1) & (T[:, 0] > 0) & (-T[:, :-1] + s < 0).all(axis=1)

    def si(self, robot, lane: int = 0) -> ScheduleSI:
        """Lane ``lane``'s schedule in SI for ``robot`` (a first point at the apex, t = 0,
        holding the first knot)."""
        ts, l0 = robot.time_scale, robot.leg_length
        t = np.concatenate(([0.0], self.time[lane])) * ts
        a = np.concatenate((self.angle[lane, :1], self.angle[lane]))
        u = np.concatenate((self.thrust[lane, :1], self.thrust[lane]))
        return ScheduleSI(t, a, l0 * (1.0 + u))


def _lerp(T, V, t, j):
    """V of each lane at t, linear on the segment [T[:, j-1], T[:, j]], held outside."""
    rows = np.arange(T.shape[0])
    ta, tb = T[rows, j - 1], T[rows, j]
    va, vb = V[rows, j - 1], V[rows, j]
    w = np.clip((t - ta) / np.where(tb > ta, tb - ta, 1.0), 0.0, 1.0)
    return va + w * (vb - va)


@dataclass(frozen=True)
class DeadbeatDesign:
    """The deadbeat design of the nominal apex (speed, height) for a robot (R, cof,
    max_thrust); build with :meth:`build` (module docstring).

    levels (m,): the level changes d_j (l0, increasing); speeds (K,): the apex speeds
    v_k; angle, thrust (K, m): the deadbeat (or thrust-held) stride of (v_k, d_j);
    held (K, m): the thrust held at its limit; nominal: the row of v*; low, high: the
    design range's ends (d, END_REASONS code) at v*; angle0: the flat fixed-point angle."""

    speed: float
    height: float
    R: float
    cof: float
    max_thrust: float
    angle0: float
    low: tuple
    high: tuple
    levels: np.ndarray
    speeds: np.ndarray
    angle: np.ndarray
    thrust: np.ndarray
    held: np.ndarray
    nominal: int

    @classmethod
    def build(cls, speed: float, height: float, R: float, cof: float, max_thrust: float):
        """The design (cached per arguments); ValueError where the nominal apex has no
        fixed point, no feasible flat stride or a schedule whose foot height does not fall."""
        return _build(float(speed), float(height), float(R), float(cof), float(max_thrust))

    @property
    def time(self) -> np.ndarray:
        """(K, m): the time t_j at which the nominal foot of row k meets level d_j."""
        return np.sqrt(2.0 * (self.height - self.levels[None, :] - np.cos(self.angle)))

    def reason(self, end) -> str:
        return END_REASONS[int(end[1])]

    def inside(self, speed) -> np.ndarray:
        """Whether apex speeds lie on the speed rows' range (sqrt(g l0), either direction)."""
        s = np.abs(np.asarray(speed, dtype=float))
        return (s >= self.speeds[0]) & (s <= self.speeds[-1])

    def schedule(self, speed) -> Schedule:
        """The schedules of apexes with speeds ``speed`` (n,; inside(); -x: mirrored)."""
        s = np.atleast_1d(np.asarray(speed, dtype=float))
        a = np.abs(s)
        k = np.clip(np.searchsorted(self.speeds, a, side="right") - 1, 0, self.speeds.size - 2)
        w = ((a - self.speeds[k]) / (self.speeds[k + 1] - self.speeds[k]))[:, None]
        ang = (1.0 - w) * self.angle[k] + w * self.angle[k + 1]
        u = (1.0 - w) * self.thrust[k] + w * self.thrust[k + 1]
        t = np.sqrt(2.0 * (self.height - self.levels[None, :] - np.cos(ang)))
        sign = np.where(s >= 0, 1.0, -1.0)[:, None]
        # knots in time order: the highest level first
        return Schedule(t[:, ::-1], (sign * ang)[:, ::-1], u[:, ::-1])

    def nominal_schedule(self) -> Schedule:
        return self.schedule([self.speed])

    def design_levels(self) -> np.ndarray:
        """The level changes inside the design range (l0)."""
        return self.levels[(self.levels >= self.low[0]) & (self.levels <= self.high[0])]


@functools.lru_cache(maxsize=16)
def _build(speed, height, R, cof, max_thrust) -> DeadbeatDesign:
    try:
        g0 = reference_angle(speed, height, R)
    except ValueError:
        raise ValueError(
            f"deadbeat: the nominal apex ({speed:g}, {height:g}) (non-dimensional) has no "
            "1st-order fixed point"
        ) from None
    # the design range, its span cut where a leg at any angle reaches the level at the apex
    top = min(DESIGN_SPAN, height - 1.0 - FOOT_CLEARANCE)
    low, high = design_range(speed, height, R, cof, max_thrust, g0, span=(DESIGN_SPAN, top))
    levels = np.unique(np.concatenate((LEVELS[LEVELS <= top], [low[0], high[0], 0.0])))
    speeds = speed + SPEED_OFFSETS
    speeds = speeds[speeds > 0.05]  # forward rows only (-x: mirrored)
    K, m = speeds.size, levels.size
    V = np.repeat(speeds, m)
    Y = np.tile(height - levels, K)
    sol = solve_strides(V, Y, speed, height, R, g0, max_thrust)
    ang, u = sol.angle.reshape(K, m), sol.thrust.reshape(K, m)
    held = sol.held.reshape(K, m)
    ok = sol.ok.reshape(K, m)
    nominal = int(np.argmin(np.abs(speeds - speed)))
    # the speed rows: those around the nominal with a solved level
    rows = ok.any(axis=1)
    lo, hi = nominal, nominal + 1
    while lo > 0 and rows[lo - 1]:
        lo -= 1
    while hi < K and rows[hi]:
        hi += 1
    if not rows[nominal] or hi - lo < 2:
        raise ValueError(f"deadbeat: no deadbeat stride from the nominal apex speed {speed:g}")
    keep = slice(lo, hi)
    speeds, ang, u, held, ok = speeds[keep], ang[keep], u[keep], held[keep], ok[keep]
    nominal = int(np.argmin(np.abs(speeds - speed)))
    for k in range(speeds.size):  # no root: the nearest solved level's angle and thrust
        good = np.flatnonzero(ok[k])
        near = good[np.argmin(np.abs(np.arange(m)[:, None] - good[None, :]), axis=1)]
        ang[k], u[k] = ang[k, near], u[k, near]
    design = DeadbeatDesign(
        speed, height, R, cof, max_thrust, g0, low, high, levels, speeds, ang, u, held, nominal
    )
    if not design.nominal_schedule().falling(height)[0]:
        raise ValueError(
            f"deadbeat: the schedule of the nominal apex ({speed:g}, {height:g}) does not "
            "meet each level once (the foot height does not fall along it)"
        )
    return design
