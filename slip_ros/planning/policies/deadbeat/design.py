"""The deadbeat stride solve: the touchdown angle and thrust whose stride from an apex
returns to the nominal apex (v*, y*) above the ground it lands on.

A stride starts at the apex (v, y0) above the ground its foot lands on (y0 = y* - d after
a level change d from a nominal apex) and must end at (v*, y*) above that ground: two
targets, two unknowns (gamma, u).  The energy target fixes the thrust at every angle: the
stance is conservative up to the maximum compression (leg length l_min(gamma), the same
for any u) and after it, so the apex energy changes by exactly

    dE(u) = R/2 [(1 + u - l_min)^2 - (1 - l_min)^2]        (model.dynamics)

and u(gamma) = model.dynamics.thrust_for_energy(y* + v*^2/2 - y0 - v^2/2, l_min, R).  The
speed target is then one root in gamma of v'(gamma, u(gamma)) - v* (bracketed on
ANGLE_GRID, the falling crossing nearest the nominal angle, refined by the Illinois method
of planning.roots), and the height target holds by energy.  With a thrust limit the
thrust is held at the limit where u(gamma) is beyond it (``limit``): the angle still
returns the nominal speed and the energy falls short (a height error).

:func:`design_range`: the interval of level changes d around 0 over which the nominal
apex's deadbeat stride is feasible: |u| <= max_thrust (the actuator), friction ratio <=
cof (the cone) and an ok stride (a root exists; the apex above the leg); each end located
by bisection to DESIGN_XTOL, or the requested span.

Units: non-dimensional (lengths l0, speeds sqrt(g l0), time sqrt(l0/g), angles rad from
the vertical, + = foot ahead; the nominal run is in +x).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ....model.batch import stride_batch
from ....model.dynamics import thrust_for_energy
from ....model.outcome import Outcome
from ....model.robot import MAX_THRUST
from ...roots import find_brackets, refine_brackets

__all__ = [
    "Solution",
    "solve_strides",
    "solve_levels",
    "design_range",
    "END_REASONS",
    "DESIGN_SPAN",
    "DESIGN_XTOL",
    "ANGLE_GRID",
]

#: the requested design range, +- l0 of level change (the range may end before it)
DESIGN_SPAN = 1.2
#: bisection tolerance of the design range's ends (l0)
DESIGN_XTOL = 1e-9
#: touchdown angles bracketing the deadbeat root (rad): -30 .. 45 deg, 3 deg apart
ANGLE_GRID = np.radians(np.arange(-30.0, 45.0 + 1e-9, 3.0))
#: why a design range ends, by code
END_REASONS = {
    0: "span",  # the requested span reached
    1: "thrust",  # |u| would exceed the actuator limit max_thrust
    2: "friction",  # the stride would need a friction coefficient above cof
    3: "no_solution",  # no angle returns the stride to the nominal speed with an ok stride
}


@dataclass(frozen=True)
class Solution:
    """Deadbeat strides (1-D arrays): angle (rad, NaN where no root), thrust u (l0),
    touchdown time (sqrt(l0/g) since the apex), friction ratio (the CoF the stride needs),
    next-apex errors (speed, height: minus the nominal, above the landing ground) on the
    batch map, ``ok`` (a root with an ok stride) and ``held`` (the thrust held at the limit)."""

    angle: np.ndarray
    thrust: np.ndarray
    time: np.ndarray
    friction: np.ndarray
    speed_error: np.ndarray
    height_error: np.ndarray
    ok: np.ndarray
    held: np.ndarray

    def limit(self, max_thrust: float, cof: float) -> np.ndarray:
        """Per stride the END_REASONS code of the limit it breaks (0: none)."""
        with np.errstate(invalid="ignore"):
            code = np.where(self.friction > cof, 2, 0)
            code = np.where(np.abs(self.thrust) > max_thrust, 1, code)
        return np.where(self.ok, code, 3)


def _thrust(v, y0, gamma, dE, R, limit):
    """u(gamma) of the energy target (NaN where the stride does not reach its maximum
    compression, or no thrust within MAX_THRUST gives dE and there is no limit), held at
    +-limit beyond it; and whether it was held."""
    b = stride_batch(v, y0, gamma, R, np.inf, 0.0)
    reach = np.isfinite(b.max_compression) & (b.outcome != Outcome.STUMBLE)
    reach &= b.outcome != Outcome.UNLOADED_TOUCHDOWN
    u = thrust_for_energy(dE, 1.0 - np.where(reach, b.max_compression, 0.0), R)
    if limit is None:
        return np.where(reach & (np.abs(u) <= MAX_THRUST), u, np.nan), np.zeros(u.shape, bool)
    u = np.where(np.isnan(u), -limit, u)  # not even leaving at once dumps dE: the most out
    held = np.abs(u) > limit
    return np.where(reach, np.clip(u, -limit, limit), np.nan), held & reach


def _residual(v, y0, gamma, dE, v_target, R, limit):
    """v'(gamma, u(gamma)) - v_target (NaN: no ok stride)."""
    u, _ = _thrust(v, y0, gamma, dE, R, limit)
    live = np.isfinite(u) & (y0 - np.cos(gamma) > 0)
    out = np.full(np.shape(u), np.nan)
    if live.any():
        b = stride_batch(v[live], y0[live], gamma[live], R, np.inf, u[live])
        out[live] = np.where(b.outcome == Outcome.OK, b.apex_speed - v_target, np.nan)
    return out


def solve_strides(v, y0, v_target, y_target, R, near, limit=None) -> Solution:
    """The deadbeat strides from the apexes (v, y0) above their landing ground (arrays,
    broadcast) to (v_target, y_target) above it (module docstring); ``near`` the angle
    (rad) whose root is taken where there are several; ``limit`` the thrust limit the
    thrust is held at (None: none, MAX_THRUST the stride maps')."""
    v, y0 = (np.asarray(a, dtype=float).ravel() for a in np.broadcast_arrays(v, y0))
    dE = y_target + 0.5 * v_target**2 - y0 - 0.5 * v * v
    n, m = v.size, ANGLE_GRID.size

    def rows(a):
        return np.repeat(a, m)

    G = np.tile(ANGLE_GRID, n)
    H = _residual(rows(v), rows(y0), G, rows(dE), v_target, R, limit).reshape(n, m)
    angle = np.full(n, np.nan)
    br = find_brackets(H)
    if br.size:
        br = br[H[br[:, 0], br[:, 1]] > 0]  # v' falls through the target as the angle grows
    if br.size:
        mid = 0.5 * (ANGLE_GRID[br[:, 1]] + ANGLE_GRID[br[:, 1] + 1])
        br = br[np.lexsort((np.abs(mid - near), br[:, 0]))]
        first = np.ones(br.shape[0], dtype=bool)
        first[1:] = br[1:, 0] != br[:-1, 0]
        r, j = br[first, 0], br[first, 1]

        def fun(x, idx):
            k = r[idx]
            return _residual(v[k], y0[k], x, dE[k], v_target, R, limit)

        a, b = ANGLE_GRID[j], ANGLE_GRID[j + 1]
        x, _, conv = refine_brackets(fun, a, b, H[r, j], H[r, j + 1], 1e-15, 1e-14, 100)
        angle[r[conv]] = x[conv]
    return _evaluate(v, y0, dE, angle, v_target, y_target, R, limit)


def _evaluate(v, y0, dE, angle, v_target, y_target, R, limit) -> Solution:
    """The Solution of the angles found (NaN: none) on the batch map."""
    n = v.size
    found = np.isfinite(angle)
    u, held = np.full(n, np.nan), np.zeros(n, dtype=bool)
    if found.any():
        u[found], held[found] = _thrust(v[found], y0[found], angle[found], dE[found], R, limit)
    live = found & np.isfinite(u)
    t, fr, ev, eh = (np.full(n, np.nan) for _ in range(4))
    ok = np.zeros(n, dtype=bool)
    if live.any():
        g = angle[live]
        t[live] = np.sqrt(2.0 * (y0[live] - np.cos(g)))
        b = stride_batch(v[live], y0[live], g, R, np.inf, u[live])
        fr[live] = b.friction_ratio
        ev[live] = b.apex_speed - v_target
        eh[live] = b.apex_height - y_target
        ok[np.flatnonzero(live)[b.outcome == Outcome.OK]] = True
    return Solution(angle, u, t, fr, ev, eh, ok, held)


def solve_levels(speed: float, height: float, levels, R: float, near: float, limit=None):
    """The deadbeat strides of the nominal apex (speed, height) after level changes
    ``levels`` (l0; the apex y* - d above the new ground) back to the nominal."""
    d = np.atleast_1d(np.asarray(levels, dtype=float))
    return solve_strides(np.full(d.size, float(speed)), height - d, speed, height, R, near, limit)


def design_range(
    speed: float,
    height: float,
    R: float,
    cof: float,
    max_thrust: float,
    near: float,
    span: tuple = (DESIGN_SPAN, DESIGN_SPAN),
    step: float = 0.02,
) -> tuple[tuple[float, int], tuple[float, int]]:
    """The design range's ends ((d_low, reason), (d_high, reason)) of the nominal apex
    (speed, height): on a grid of ``step`` from 0 outwards to -span[0] and +span[1] (l0)
    the first level that
    breaks a limit, then bisection between it and the last feasible one to DESIGN_XTOL;
    reason the END_REASONS code (0: the span reached).  ValueError when the nominal stride
    itself (d = 0) is infeasible."""

    def grid(reach):  # step or finer, the last point at the reach
        n = max(1, int(np.ceil(reach / step)))
        return np.linspace(reach / n, reach, n)

    levels = np.concatenate(([0.0], grid(span[1]), -grid(span[0])))
    code = solve_levels(speed, height, levels, R, near).limit(max_thrust, cof)
    if code[0]:
        raise ValueError(
            f"the nominal apex ({speed:g}, {height:g}) (non-dimensional) has no feasible flat "
            f"stride back to itself: {END_REASONS[int(code[0])]}"
        )
    ends = []
    for side, reach in ((-1.0, span[0]), (1.0, span[1])):
        sel = np.flatnonzero(np.sign(levels) == side)
        sel = sel[np.argsort(np.abs(levels[sel]))]
        bad = np.flatnonzero(code[sel] != 0)
        if bad.size == 0:
            ends.append((side * float(reach), 0))
            continue
        k = int(bad[0])
        good_d = 0.0 if k == 0 else float(levels[sel[k - 1]])
        bad_d, reason = float(levels[sel[k]]), int(code[sel[k]])
        while abs(bad_d - good_d) > DESIGN_XTOL:
            mid = 0.5 * (good_d + bad_d)
            c = int(solve_levels(speed, height, [mid], R, near).limit(max_thrust, cof)[0])
            if c:
                bad_d, reason = mid, c
            else:
                good_d = mid
        ends.append((good_d, reason))
    return ends[0], ends[1]
