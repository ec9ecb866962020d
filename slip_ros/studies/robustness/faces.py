"""How often a descending foot meets a step's face: the deadbeat schedule against the fixed
angle of the same gait, single strides from the nominal apex over random blocks.

Lane i: run i % RUNS of model.terrain's BlockTerrains (blocks of length L, heights
uniform in +-A), the apex at a uniform random x over the drawn blocks, y* above the block
under the body, speed v*.  The schedule's foot (planning.policies.deadbeat's first
contact) and the foot held at the schedule's flat-ground angle (model.terrain's edge walk)
descend on the same terrain; the rate is the fraction of lanes whose foot meets a face.
Units: non-dimensional (lengths l0).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ...model.flight import FACE
from ...model.terrain import BlockTerrains
from ...planning.policies import schedule_touchdown

__all__ = ["face_rates", "face_hits", "FaceHits", "RUNS"]

#: block terrains the lanes are dealt over
RUNS = 200


class FaceHits(NamedTuple):
    """Per lane: its run, apex (x, y), and whether the scheduled foot and the fixed-angle
    foot meet a face; the terrains and the fixed angle (rad)."""

    run: np.ndarray
    x: np.ndarray
    y: np.ndarray
    schedule: np.ndarray
    fixed: np.ndarray
    terrains: BlockTerrains
    angle: float


def face_hits(design, amplitude: float, block_length: float, samples: int, seed: int = 0):
    """The FaceHits of ``samples`` lanes (module docstring) for the DeadbeatDesign
    ``design`` over blocks of ``block_length`` and ``amplitude`` (l0)."""
    rng = np.random.default_rng([seed, 13])
    terrains = BlockTerrains(RUNS, block_length, seed)
    span = 400.0 * block_length
    terrains.ensure(span + 20.0)
    lanes = np.arange(samples)
    run = lanes % RUNS
    amp = np.full(samples, float(amplitude))
    x = rng.uniform(5.0 * block_length, span, samples)
    y = terrains.height(run, amp, x) + design.height
    v = np.full(samples, design.speed)

    def ground(i, fx):
        return terrains.height(run[i], amp[i], fx)

    td = schedule_touchdown(design.schedule(v), ground, -amp, x, y, v)
    angle = float(design.angle[design.nominal, np.argmin(np.abs(design.levels))])
    land = terrains.ground(run, amp).landing(lanes, x, y, v, np.full(samples, angle))
    return FaceHits(run, x, y, td.outcome == FACE, np.isfinite(land.face_time), terrains, angle)


def face_rates(design, amplitude: float, block_length: float, samples: int, seed: int = 0):
    """(schedule's rate, fixed angle's rate) of faces met per stride (face_hits' lanes)."""
    hits = face_hits(design, amplitude, block_length, samples, seed)
    return float(np.mean(hits.schedule)), float(np.mean(hits.fixed))
