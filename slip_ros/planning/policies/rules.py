"""The policies that need no lookup table: fixed, mirror and Raibert's rule.

Units: non-dimensional (speeds sqrt(g l0), angles rad from the vertical).  The Raibert
gain is in rad of touchdown angle per sqrt(g l0) of speed error everywhere inside the
code; the interfaces that take deg per m/s (the planner's ``raibert_gain`` parameter, the
study's ``--raibert-gain``) convert once with :func:`gain_from_deg_per_mps`.

* ``fixed``: the reference angle every stride;
* ``mirror``: gamma_td = -gamma_lo of the stride before (the paper's 2nd-order rule: by
  the time reversibility of the conservative SLIP it returns the body to its start apex
  after two strides), the reference angle first;
* ``raibert`` (blind): gamma = gamma* + k (v - v_ref), gamma* the fixed-point angle of the
  reference apex (:func:`reference_angle`), k the gain.
"""

from __future__ import annotations

import math

import numpy as np

from ...model.robot import check_touchdown_angle
from ..fixed_points import fixed_point_angles
from .protocol import Apexes, Choice, Reference

__all__ = [
    "Fixed",
    "Mirror",
    "Raibert",
    "reference_angle",
    "raibert_angle",
    "RAIBERT_GAIN",
    "gain_from_deg_per_mps",
    "gain_to_deg_per_mps",
]

#: the robustness study's Raibert gain, rad per sqrt(g l0) (10.4 deg per m/s for the paper's
#: robot)
RAIBERT_GAIN = 0.3


def gain_from_deg_per_mps(gain: float, velocity_scale: float) -> float:
    """A Raibert gain in deg per m/s as rad per sqrt(g l0) (velocity_scale sqrt(g l0), m/s)."""
    return math.radians(gain) * velocity_scale


def gain_to_deg_per_mps(gain: float, velocity_scale: float) -> float:
    """A Raibert gain in rad per sqrt(g l0) as deg per m/s."""
    return math.degrees(gain) / velocity_scale


def reference_angle(v: float, y: float, R: float) -> float:
    """The 1st-order fixed-point angle nearest the vertical of the apex (v, y) (rad);
    ValueError when it has none."""
    angles = fixed_point_angles(v, y, R)
    if not angles:
        raise ValueError(f"the apex ({v:g}, {y:g}) (non-dimensional) has no 1st-order fixed point")
    return min(angles, key=abs)


def raibert_angle(gamma_ref, gain, v, v_ref):
    """Raibert's foot placement, blind: gamma_ref + gain (v - v_ref) (rad; gain in rad per
    sqrt(g l0), v and v_ref in sqrt(g l0))."""
    return gamma_ref + gain * (v - v_ref)


def _choice(angle, n: int) -> Choice:
    return Choice(angle, np.zeros(n), np.full(n, -1, dtype=np.int64))


class Fixed:
    """The reference angle, held."""

    def __init__(self, reference: Reference):
        check_touchdown_angle(reference.angle)
        self.angle = reference.angle

    def __call__(self, apexes: Apexes) -> Choice:
        return _choice(np.full(apexes.size, self.angle), apexes.size)


class Mirror:
    """-(the liftoff angle of the stride before)."""

    def __init__(self, reference: Reference):
        check_touchdown_angle(reference.angle)

    def __call__(self, apexes: Apexes) -> Choice:
        return _choice(-np.asarray(apexes.liftoff, dtype=float), apexes.size)


class Raibert:
    """gamma* + k (v - v_ref) from the speed as given (no height used)."""

    def __init__(self, reference: Reference):
        reference.need("raibert", "angle", "speed", "raibert_gain")
        self.angle, self.gain, self.speed = reference.angle, reference.raibert_gain, reference.speed

    def __call__(self, apexes: Apexes) -> Choice:
        return _choice(raibert_angle(self.angle, self.gain, apexes.speed, self.speed), apexes.size)
