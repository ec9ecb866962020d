"""Swing-leg retraction (Seyfarth et al. 2003), blind: the leg turns back in flight and
the touchdown is the foot's first contact with the ground under it.

The leg is at gamma(t) = gamma_apex - omega t after the apex (mirrored running in -x;
held at +-ANGLE_LIMIT once there), omega the retraction rate (rad per sqrt(l0/g)).  A
step down is met later at a steeper angle, a step up earlier at a flatter one.  The policy
chooses gamma_apex (``Retraction(apexes)``: the angle at the apex, fed back on the speed
with the retraction gain); :meth:`Retraction.touchdown` follows the leg to its contact
(flight is ballistic and the leg massless: only the angle at contact matters), and the
stride is then the stride map's from the apex at that angle.  gamma_apex defaults to the
angle whose flat-ground contact from the reference apex is at the reference angle.

Units: non-dimensional (lengths l0, speeds sqrt(g l0), time sqrt(l0/g), angles rad).
Having no touchdown angle of its own at the apex, retraction has no scalar form.
"""

from __future__ import annotations

import math

import numpy as np

from ...model.flight import AT_APEX, CONTACT, FACE, NO_CONTACT, first_contact
from ..foothold import ANGLE_LIMIT
from .protocol import Apexes, Choice, Reference

__all__ = [
    "Retraction",
    "retraction_angle",
    "retraction_touchdown",
    "RETRACTION_RATE",
    "RETRACTION_APEX",
    "RETRACTION_GAIN",
    "CONTACT",
    "AT_APEX",
    "FACE",
    "NO_CONTACT",
]

#: the robustness study's retraction rate omega, rad per sqrt(l0/g) (171 deg/s for the
#: paper's robot)
RETRACTION_RATE = 0.5
#: the leg angle at the apex (rad); None: the one whose flat-ground contact from the
#: reference apex is at the reference angle
RETRACTION_APEX = None
#: speed feedback on the apex angle, rad per sqrt(g l0) (0: pure retraction)
RETRACTION_GAIN = 0.0


class Retraction:
    """The retracting leg's policy: the apex angle per lane, and its touchdown."""

    def __init__(self, reference: Reference):
        reference.need("retraction", "angle", "speed", "retraction_rate", "retraction_gain")
        self.omega = float(reference.retraction_rate)
        self.speed, self.gain = reference.speed, reference.retraction_gain
        if reference.retraction_apex is None:
            reference.need("retraction", "height")
            g0 = reference.angle
            ga = g0 + self.omega * math.sqrt(2.0 * (reference.height - math.cos(g0)))
        else:
            ga = float(reference.retraction_apex)
        self.gamma_apex = float(np.clip(ga, -ANGLE_LIMIT, ANGLE_LIMIT))

    def __call__(self, apexes: Apexes) -> Choice:
        """The leg angle at the apex (the touchdown angle follows in flight)."""
        v = apexes.speed
        ga = self.gamma_apex + self.gain * (np.abs(v) - self.speed)
        n = apexes.size
        return Choice(np.where(v >= 0, ga, -ga), np.zeros(n), np.full(n, -1, dtype=np.int64))

    def touchdown(self, ground, low, x, y, v, gamma_apex):
        """(touchdown angle, ground height, outcome of retraction_touchdown) of legs from the
        apexes (x, y, v) at the apex angles gamma_apex; ``ground(i, fx)`` the ground under
        foot x fx of lanes i, ``low`` each lane's lowest ground (bounds the search)."""
        t_max = np.sqrt(2.0 * np.maximum(y - math.cos(ANGLE_LIMIT) - low, 0.0)) + 1e-3
        t, G, out = retraction_touchdown(ground, x, y, v, gamma_apex, self.omega, t_max)
        at = np.where(out == CONTACT, t, 0.0)
        g = np.where(out == CONTACT, retraction_angle(gamma_apex, self.omega, v, at), gamma_apex)
        return g, G, out


def retraction_angle(gamma_apex, omega, v, t):
    """The leg angle at time t (sqrt(l0/g)) after the apex: gamma_apex - omega t running in +x
    (v >= 0), gamma_apex + omega t in -x (the mirror), held at +-ANGLE_LIMIT once there."""
    s = np.where(np.asarray(v) >= 0, 1.0, -1.0)
    return np.clip(gamma_apex - s * omega * t, -ANGLE_LIMIT, ANGLE_LIMIT)


def retraction_touchdown(
    ground, x, y, v, gamma_apex, omega, t_max, samples: int = 96, tol: float = 1e-12
):
    """First contact of the retracting leg's foot with the ground, vectorised over lanes.

    The foot of a leg at rest length at angle gamma(t) (:func:`retraction_angle`) from the
    apex (x, y, speed v; lengths l0, g = 1) is at (x + v t + sin gamma(t), y - t^2/2 -
    cos gamma(t)).  ``ground(i, fx)``: the ground height under foot x ``fx`` of lanes ``i``
    (piecewise constant).  The first t in [0, t_max] where the foot is at or below the
    ground: bracketed on a grid of ``samples`` times, then bisected to ``tol``
    (model.flight.first_contact, whose outcomes these are).
    Returns (t, ground height, outcome): outcome 0 a landing on a top, 1 the foot at or below
    the ground at the apex, 2 a step's face (the ground under the foot jumped above it at a
    block edge), 3 no contact before t_max.  t and height NaN where outcome != 0.
    Contacts shorter than the grid step (a foot grazing a corner between two samples) are
    not seen."""
    x, y, v, gamma_apex = (
        np.asarray(a, dtype=float) for a in np.broadcast_arrays(x, y, v, gamma_apex)
    )
    omega = np.broadcast_to(np.asarray(omega, dtype=float), x.shape)
    t_max = np.broadcast_to(np.asarray(t_max, dtype=float), x.shape)

    def angle(i, t, j):
        return retraction_angle(gamma_apex[i], omega[i], v[i], t)

    T = t_max[:, None] * np.linspace(0.0, 1.0, samples)[None, :]  # (n, samples)
    A = angle(np.arange(x.size)[:, None], T, None)
    t, G, outcome, _ = first_contact(ground, x, y, v, T, A, angle, tol)
    return t, G, outcome
