"""Random block terrains, one per run, vectorised over runs: the batch form of
``Terrain.random_blocks`` for a Monte Carlo study.

Each run's terrain: blocks of length L from x = 0, block k at height amplitude * U[run, k],
U ~ uniform(-1, 1); 0 before x = 0 and beyond the drawn blocks (``Terrain.blocks``'s
geometry).  U is drawn in seeded chunks of CHUNK blocks per run (numpy's default
generator seeded with (seed, 7, chunk)), on demand, so a run's terrain does not depend on
how far the other runs went, and every amplitude and policy sees the same pattern (common
random numbers).  ``Terrain.random_blocks`` (one terrain from one seed) draws its own
stream: each keeps the numbers its users have.  Lengths in l0.
"""

from __future__ import annotations

import math

import numpy as np

from .ground import Terrain
from .touchdown import Landing, descend

__all__ = ["BlockTerrains", "BlockGround", "touchdown_blocks", "CHUNK"]

#: terrain blocks drawn per seeded chunk
CHUNK = 1024
#: edges a descending foot may cross on block terrain (a bound on the walk's work)
_MAX_CROSSINGS = 99_999


class BlockTerrains:
    """Each run's random block terrain (module docstring): ``U[run, k]`` drawn so far."""

    def __init__(self, runs: int, block_length: float, seed: int):
        self.runs, self.L, self.seed = int(runs), float(block_length), int(seed)
        self.U = np.empty((self.runs, 0))

    def ensure(self, x_max: float) -> None:
        """Blocks drawn up to x_max (l0)."""
        need = int(math.floor(x_max / self.L)) + 2
        while self.U.shape[1] < need:
            c = self.U.shape[1] // CHUNK
            rng = np.random.default_rng([self.seed, 7, c])
            self.U = np.concatenate((self.U, rng.uniform(-1.0, 1.0, (self.runs, CHUNK))), axis=1)

    def block(self, x):
        """Index of the block holding x (x exactly on an edge: the block from it on)."""
        x = np.asarray(x, dtype=float)
        k = np.floor(x / self.L)
        k = np.where(x < k * self.L, k - 1, k)  # rounding of x / L at an edge
        k = np.where(x >= (k + 1) * self.L, k + 1, k)
        return k.astype(np.int64)

    def level(self, run, amplitude, k):
        """Height of block k (int array) of the runs: 0 outside the drawn blocks."""
        k = np.asarray(k)
        inside = (k >= 0) & (k < self.U.shape[1])
        u = self.U[run, np.clip(k, 0, max(self.U.shape[1] - 1, 0))] if self.U.shape[1] else 0.0
        return np.where(inside, amplitude * u, 0.0)

    def height(self, run, amplitude, x):
        """Ground height at x of the runs (l0)."""
        return self.level(run, amplitude, self.block(x))

    def terrain(self, run: int, amplitude: float, length: float | None = None) -> Terrain:
        """One run's ground as a Terrain (l0): every block drawn, or those over ``length``."""
        n = self.U.shape[1] if length is None else int(math.ceil(length / self.L))
        self.ensure(n * self.L)
        return Terrain.blocks(amplitude * self.U[run, :n], self.L)

    def max_ahead(self, run, amplitude, x, distance: float):
        """Highest ground over [x, x + distance] of each run (l0)."""
        k0 = self.block(x)
        n = int(math.ceil(distance / self.L)) + 1
        ks = k0[:, None] + np.arange(n)[None, :]
        inside = ks * self.L <= (np.asarray(x) + distance)[:, None]
        lv = self.level(np.asarray(run)[:, None], np.asarray(amplitude)[:, None], ks)
        return np.max(np.where(inside, lv, -np.inf), axis=1)

    def ground(self, run, amplitude) -> "BlockGround":
        """The terrains of lanes with these runs and amplitudes as a ground (lane i: run[i])."""
        return BlockGround(self, np.asarray(run), np.asarray(amplitude))


class BlockGround:
    """The block terrains of lanes i (their runs and amplitudes) as a ground
    (model.terrain.touchdown, planning.foothold): block k is piece k."""

    def __init__(self, terrains: BlockTerrains, run, amplitude):
        self.T, self.run, self.amplitude = terrains, run, amplitude

    def piece(self, i, x):
        return self.T.block(x)

    def level(self, i, k):
        return self.T.level(self.run[i], self.amplitude[i], k)

    def bounds(self, i, k):
        k = np.asarray(k)
        return k * self.T.L, (k + 1) * self.T.L

    def landing(self, i, x, y, v, gamma) -> Landing:
        """model.terrain.touchdown.descend over the lanes' blocks."""
        return descend(self, i, x, y, v, gamma, _MAX_CROSSINGS)

    def touchdown(self, i, x, y, v, gamma):
        """(ground height, landing x) of the descending feet: NaN at a step's face or with
        the foot at or below the ground under it at the apex (a stumble)."""
        land = self.landing(i, x, y, v, gamma)
        return land.ground, land.x

    def max_ahead(self, i, x, distance):
        return self.T.max_ahead(self.run[i], self.amplitude[i], x, distance)


def touchdown_blocks(terrains: BlockTerrains, run, amplitude, x, y, v, gamma):
    """Where the descending foot lands on each run's blocks: (ground height, landing x),
    NaN where the foot meets a step's face or is at or below the ground under it at the
    apex (a stumble); all arrays broadcast to one 1-D shape (lengths l0, g = 1)."""
    run, amplitude, x, y, v, gamma = (
        np.asarray(a) for a in np.broadcast_arrays(run, amplitude, x, y, v, gamma)
    )
    return terrains.ground(run, amplitude).touchdown(np.arange(x.size), x, y, v, gamma)
