"""Terrain: the ground as a function of x (one Terrain, or a random block terrain per run)
and where a descending foot meets it (one edge walk for both)."""

from .blocks import CHUNK, BlockGround, BlockTerrains, touchdown_blocks
from .ground import (
    BOUNDS,
    MAX_EDGES,
    MAX_EXTENT,
    MAX_FILE_BYTES,
    MAX_GROUND,
    MAX_SEED,
    MAX_STEPS,
    MIN_PIECE,
    Terrain,
)
from .touchdown import Landing, TerrainGround, descend, touchdown_ground

__all__ = [
    "Terrain",
    "touchdown_ground",
    "descend",
    "Landing",
    "TerrainGround",
    "BlockTerrains",
    "BlockGround",
    "touchdown_blocks",
    "CHUNK",
    "MAX_EDGES",
    "MAX_GROUND",
    "MAX_EXTENT",
    "MIN_PIECE",
    "MAX_STEPS",
    "MAX_SEED",
    "MAX_FILE_BYTES",
    "BOUNDS",
]
