"""Foot placement over known terrain: the per-stride decision of a planner that has the
ground.  The robustness study's known-terrain policies (studies.robustness, vectorised
over its runs) and the planner node (planning.on_terrain.step_on_terrain, one apex) both
call :func:`choose_foothold`; this is the one implementation of that decision.

Units: non-dimensional (lengths l0, speeds sqrt(g l0), angles rad from the vertical, + =
foot ahead); heights on the world datum of the terrain.

The problem.  A stride is planned above the ground its foot lands on, and where the foot
lands depends on the angle planned: over blocks a few tenths of l0 long the first guess
(the ground under the body, or where the reference angle lands) is often a block off, and
a foot that reaches a block's side before its top stumbles.  The decision:

1. the nominal landing: where the reference angle's foot lands when it drops from the
   apex onto the ground under it at the apex (faces ignored), and the piece of ground
   holding it; the candidates are that piece and its neighbours (FOOTHOLD_SPAN);
2. per candidate piece, the plan rule's stride above that piece's level (angle, thrust,
   fault; the target apex, on the world datum, taken above the same level);
3. per candidate, the planned angle plus each of ANGLE_OFFSETS (within +-ANGLE_LIMIT):
   the touchdown of the descending foot on the terrain (a side in its way: none);
4. the touchdown kept: one that lands on the top of the piece it was planned for, with
   the smallest angle offset among those at least FOOT_MARGIN from the piece's edges
   (ties: the larger margin); without one, the one with the largest margin; where no
   landing is on its own piece, the nominal piece's plan, unmoved (its stride meets a
   side or another level: the caller sees it);
5. with a thrust (``replan``), a foot moved off its plan gets the thrust recomputed at the
   angle kept (the plan's thrust was for the planned angle).

:func:`aim_height` is the target apex height of a planner that changes the energy: the
reference height above the highest ground within LOOKAHEAD ahead of the apex, so the next
foot has the reference clearance over any block it may meet.

The ground is an object with, vectorised over lanes ``i`` (int arrays, any shape):
``piece(i, x)`` (int index of the piece holding x; x on an edge: the piece from it on),
``level(i, k)`` (height of piece k, NaN where there is no such piece), ``bounds(i, k)``
(its x extent, +-inf at the open ends), ``touchdown(i, x, y, v, gamma)`` ((ground height,
landing x) of the foot from the apex (x, y) at speed v with the leg at gamma, NaN where it
meets a side or is at or below the ground at the apex; model.terrain's rule) and
``max_ahead(i, x, distance)``.  model.terrain's :class:`TerrainGround` is one Terrain for
every lane, its ``BlockGround`` a random block terrain per lane.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..model.terrain import TerrainGround

__all__ = [
    "FOOT_MARGIN",
    "LOOKAHEAD",
    "ANGLE_OFFSETS",
    "FOOTHOLD_SPAN",
    "ANGLE_LIMIT",
    "Foothold",
    "TerrainGround",
    "choose_foothold",
    "aim_height",
]

#: least distance (l0) of a foot placement from a piece's edge
FOOT_MARGIN = 0.03
#: aim_height: the target apex above the highest ground this far ahead (l0)
LOOKAHEAD = 3.0
#: limit of a placed touchdown angle (rad): the lookup table's angle range
ANGLE_LIMIT = math.radians(50.0)
#: offsets of the planned angle tried (rad), in the order of preference at equal margin
ANGLE_OFFSETS = np.radians(
    np.array(
        [
            0.0,
            -0.25,
            0.25,
            -0.5,
            0.5,
            -1.0,
            1.0,
            -1.5,
            1.5,
            -2.0,
            2.0,
            -3.0,
            3.0,
            -4.0,
            4.0,
            -5.0,
            5.0,
            -6.5,
            6.5,
            -8.0,
            8.0,
        ]
    )
)
#: candidate pieces: the one under the nominal landing and its neighbours
FOOTHOLD_SPAN = (-1, 0, 1, 2)

#: plan(lanes, y_above, target_above) -> (angle, thrust, fault); fault < 0: a stride
PlanRule = Callable[[np.ndarray, np.ndarray, np.ndarray], tuple]
#: replan(lanes, y_above, target_above, angle) -> thrust at that angle
Replan = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]


@dataclass
class Foothold:
    """The decision per lane (1-D arrays)."""

    angle: np.ndarray  # rad
    thrust: np.ndarray  # fraction of l0
    fault: np.ndarray  # the plan rule's fault code of the piece kept; < 0: none
    ground: np.ndarray  # level of the piece the plan was made for (l0)
    found: np.ndarray  # bool: the foot lands on the top of that piece
    candidate: np.ndarray  # index into FOOTHOLD_SPAN of the piece kept
    offset: np.ndarray  # index into ANGLE_OFFSETS of the angle kept
    margin: np.ndarray  # distance of the landing from the piece's nearer edge (l0; NaN: none)


def choose_foothold(
    ground, lanes, x, y, v, target, reference_angle, plan: PlanRule, replan: Replan | None = None
) -> Foothold:
    """The touchdown of each lane's stride from the apex (x, y, speed v) over ``ground``
    (module docstring): ``target`` the target apex height (world datum) handed to the plan
    rule above each candidate's level, ``reference_angle`` the angle whose landing is the
    nominal one (scalar or per lane)."""
    lanes = np.asarray(lanes)
    x, y, v, target = (np.asarray(a, dtype=float) for a in (x, y, v, target))
    n = lanes.size
    g0 = np.asarray(reference_angle, dtype=float)
    G0 = ground.level(lanes, ground.piece(lanes, x + np.sin(g0)))
    drop = np.sqrt(2.0 * np.maximum(y - np.cos(g0) - G0, 0.0))
    k_nom = ground.piece(lanes, x + np.sin(g0) + v * drop)
    span = np.asarray(FOOTHOLD_SPAN)
    nb, no = span.size, ANGLE_OFFSETS.size
    kb = k_nom[:, None] + span[None, :]  # (n, nb)
    Gb = ground.level(np.broadcast_to(lanes[:, None], kb.shape), kb)

    def rep(q):
        return np.repeat(q, nb)

    planned = plan(rep(lanes), rep(y) - Gb.ravel(), rep(target) - Gb.ravel())
    g, u, f = (np.asarray(q).reshape(-1, nb) for q in planned)
    gc = np.clip(g[:, :, None] + ANGLE_OFFSETS[None, None, :], -ANGLE_LIMIT, ANGLE_LIMIT)  # n nb no

    def full(q):
        return np.broadcast_to(q[:, None, None], gc.shape).ravel()

    Gl, xl = ground.touchdown(full(lanes), full(x), full(y), full(v), gc.ravel())
    Gl, xl = Gl.reshape(gc.shape), xl.reshape(gc.shape)
    kk = np.broadcast_to(kb[:, :, None], gc.shape)
    lo, hi = ground.bounds(np.broadcast_to(lanes[:, None, None], gc.shape), kk)
    with np.errstate(invalid="ignore"):
        where = ground.piece(full(lanes), np.where(np.isfinite(xl), xl, -1.0).ravel())
        on = np.isfinite(Gl) & (where.reshape(gc.shape) == kk)
        margin = np.minimum(xl - lo, hi - xl)
        good = (f < 0)[:, :, None] & on & (margin > 0)
    # clear of the edges by FOOT_MARGIN first (smallest offset, then largest margin), then
    # the landings closer to an edge (largest margin)
    tight = np.where(margin >= FOOT_MARGIN, 0.0, 1.0 + FOOT_MARGIN - margin)
    cost = tight + np.abs(ANGLE_OFFSETS)[None, None, :] - 1e-6 * np.minimum(margin, 1.0)
    score = np.where(good, cost, np.inf)
    flat_score = score.reshape(n, -1)
    best = np.argmin(flat_score, axis=1)
    rows = np.arange(n)
    found = np.isfinite(flat_score[rows, best])
    bi, oi = np.divmod(best, no)
    nominal = int(np.flatnonzero(span == 0)[0])
    bi = np.where(found, bi, nominal)
    oi = np.where(found, oi, 0)
    angle = np.where(found, gc[rows, bi, oi], g[:, nominal])
    thrust = np.where(found, u[rows, bi], u[:, nominal])
    fault = np.where(found, -1, f[:, nominal])
    chosen = Gb[rows, bi]
    if replan is not None:  # the thrust at the angle actually kept
        redo = found & (oi != 0)
        if redo.any():
            j = np.flatnonzero(redo)
            thrust[j] = replan(lanes[j], y[j] - chosen[j], target[j] - chosen[j], angle[j])
    return Foothold(
        angle=angle,
        thrust=thrust,
        fault=fault,
        ground=chosen,
        found=found,
        candidate=bi,
        offset=oi,
        margin=np.where(found, margin[rows, bi, oi], np.nan),
    )


def aim_height(ground, lanes, x, height: float):
    """``height`` above the highest ground within LOOKAHEAD ahead of x (world datum, l0)."""
    return height + ground.max_ahead(np.asarray(lanes), np.asarray(x, dtype=float), LOOKAHEAD)
