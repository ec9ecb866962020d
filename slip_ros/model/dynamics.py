"""Non-dimensional SLIP equations of motion (eq. 21), flight in closed form, threshold functions.

Frame: x forward, y up, origin on the ground.  During stance the body position is
written relative to the foot, p = (px, py) = (x - x_td, y), so that the leg length is
l = |p| (eq. 18) and the leg angle from the vertical is gamma = atan2(-px, py)
(eq. 19; positive gamma: foot ahead of the body).  All quantities non-dimensional:
lengths in l0, time in sqrt(l0/g), velocities in sqrt(g*l0), forces in m*g.

State arrays have shape (4, ...): (px, py, vx, vy).  Every function here is vectorised
over the trailing axes.

The spring's rest length is l0 (1 here) unless given: a stride with thrust u changes it
to 1 + u at maximum compression (see stride.py); ``Rl`` below is R times the rest length.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "stance_rhs",
    "stance_rhs_point",
    "leg_length",
    "leg_angle",
    "leg_rate",
    "angular_momentum",
    "ground_force",
    "stance_energy",
    "touchdown_state",
    "apex_after_liftoff",
    "thrust_energy_change",
    "thrust_for_energy",
]


def stance_rhs(
    state: np.ndarray, R: float | np.ndarray, Rl: float | np.ndarray | None = None
) -> np.ndarray:
    """Time derivative of the stance state (eq. 21): spring along the leg plus gravity.

    Rl: R times the spring's rest length (default R: rest length 1).
    """
    px, py = state[0], state[1]
    # spring force per unit length of p, R(rest-l)/l
    s = (R if Rl is None else Rl) / np.sqrt(px * px + py * py) - R
    out = np.empty_like(state)
    out[:2] = state[2:]
    np.multiply(s, px, out=out[2])
    np.multiply(s, py, out=out[3])
    out[3] -= 1.0
    return out


def stance_rhs_point(t: float, state, R: float, Rl: float | None = None) -> np.ndarray:
    """stance_rhs for a single state of shape (4,), in the form scipy.integrate.solve_ivp takes."""
    px, py, vx, vy = state
    s = (R if Rl is None else Rl) / math.sqrt(px * px + py * py) - R
    return np.array((vx, vy, s * px, s * py - 1.0))


def leg_length(state: np.ndarray) -> np.ndarray:
    return np.hypot(state[0], state[1])


def leg_angle(state: np.ndarray) -> np.ndarray:
    """Leg angle from the vertical (rad), positive when the foot is ahead of the body."""
    return np.arctan2(-state[0], state[1])


def leg_rate(state: np.ndarray) -> np.ndarray:
    """dl/dt, positive when the leg extends."""
    px, py, vx, vy = state
    return (px * vx + py * vy) / np.hypot(px, py)


def angular_momentum(state: np.ndarray) -> np.ndarray:
    """Angular momentum of the body about the foot per unit mass, px*vy - py*vx.

    It equals l^2 * d(gamma)/dt, so a zero crossing marks an extremum of gamma.
    """
    px, py, vx, vy = state
    return px * vy - py * vx


def ground_force(
    state: np.ndarray, R: float | np.ndarray, rest: float | np.ndarray = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal and normal ground reaction force on the foot, in units of m*g.

    The leg is massless, so the ground force equals the spring force along the leg
    (eqs. 2-3 with the body's equation of motion substituted):
    F_G = x'' = -R(rest-l) sin(gamma),  N_G = y'' + 1 = R(rest-l) cos(gamma).
    """
    px, py = state[0], state[1]
    length = np.hypot(px, py)
    s = R * (rest / length - 1.0)
    return s * px, s * py


def stance_energy(
    state: np.ndarray, R: float | np.ndarray, rest: float | np.ndarray = 1.0
) -> np.ndarray:
    """Total energy per unit m*g*l0: height + kinetic + spring (rest length ``rest``)."""
    px, py, vx, vy = state
    return py + 0.5 * (vx * vx + vy * vy) + 0.5 * R * (rest - np.hypot(px, py)) ** 2


def thrust_energy_change(thrust, min_length, R):
    """Energy a stride gains from a rest-length change 1 -> 1 + u at maximum compression
    (leg length l_min there), per unit m*g*l0:

        dE = R/2 [max(0, 1 + u - l_min)^2 - (1 - l_min)^2].

    The spring energy at the switch jumps from R/2 (1 - l_min)^2 to R/2 (1 + u - l_min)^2
    and the stance after it is conservative up to liftoff at the new rest length.  Where
    the leg is already longer than its new rest length (u < 0, l_min > 1 + u) the foot
    leaves the ground at once and the stored spring energy is lost: dE = -R/2 (1 - l_min)^2.
    """
    thrust, min_length, R = (np.asarray(a, dtype=float) for a in (thrust, min_length, R))
    return 0.5 * R * (np.maximum(0.0, 1.0 + thrust - min_length) ** 2 - (1.0 - min_length) ** 2)


def thrust_for_energy(energy_change, min_length, R):
    """The thrust u (fraction of l0) whose stride gains ``energy_change`` (m*g*l0) with the
    leg length l_min at maximum compression, the inverse of :func:`thrust_energy_change`:

        u = l_min - 1 + sqrt((1 - l_min)^2 + 2 dE / R);

    NaN where no thrust takes that much out (dE below what leaving at once dumps)."""
    min_length = np.asarray(min_length, dtype=float)
    rad = (1.0 - min_length) ** 2 + 2.0 * energy_change / R
    with np.errstate(invalid="ignore"):
        return np.where(rad >= 0, min_length - 1.0 + np.sqrt(np.where(rad >= 0, rad, 0.0)), np.nan)


def touchdown_state(speed, height, angle):
    """Ballistic fall from an apex (vertical velocity zero) to touchdown (eq. 22).

    Returns (t_td, x_td, state_td): the flight time, the body's forward travel and the
    stance state relative to the foot, for the touchdown angle gamma (rad).  Where the
    apex is too low for the leg (height <= cos gamma) t_td is NaN.
    """
    speed, height, angle = np.broadcast_arrays(
        *(np.asarray(a, dtype=float) for a in (speed, height, angle))
    )
    drop = height - np.cos(angle)
    with np.errstate(invalid="ignore"):
        t_td = np.where(drop > 0, np.sqrt(2.0 * np.where(drop > 0, drop, 0.0)), np.nan)
    state = np.stack((-np.sin(angle), np.cos(angle), speed, -t_td))
    return t_td, speed * t_td, state


def apex_after_liftoff(state_lo):
    """Ballistic flight from liftoff to the next apex.

    Returns (t_flight, dx, speed, height): time to apex, forward travel, apex speed
    and apex height.  Only meaningful where the vertical liftoff velocity is positive.
    """
    px, py, vx, vy = state_lo
    return vy, vx * vy, vx, py + 0.5 * vy * vy
