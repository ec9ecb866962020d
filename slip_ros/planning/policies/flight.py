"""Where a leg that moves in flight first meets the ground: the one contact search of the
in-flight policies (retraction's constant rate, deadbeat's time schedule).

From an apex (x, y) with horizontal speed v (g = 1, lengths l0, time sqrt(l0/g)) the body
flies ballistically; the massless leg at rest length at angle gamma(t) puts the foot at
(x + v t + sin gamma(t), y - t^2/2 - cos gamma(t)).  The touchdown is the first sample
time where the foot is at or below the ground under it, bisected in the interval before
it.  Vectorised over lanes.
"""

from __future__ import annotations

import numpy as np

__all__ = ["first_contact", "CONTACT", "AT_APEX", "FACE", "NO_CONTACT"]

#: outcomes of first_contact
CONTACT, AT_APEX, FACE, NO_CONTACT = 0, 1, 2, 3


def first_contact(ground, x, y, v, T, A, angle, tol: float = 1e-12):
    """First contact of each lane's foot with the ground.

    x, y, v: the apexes (1-D, one per lane); ``T`` (lanes, samples): non-decreasing sample
    times per lane (sqrt(l0/g) since the apex), ``A`` the leg angles (rad) at them;
    ``angle(i, t, j)``: the leg angle of lanes i at times t inside [T[i, j-1], T[i, j]]
    (j >= 1); ``ground(i, fx)``: the ground height under foot x fx of lanes i (piecewise
    constant).  The first sample at or below the ground brackets the contact with the one
    before it; bisection to ``tol``.
    Returns (t, ground height, outcome, j): outcome CONTACT a landing on a top, AT_APEX
    the foot at or below the ground at the apex, FACE a step's face (the ground under the
    foot jumped above it at a block edge), NO_CONTACT none by the last sample; t and
    height NaN where outcome != CONTACT; j the sample closing the bracket (0 where none).
    Contacts shorter than a sample interval (a foot grazing a corner between two samples)
    are not seen."""
    n = x.size
    lanes = np.arange(n)

    def foot(i, t, a):
        return x[i] + v[i] * t + np.sin(a), y[i] - 0.5 * t * t - np.cos(a)

    def gap(i, t, a):
        fx, fy = foot(i, t, a)
        return fy - ground(i, fx)

    out_t = np.full(n, np.nan)
    out_g = np.full(n, np.nan)
    outcome = np.zeros(n, dtype=np.int64)
    lane_of = np.broadcast_to(lanes[:, None], T.shape)
    H = gap(lane_of.ravel(), T.ravel(), A.ravel()).reshape(T.shape)
    below = H <= 0
    j = np.argmax(below, axis=1)
    hit = below[lanes, j]
    outcome[~hit] = NO_CONTACT
    outcome[hit & (j == 0)] = AT_APEX
    idx = np.flatnonzero(hit & (j > 0))
    j = np.where(hit, j, 0)
    if idx.size == 0:
        return out_t, out_g, outcome, j
    ji = j[idx]
    lo, hi = T[idx, ji - 1], T[idx, ji]
    while True:
        wide = hi - lo > tol
        if not wide.any():
            break
        mid = 0.5 * (lo + hi)
        b = gap(idx, mid, angle(idx, mid, ji)) <= 0
        hi = np.where(wide & b, mid, hi)
        lo = np.where(wide & ~b, mid, lo)
    fx, fy = foot(idx, hi, angle(idx, hi, ji))
    G = ground(idx, fx)
    # on a top the gap is continuous: ~0 at hi; at a face the ground jumped above the foot
    face = fy - G < -1e-9
    outcome[idx[face]] = FACE
    ok = idx[~face]
    out_t[ok], out_g[ok] = hi[~face], G[~face]
    return out_t, out_g, outcome, j
