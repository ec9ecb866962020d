"""Where a descending foot meets a piecewise-constant ground: the one edge walk of every
terrain (one Terrain, or a terrain per lane).

From an apex at (x, y) with horizontal speed v (g = 1, lengths in l0: time in sqrt(l0/g))
the body flies ballistically, y(t) = y - t^2/2, and the leg is held at the touchdown
angle gamma at its rest length, so the foot is at (x + v t + sin gamma, y - t^2/2 -
cos gamma).  Touchdown is the first t >= 0 where the foot reaches the ground under it.
Over a level piece at height h that is t = sqrt(2 (y - cos gamma - h)); a foot that
arrives at an edge lower than the piece beyond it hits that step's face (a stumble: the
apex is too low for the leg over the ground ahead), as does a foot below the ground at
the apex itself.  The stance then runs on the level piece, so the stride over it is the
flat stride from the apex height y - h (the SLIP is invariant under vertical
translation) with every height shifted by h.

A *ground* holds one terrain per lane, vectorised over lane indices ``i`` (int arrays):
``piece(i, x)`` (index of the piece holding x; x on an edge: the piece from it on),
``level(i, k)`` (height of piece k) and ``bounds(i, k)`` (its x extent, +-inf at the open
ends); planning.foothold adds ``touchdown`` and ``max_ahead``.  :class:`TerrainGround` is
one :class:`Terrain` for every lane; model.terrain.blocks has a random terrain per lane.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .ground import Terrain

__all__ = ["Landing", "descend", "touchdown_ground", "TerrainGround"]


class Landing(NamedTuple):
    """Where each lane's descending foot ends (1-D arrays, lengths l0)."""

    ground: np.ndarray  # height of the ground it lands on; NaN: a stumble
    x: np.ndarray  # foot x at the landing; NaN where it does not land
    piece: np.ndarray  # int: the piece it lands on, meets the face of, or starts below
    face_time: np.ndarray  # time from the apex at which it meets a step's face; NaN: none


def descend(ground, lanes, x, y, v, gamma, max_edges: int, start=None) -> Landing:
    """The descending foot of each lane from the apex (x, y) at speed v with the leg at gamma
    (module docstring; all broadcast, flattened to 1-D), over ``ground``: it crosses at most
    ``max_edges`` edges (a bound on the work; a ground with fewer is walked to its end).

    ``start`` (None: the foot at the apex): the foot x from which the ground counts, behind
    the foot's path from the apex -- after a push whose arc's apex is in the past, the foot
    at the push (model.push): the ground between is the level of the piece under ``start``.
    """
    lanes, x, y, v, gamma = (
        np.asarray(a).reshape(-1) for a in np.broadcast_arrays(lanes, x, y, v, gamma)
    )
    foot0 = x + np.sin(gamma)
    clearance = y - np.cos(gamma)  # foot height at the apex
    first = foot0 if start is None else np.broadcast_to(np.asarray(start, dtype=float), x.shape)
    k = np.asarray(ground.piece(lanes, first), dtype=np.int64).copy()
    level = np.asarray(ground.level(lanes, k), dtype=float).copy()
    out = np.full(x.shape, np.nan)
    land_x = np.full(x.shape, np.nan)
    face_time = np.full(x.shape, np.nan)
    active = clearance > level  # the foot starts above the ground under it
    forward = v >= 0
    for _ in range(max_edges + 1):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        t_land = np.sqrt(2.0 * np.maximum(clearance[idx] - level[idx], 0.0))
        vi = v[idx]
        lo, hi = ground.bounds(lanes[idx], k[idx])
        edge = np.where(forward[idx], hi, lo)  # the next edge the foot crosses
        with np.errstate(divide="ignore", invalid="ignore"):
            t_edge = np.where(vi != 0, (edge - foot0[idx]) / vi, np.inf)
        lands = t_land <= t_edge
        li = idx[lands]
        out[li] = level[li]
        land_x[li] = foot0[li] + v[li] * t_land[lands]
        active[li] = False
        j = idx[~lands]  # the foot reaches the edge first
        if j.size == 0:
            break
        te = t_edge[~lands]
        k[j] = k[j] + np.where(forward[j], 1, -1)
        new_level = ground.level(lanes[j], k[j])
        face = clearance[j] - 0.5 * te * te <= new_level  # below the next piece: its face
        face_time[j[face]] = te[face]
        active[j[face]] = False  # NaN: stumble
        level[j] = new_level
    return Landing(out, land_x, k, face_time)


def touchdown_ground(terrain: Terrain, x, y, v, gamma):
    """Height of the ground where the foot lands (lengths in l0, x as the terrain's),
    from apexes at (x, y) with speed v and touchdown angles gamma (broadcast); NaN where
    the foot hits a step's face or is below the ground at the apex (a stumble)."""
    x, y, v, gamma = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (x, y, v, gamma)))
    shape = x.shape
    land = descend(
        TerrainGround(terrain),
        np.zeros(x.size, dtype=np.int64),
        x.ravel(),
        y.ravel(),
        v.ravel(),
        gamma.ravel(),
        terrain.edges.size,
    )
    return land.ground.reshape(shape) if shape else float(land.ground[0])


class TerrainGround:
    """One Terrain (lengths l0) as the ground of every lane.  Piece k is
    [edges[k], edges[k+1]); -1 the ground before the first edge (base) and len(edges) - 1
    the last piece, open to +inf; other indices have no piece (level NaN)."""

    def __init__(self, terrain: Terrain):
        self.terrain = terrain
        self.edges = terrain.edges
        self._levels = np.concatenate(([terrain.base], terrain.heights))  # piece k at k + 1
        self._ends = np.concatenate(([-np.inf], self.edges, [np.inf]))  # piece k: [k+1], [k+2]

    def piece(self, i, x):
        x = np.asarray(x, dtype=float)
        return np.searchsorted(self.edges, x, side="right").astype(np.int64) - 1

    def level(self, i, k):
        k = np.asarray(k)
        inside = (k >= -1) & (k < self.edges.size)
        return np.where(inside, self._levels[np.clip(k + 1, 0, self._levels.size - 1)], np.nan)

    def bounds(self, i, k):
        k = np.asarray(k)
        last = self._ends.size - 1
        return self._ends[np.clip(k + 1, 0, last)], self._ends[np.clip(k + 2, 0, last)]

    def touchdown(self, i, x, y, v, gamma):
        """(ground height, landing x) of the descending feet (module docstring)."""
        x, y, v, gamma = np.broadcast_arrays(
            *(np.asarray(a, dtype=float) for a in (x, y, v, gamma))
        )
        land = descend(
            self,
            np.zeros(x.size, dtype=np.int64),
            x.ravel(),
            y.ravel(),
            v.ravel(),
            gamma.ravel(),
            self.edges.size,
        )
        return land.ground.reshape(x.shape), land.x.reshape(x.shape)

    def max_ahead(self, i, x, distance: float):
        """Highest ground over [x, x + distance] (l0)."""
        x = np.asarray(x, dtype=float)
        out = np.asarray(self.terrain.height(x), dtype=float).copy()
        e, h = self.edges, self.terrain.heights
        for j in np.ndindex(x.shape):
            inside = (e > x[j]) & (e <= x[j] + distance)
            if inside.any():
                out[j] = max(out[j], float(h[inside].max()))
        return out
