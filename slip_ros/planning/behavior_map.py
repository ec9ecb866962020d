"""The 2nd-order behaviour map of Fig. 7 (paper Sect. V, whose lines are defined below).

For a robot (R, CoF), a start apex height y0 and a grid of start speed v0 x start
touchdown angle gamma0, the first stride gives the next apex (v1, y1); the mirror rule
gamma_td,1 = -gamma_lo,0 then brings the body back to the start after the second stride.
Non-dimensional units, angles in rad.

Areas (of v1 against v0 > 0): 3 - lower and faster (v1 > v0); 2 - higher and slower
(-v0 <= v1 <= v0); 1 - backwards faster than v0 was forwards (v1 < -v0); 0 - the first
stride fails.  Lines, each a root of a stride-map quantity in gamma0 located by
refinement on the batch stride map (far below the grid spacing):

    first_order  (blue)        v1 - v0 = 0
    point_reach  (light green) v1 = 0: vertical high jump, all energy in height
    zero_mean    (orange)      v1 + v0 = 0: shuttling between two places
    obstacle     (dark green)  y1 - cos(gamma_lo,0) - h = 0 with v1 > 0: the toe clears an
                               obstacle of height h at the highest forward speed
    stumble      (black)       vertical liftoff velocity = 0.  At liftoff y_lo = cos(gamma_lo)
                               (l = l0), so the room left for the mirrored next touchdown is
                               y1 - cos(gamma_lo,0) = vy_lo^2/2: it closes exactly where the
                               body stops lifting off upwards.
    friction     (red)         friction ratio - CoF = 0
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..model.batch import StrideBatch, stride_batch
from ..model.outcome import Outcome
from .roots import find_brackets, refine_brackets

__all__ = [
    "LINES",
    "BehaviorMap",
    "behavior_map",
    "line_functions",
    "first_stride_succeeds",
    "succeeding_lines",
]

LINES = ("first_order", "point_reach", "zero_mean", "obstacle", "stumble", "friction")


@dataclass
class BehaviorMap:
    """Grid results (shape (n_speed, n_angle)) and the located lines.

    lines[name] is a (k, 3) array of (v0, gamma0, branch) rows; branch numbers the
    roots of one speed row in increasing gamma0.
    """

    R: float
    height: float
    cof: float
    obstacle_height: float
    speeds: np.ndarray
    angles: np.ndarray
    next_speed: np.ndarray
    next_height: np.ndarray
    liftoff_angle: np.ndarray
    friction_ratio: np.ndarray
    outcome: np.ndarray
    area: np.ndarray
    clearance: np.ndarray
    lines: dict = field(default_factory=dict)

    @property
    def feasible(self) -> np.ndarray:
        """Both strides possible: friction within CoF and room for the next touchdown."""
        return (self.area > 0) & (self.friction_ratio <= self.cof) & (self.clearance > 0)


def line_functions(b: StrideBatch, v0: np.ndarray, cof: float, obstacle: float) -> dict:
    """Each line's root function evaluated on a batch of first strides from speeds v0.

    NaN where the function is undefined (the stride failed, or the obstacle line's
    backward branch).
    """
    v1 = b.apex_speed
    clearance = b.apex_height - np.cos(b.liftoff_angle)  # toe height at the next apex
    with np.errstate(invalid="ignore"):
        return {
            "first_order": v1 - v0,
            "point_reach": v1,
            "zero_mean": v1 + v0,
            "obstacle": np.where(v1 > 0, clearance - obstacle, np.nan),
            "stumble": np.where(np.isfinite(b.stance_time), b.lo_vy, np.nan),
            "friction": np.where(np.isfinite(b.stance_time), b.friction_ratio - cof, np.nan),
        }


def behavior_map(
    R: float, height: float, speeds, angles, cof: float, obstacle_height: float = 0.1
) -> BehaviorMap:
    """Compute the Fig. 7 map on the grid speeds x angles (non-dim, rad).

    obstacle_height: obstacle height for the dark green line, in units of l0.
    """
    speeds = np.asarray(speeds, dtype=float)
    angles = np.asarray(angles, dtype=float)
    V, G = np.meshgrid(speeds, angles, indexing="ij")
    b = stride_batch(V, height, G, R)  # friction judged against cof below
    v1 = b.apex_speed
    lifted = np.isfinite(b.stance_time)
    area = np.zeros(V.shape, dtype=np.int8)
    with np.errstate(invalid="ignore"):
        area[lifted & (v1 > V)] = 3
        area[lifted & (v1 <= V) & (v1 >= -V)] = 2
        area[lifted & (v1 < -V)] = 1
    area[b.outcome != Outcome.OK] = 0
    funcs = line_functions(b, V, cof, obstacle_height)
    result = BehaviorMap(
        R=R,
        height=height,
        cof=cof,
        obstacle_height=obstacle_height,
        speeds=speeds,
        angles=angles,
        next_speed=v1,
        next_height=b.apex_height,
        liftoff_angle=b.liftoff_angle,
        friction_ratio=b.friction_ratio,
        outcome=b.outcome,
        area=area,
        clearance=b.apex_height - np.cos(b.liftoff_angle),
    )
    result.lines = _locate_lines(funcs, speeds, angles, height, R, cof, obstacle_height)
    return result


def _locate_lines(funcs, speeds, angles, height, R, cof, obstacle):
    """Bracket every line on the grid and refine all brackets together."""
    names, rows, cols = [], [], []
    for name in LINES:
        br = find_brackets(funcs[name])
        names += [name] * len(br)
        rows.append(br[:, 0])
        cols.append(br[:, 1])
    if not names:
        return {name: np.empty((0, 3)) for name in LINES}
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    names = np.array(names)
    v0 = speeds[rows]
    f_lo = np.array([funcs[n][r, c] for n, r, c in zip(names, rows, cols, strict=True)])
    f_hi = np.array([funcs[n][r, c + 1] for n, r, c in zip(names, rows, cols, strict=True)])

    def fun(x, i):
        b = stride_batch(v0[i], height, x, R)
        values = line_functions(b, v0[i], cof, obstacle)
        out = np.empty(i.size)
        for name in LINES:
            sel = names[i] == name
            out[sel] = values[name][sel]
        return out

    x, _, ok = refine_brackets(
        fun, angles[cols], angles[cols + 1], f_lo, f_hi, xtol=1e-10, ftol=1e-11
    )
    lines = {}
    for name in LINES:
        sel = (names == name) & ok
        r, a = rows[sel], x[sel]
        order = np.lexsort((a, r))
        r, a = r[order], a[order]
        branch = np.zeros(r.size)
        for k in range(1, r.size):
            branch[k] = branch[k - 1] + 1 if r[k] == r[k - 1] else 0
        lines[name] = np.column_stack((speeds[r], a, branch))
    return lines


def first_stride_succeeds(m: BehaviorMap, name: str) -> np.ndarray:
    """A line's points (speed, angle, ...) where the first stride reaches its next apex
    (all of the stumble line, which is that boundary): a crossing inside the failed
    region bounds nothing."""
    pts = m.lines.get(name, np.empty((0, 3)))
    if name == "stumble" or pts.size == 0:
        return pts
    b = stride_batch(pts[:, 0], m.height, pts[:, 1], m.R)
    return pts[b.outcome == Outcome.OK]


def succeeding_lines(m: BehaviorMap) -> dict:
    """:func:`first_stride_succeeds` of each of ``m``'s lines, by name."""
    return {name: first_stride_succeeds(m, name) for name in m.lines}
