"""Where a leg that moves in flight first meets the ground: the one contact search of the
in-flight policies (retraction's constant rate, deadbeat's time schedule) and of the
hopper's scheduled strides (model.scheduled), and the SI leg schedule they follow.

From an apex (x, y) with horizontal speed v (g = 1, lengths l0, time sqrt(l0/g)) the body
flies ballistically; the massless leg at rest length at angle gamma(t) puts the foot at
(x + v t + sin gamma(t), y - t^2/2 - cos gamma(t)).  The touchdown is the first sample
time where the foot is at or below the ground under it, bisected in the interval before
it.  Vectorised over lanes.

:class:`ScheduleSI`: a leg schedule in SI (s since the apex it answers, rad, rest length
m), piecewise linear, held before the first point and after the last;
:func:`schedule_contact` is where one lane's scheduled foot meets a ground.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = [
    "first_contact",
    "schedule_contact",
    "Contact",
    "ScheduleSI",
    "schedule_from_joints",
    "SCHEDULE_JOINTS",
    "MAX_POINTS",
    "CONTACT_STEP",
    "CONTACT",
    "AT_APEX",
    "FACE",
    "NO_CONTACT",
]

#: outcomes of first_contact
CONTACT, AT_APEX, FACE, NO_CONTACT = 0, 1, 2, 3


def first_contact(ground, x, y, v, T, A, angle, tol: float = 1e-12, face_time: bool = False):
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
    are not seen.  ``face_time``: t is also the time the foot meets a face (height NaN)."""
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
    if face_time:
        out_t[idx[face]] = hi[face]
    ok = idx[~face]
    out_t[ok], out_g[ok] = hi[~face], G[~face]
    return out_t, out_g, outcome, j


#: the most points a schedule may have (a bound on the contact search's work)
MAX_POINTS = 1000
#: the longest interval between two samples of schedule_contact's search (sqrt(l0/g))
CONTACT_STEP = 0.01


@dataclass(frozen=True)
class ScheduleSI:
    """One apex's leg schedule in SI: times (s since the apex it answers, increasing), leg
    angles (rad from the vertical, + = foot ahead) and rest lengths l0 (1 + u) (m) at
    them, piecewise linear between the points, held before the first and after the last.
    The leg follows the angle in flight; the rest length at the touchdown time is the
    one the spring takes at maximum compression (model.scheduled)."""

    time: np.ndarray
    angle: np.ndarray
    rest_length: np.ndarray

    def check(self, robot) -> "ScheduleSI":
        """This schedule as float arrays, or ValueError with the value and the reason: 1 to
        MAX_POINTS points, finite, times >= 0 strictly increasing, angles in (-90, 90)
        deg, rest lengths within the robot's l0 (1 +- max_thrust)."""
        try:
            t, a, r = (
                np.asarray(x, dtype=float) for x in (self.time, self.angle, self.rest_length)
            )
        except (TypeError, ValueError):
            raise ValueError("schedule: times, angles and rest lengths must be numbers") from None
        if not (t.ndim == a.ndim == r.ndim == 1 and t.size == a.size == r.size):
            raise ValueError(
                f"schedule: times, angles and rest lengths must be 1-D of one length, got "
                f"{t.shape}, {a.shape}, {r.shape}"
            )
        if not 1 <= t.size <= MAX_POINTS:
            raise ValueError(f"schedule: {t.size} points, must be 1 to {MAX_POINTS}")
        for name, x in (("time", t), ("angle", a), ("rest length", r)):
            bad = ~np.isfinite(x)
            if bad.any():
                raise ValueError(
                    f"schedule: {name} {float(x[bad][0])!r} at point {int(np.argmax(bad))} is "
                    "not finite"
                )
        if t[0] < 0.0 or not np.all(np.diff(t) > 0):
            k = 0 if t[0] < 0.0 else int(np.argmax(~(np.diff(t) > 0))) + 1
            raise ValueError(
                f"schedule: time {float(t[k]):.9g} s at point {k}: times must be >= 0 (s since "
                "the apex) and increase strictly"
            )
        bad = ~(np.abs(a) < np.pi / 2)
        if bad.any():
            k = int(np.argmax(bad))
            raise ValueError(
                f"schedule: angle {np.degrees(a[k]):.6g} deg at point {k} is outside (-90, 90) deg"
            )
        u = r / robot.leg_length - 1.0
        bad = ~(np.abs(u) <= robot.max_thrust + 1e-12)
        if bad.any():
            k = int(np.argmax(bad))
            raise ValueError(
                f"schedule: rest length {float(r[k]):.9g} m at point {k} is beyond the actuator "
                f"limit l0 (1 +- {robot.max_thrust:g}) = "
                f"{robot.leg_length * (1 - robot.max_thrust):.6g} .. "
                f"{robot.leg_length * (1 + robot.max_thrust):.6g} m"
            )
        return ScheduleSI(t, a, r)

    def sample(self, t: float) -> tuple[float, float]:
        """(angle rad, rest length m) at t s since the apex (held outside the points)."""
        return (
            float(np.interp(t, self.time, self.angle)),
            float(np.interp(t, self.time, self.rest_length)),
        )

    def angle_at(self, t) -> np.ndarray:
        """The angles (rad) at times t (s since the apex, any shape)."""
        return np.interp(t, self.time, self.angle)

    def angle_rate_at(self, t) -> np.ndarray:
        """The angle rates (rad/s) at times t: the slope of the segment holding t, 0 in the
        holds (at a point: the segment after it)."""
        t = np.asarray(t, dtype=float)
        if self.time.size < 2:
            return np.zeros(t.shape)
        slope = np.diff(self.angle) / np.diff(self.time)
        k = np.searchsorted(self.time, t, side="right") - 1
        inside = (k >= 0) & (k < slope.size)
        return np.where(inside, slope[np.clip(k, 0, slope.size - 1)], 0.0)


#: the joints of a leg schedule given as a joint trajectory (rad, m)
SCHEDULE_JOINTS = ("leg_angle", "leg_length")


def schedule_from_joints(names, points) -> tuple[ScheduleSI | None, str | None]:
    """(the unchecked ScheduleSI, None) of a joint trajectory: ``names`` leg_angle (rad)
    and leg_length (m, the rest length) each once, ``points`` [(time s, positions in the
    order of names)]; or (None, why it is none: other or missing joints, no points, more
    than MAX_POINTS, positions not one per joint).  ScheduleSI.check does the rest."""
    names = list(names)
    if sorted(names) != sorted(SCHEDULE_JOINTS):
        joints = " and ".join(SCHEDULE_JOINTS)
        return None, f"joint_names must be {joints} (each once), got {names!r}"
    if not points:
        return None, "no points"
    if len(points) > MAX_POINTS:
        return None, f"{len(points)} points, at most {MAX_POINTS}"
    ia, il = names.index("leg_angle"), names.index("leg_length")
    t, a, r = (np.empty(len(points)) for _ in range(3))
    for k, (tk, pos) in enumerate(points):
        if len(pos) != len(names):
            return None, f"point {k}: {len(pos)} positions for {len(names)} joint names"
        t[k], a[k], r[k] = tk, pos[ia], pos[il]
    return ScheduleSI(t, a, r), None


class Contact(NamedTuple):
    """Where one scheduled foot meets the ground (non-dimensional): time since the arc's
    apex, leg angle (rad) and rest length (l0) there, ground height (NaN unless CONTACT),
    first_contact's outcome; at a face, ``time`` is when the foot meets it."""

    time: float
    angle: float
    rest_length: float
    ground: float
    outcome: int


def schedule_contact(ground, low, x, y, v, T, A, L, clock=0.0, start=0.0, offset=0.0) -> Contact:
    """Where one foot on the schedule (knot times ``T``, sqrt(l0/g) since the apex it
    answers, angles ``A`` rad, rest lengths ``L`` l0; np.interp: linear, held outside)
    meets ``ground(fx)`` (the ground height under foot x fx, l0; piecewise constant) from
    the arc's apex (x, y, v); ``low`` the lowest ground (bounds the search); ``clock`` the
    schedule's time at this arc's apex, ``start`` the time since it from which the foot
    moves (a push), ``offset`` an angle added all flight (rad).  Samples at the knots and
    at most CONTACT_STEP apart, then first_contact; NO_CONTACT cannot happen (at the last
    sample the body is at the lowest ground)."""
    T, A, L = (np.asarray(k, dtype=float).reshape(-1) for k in (T, A, L))
    t_max = start + math.sqrt(2.0 * max(y - low, 0.0)) + 1e-3
    n = max(int(math.ceil((t_max - start) / CONTACT_STEP)), 1)
    knots = T - clock
    grid = np.unique(
        np.concatenate((np.linspace(start, t_max, n + 1), knots[(knots > start) & (knots < t_max)]))
    )

    def angle(i, t, j):
        return np.interp(np.asarray(t) + clock, T, A) + offset

    def under(i, fx):
        return np.asarray(ground(fx), dtype=float)

    one = np.zeros(1)
    t, G, out, _ = first_contact(
        under,
        one + x,
        one + y,
        one + v,
        grid[None, :],
        angle(0, grid, 0)[None, :],
        angle,
        face_time=True,
    )
    outcome = int(out[0])
    tc = float(t[0]) if outcome in (CONTACT, FACE) else start
    return Contact(
        tc,
        float(angle(0, tc, 0)),
        float(np.interp(tc + clock, T, L)),
        float(G[0]),
        outcome,
    )
