"""Stride-by-stride SLIP hopper in SI units: the engine behind the simulator node.

``Hopper`` keeps the absolute horizontal position x (m) and the sim time (s) of the
apex the hopper is at; ``Hopper.step(angle, thrust=u)`` runs one apex-to-apex stride with
``stride.stride`` (non-dimensional inside, SI outside) and returns a ``StrideTimeline``:
the SI event records (start apex, touchdown, liftoff, next apex) and ``sample(times)``,
the full state at any sim times within the stride.

Frame: x forward, z up, origin on the ground (x = 0 at the start apex).  Leg angle:
rad from the vertical, positive when the foot is ahead of the body (+x).  The leg is
massless: in flight it holds its angle at rest length.  Before touchdown it holds the
commanded touchdown angle (set at the apex the stride starts from); after liftoff it
keeps the liftoff angle until the next apex, where the next command takes over.
Thrust u (fraction of l0, |u| <= the robot's max_thrust): the spring's rest length
becomes l0*(1 + u) at maximum compression; the leg lifts off at that length (or at once,
longer) and holds its liftoff length, like its angle, until the next apex, where it is
back at l0.  Forces in N: spring force k*(rest length - l), positive in compression,
with the rest length in force; ground force = force of the ground on the foot
(horizontal, normal), zero in flight.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from scipy.optimize import brentq

from .dynamics import ground_force
from .outcome import Outcome
from .robot import Robot, check_touchdown_angle
from .stride import Stride, stride

__all__ = ["FLIGHT", "STANCE", "Event", "Failure", "Samples", "StrideTimeline", "Descent", "Hopper",
           "fixed_point_angle", "FALLBACKS"]

#: phase codes of ``Samples.phase``
FLIGHT, STANCE = 0, 1
#: fallback rules for a missing or refused touchdown command
FALLBACKS = ("mirror", "hold")


def _sample_times(times, t_start: float, t_end: float, what: str) -> np.ndarray:
    """Sim times (s) as an array, ValueError unless all lie in [t_start, t_end]."""
    t = np.asarray(times, dtype=float)
    tol = 1e-9 * max(1.0, abs(t_end))
    if t.size and (not np.all(np.isfinite(t)) or t.min() < t_start - tol or t.max() > t_end + tol):
        raise ValueError(f"sample times must lie in the {what} [{t_start:.9g}, {t_end:.9g}] s, "
                         f"got [{t.min():.9g}, {t.max():.9g}] s")
    return t


@dataclass(frozen=True)
class Event:
    """A stride event in SI units: kind 'apex', 'touchdown' or 'liftoff'.

    time (s), x, z (m), vx, vz (m/s), leg_angle (rad from the vertical), stride index.
    """

    kind: str
    stride: int
    time: float
    x: float
    z: float
    vx: float
    vz: float
    leg_angle: float


@dataclass(frozen=True)
class Failure:
    """Where and why a stride failed (SI): outcome, phase ('flight', 'touchdown',
    'stance', 'liftoff'), time (s), body state there, and the values explaining it."""

    outcome: Outcome
    phase: str
    time: float
    x: float
    z: float
    vx: float
    vz: float
    details: dict = field(default_factory=dict)

    def describe(self) -> str:
        extra = ", ".join(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}"
                          for k, v in self.details.items())
        return (f"{self.outcome.label} in {self.phase} at t={self.time:.6g} s, "
                f"x={self.x:.6g} m, z={self.z:.6g} m" + (f" ({extra})" if extra else ""))


class Samples(NamedTuple):
    """Body and leg state at an array of sim times (SI; arrays of the times' shape)."""

    t: np.ndarray
    x: np.ndarray
    z: np.ndarray
    vx: np.ndarray
    vz: np.ndarray
    phase: np.ndarray            # FLIGHT or STANCE
    leg_angle: np.ndarray        # rad from the vertical, + = foot ahead
    leg_angle_rate: np.ndarray   # rad/s
    leg_length: np.ndarray       # m
    leg_rate: np.ndarray         # m/s, + = extending
    spring_force: np.ndarray     # N, + = compression
    ground_force_x: np.ndarray   # N, horizontal force of the ground on the foot
    ground_force_z: np.ndarray   # N, normal force


class StrideTimeline:
    """One stride in SI units, starting at sim time ``t_start`` and position ``x_start``.

    ``start`` is the apex the stride starts from; ``touchdown``, ``liftoff`` and ``apex``
    (the next apex) are Events, or None where the stride failed before reaching them
    (a slip voids the liftoff: the foot no longer stays pinned).  ``failure`` is None
    for an OK stride.  ``t_end`` is the next apex time, or the failure time.
    """

    def __init__(self, robot: Robot, index: int, t_start: float, x_start: float, s: Stride):
        self.robot, self.index, self.stride = robot, index, s
        self.t_start, self.x_start = float(t_start), float(x_start)
        self.angle = s.touchdown_angle
        self.thrust = s.thrust
        l0, ts, vs = robot.leg_length, robot.time_scale, robot.velocity_scale
        self._l0, self._ts, self._vs, self._fs = l0, ts, vs, robot.force_scale

        def event(kind, tau, state, angle):
            x, y, vx, vy = state
            return Event(kind, index, self.t_start + tau * ts, self.x_start + x * l0, y * l0,
                         vx * vs, vy * vs, float(angle))

        self.start = event("apex", 0.0, (0.0, s.start_height, s.start_speed, 0.0), s.touchdown_angle)
        has_td = math.isfinite(s.t_touchdown)
        self.touchdown = event("touchdown", s.t_touchdown, s.touchdown, s.touchdown_angle) if has_td else None
        physical_lo = math.isfinite(s.stance_time) and s.outcome in (Outcome.OK, Outcome.NO_APEX)
        self.liftoff = (event("liftoff", s.t_touchdown + s.stance_time, s.liftoff, s.liftoff_angle)
                        if physical_lo else None)
        if s.ok:
            self.apex = event("apex", s.duration, (s.apex_x, s.apex_height, s.apex_speed, 0.0),
                              s.liftoff_angle)
            self.failure = None
            self.t_end = self.apex.time
        else:
            self.apex = None
            self.failure = self._failure(s)
            self.t_end = self.failure.time

    # -- summary --------------------------------------------------------------------
    @property
    def outcome(self) -> Outcome:
        return self.stride.outcome

    @property
    def ok(self) -> bool:
        return self.stride.ok

    @property
    def duration(self) -> float:
        return self.t_end - self.t_start

    @property
    def energy_change(self) -> float:
        """Next apex energy - start apex energy (J) from the thrust; 0 at zero thrust; NaN
        where the stride does not lift off."""
        return self.stride.energy_change * self._fs * self._l0

    @property
    def friction_ratio(self) -> float:
        """Largest |F_x|/F_z in stance (the CoF the stride needs); NaN without stance."""
        return self.stride.friction_ratio

    def events(self) -> list[Event]:
        """The events reached after the start apex, in time order."""
        return [e for e in (self.touchdown, self.liftoff, self.apex) if e is not None]

    def _failure(self, s: Stride) -> Failure:
        l0, vs, r = self._l0, self._vs, self.robot
        x, y, vx, vy = s.fail_state
        details: dict = {}
        if s.outcome is Outcome.STUMBLE:
            details = {"apex_height": s.start_height * l0,
                       "leg_reach": l0 * math.cos(s.touchdown_angle),
                       "touchdown_angle": s.touchdown_angle}
        elif s.outcome is Outcome.SLIP:
            details = {"friction_ratio": s.friction_ratio, "cof": r.cof,
                       "touchdown_angle": s.touchdown_angle}
        elif s.outcome is Outcome.FALL:
            details = {"max_compression": s.max_compression * l0, "touchdown_angle": s.touchdown_angle}
        elif s.outcome is Outcome.NO_LIFTOFF:
            details = {"stance_time_limit": (s.fail_time - s.t_touchdown) * self._ts,
                       "max_compression": s.max_compression * l0}
        elif s.outcome is Outcome.NO_APEX:
            details = {"liftoff_vz": s.liftoff[3] * vs, "liftoff_angle": s.liftoff_angle}
        elif s.outcome is Outcome.UNLOADED_TOUCHDOWN:
            px, py, tvx, tvy = (s.touchdown[0] - s.foot_x, s.touchdown[1], s.touchdown[2], s.touchdown[3])
            details = {"leg_rate": (px * tvx + py * tvy) * vs, "touchdown_angle": s.touchdown_angle}
        return Failure(s.outcome, s.fail_phase, self.t_start + s.fail_time * self._ts,
                       self.x_start + x * l0, y * l0, vx * vs, vy * vs, details)

    # -- dense state ------------------------------------------------------------------
    def sample(self, times) -> Samples:
        """State at sim times (s) within [t_start, t_end]; ValueError outside."""
        t = _sample_times(times, self.t_start, self.t_end, "stride")
        s, l0, ts, vs, fs = self.stride, self._l0, self._ts, self._vs, self._fs
        tau = (t - self.t_start) / ts                      # non-dim time since the start apex
        shape = t.shape
        x, y, vx, vy = (np.empty(shape) for _ in range(4))
        angle = np.full(shape, s.touchdown_angle)
        angle_rate, length, rate = np.zeros(shape), np.ones(shape), np.zeros(shape)
        fx, fz, spring = np.zeros(shape), np.zeros(shape), np.zeros(shape)   # spring: units of m*g
        phase = np.full(shape, FLIGHT, dtype=np.int8)

        t_td = s.t_touchdown if math.isfinite(s.t_touchdown) else math.inf
        t_lo = s.t_touchdown + s.stance_time if math.isfinite(s.stance_time) else math.inf
        has_stance = s.stance_solution is not None
        fall = tau < t_td if has_stance else np.ones(shape, bool)
        # descending flight from the start apex
        tf = tau[fall]
        x[fall], y[fall] = s.start_speed * tf, s.start_height - 0.5 * tf * tf
        vx[fall], vy[fall] = s.start_speed, -tf
        if has_stance:
            st = ~fall & (tau <= t_lo)
            if st.any():
                px, py, svx, svy = s.stance_state(tau[st] - t_td)
                x[st], y[st], vx[st], vy[st] = px, py, svx, svy
                rx = px - s.foot_x
                l = np.hypot(rx, py)
                rest = s.rest_length(tau[st] - t_td)
                angle[st] = np.arctan2(-rx, py)
                angle_rate[st] = (rx * svy - py * svx) / (l * l)
                length[st], rate[st] = l, (rx * svx + py * svy) / l
                gx, gz = ground_force(np.stack((rx, py)), s.R, rest)
                fx[st], fz[st] = gx, gz
                spring[st] = (rest - l) * s.R
                phase[st] = STANCE
            rise = ~fall & ~st
            if rise.any():
                lx, ly, lvx, lvy = s.liftoff
                tr = tau[rise] - t_lo
                x[rise], y[rise] = lx + lvx * tr, ly + lvy * tr - 0.5 * tr * tr
                vx[rise], vy[rise] = lvx, lvy - tr
                angle[rise] = s.liftoff_angle
                if s.thrust != 0.0:         # the leg holds its liftoff length up to the apex
                    length[rise] = math.hypot(lx - s.foot_x, ly)
        return Samples(t, self.x_start + x * l0, y * l0, vx * vs, vy * vs, phase, angle,
                       angle_rate / ts, length * l0, rate * vs, spring * fs, fx * fs, fz * fs)


class Descent:
    """The ballistic fall from the hopper's apex toward touchdown with the leg held at
    ``angle``: closed form, cheap, for showing the descent before the stride is decided.

    ``touchdown_time`` (= ``t_end``) is when the foot reaches the ground at this angle.
    If the apex is too low for the angle (``stumbles``: the stride at this angle fails at
    its apex), touchdown_time is ``t_start`` and the descent runs until the body would
    reach the ground, the latest any angle could touch down.  Duck-types the part of
    StrideTimeline a publisher needs: sample(), t_start, t_end, ok (True),
    touchdown/liftoff (None: no event inside a descent).
    """

    ok = True
    touchdown = liftoff = None

    def __init__(self, robot: Robot, index: int, t_start: float, x_start: float,
                 speed: float, height: float, angle: float):
        self.robot, self.index, self.angle = robot, index, float(angle)
        self.t_start, self.x_start, self.speed, self.height = t_start, x_start, speed, height
        drop = height - robot.leg_length * math.cos(angle)
        self.stumbles = not drop > 0
        self.touchdown_time = t_start + (0.0 if self.stumbles else math.sqrt(2.0 * drop / robot.gravity))
        self.t_end = (t_start + math.sqrt(2.0 * height / robot.gravity) if self.stumbles
                      else self.touchdown_time)

    def sample(self, times) -> Samples:
        """State at sim times (s) within [t_start, touchdown_time]; ValueError outside."""
        t = _sample_times(times, self.t_start, self.t_end, "descent")
        g, tf = self.robot.gravity, t - self.t_start
        zero = np.zeros(t.shape)
        return Samples(t, self.x_start + self.speed * tf, self.height - 0.5 * g * tf * tf,
                       np.full(t.shape, self.speed), -g * tf, np.full(t.shape, FLIGHT, dtype=np.int8),
                       np.full(t.shape, self.angle), zero, np.full(t.shape, self.robot.leg_length),
                       zero, zero, zero, zero)


class Hopper:
    """A SLIP hopper advanced stride by stride, in SI units.

    robot: the Robot; speed (m/s), height (m): the start apex; touchdown_angle (rad):
    the start angle, used by the fallback rules before any stride was run ('mirror' of
    the start state and 'hold' both give it); time (s): sim time of the start apex.
    """

    def __init__(self, robot: Robot, speed: float, height: float, touchdown_angle: float,
                 time: float = 0.0):
        if not isinstance(robot, Robot):
            raise TypeError(f"robot must be a Robot, got {type(robot).__name__}")
        robot.check_apex(speed, height)
        check_touchdown_angle(touchdown_angle, "start touchdown angle")
        if not math.isfinite(time):
            raise ValueError(f"start time must be finite, got {time!r}")
        self.robot = robot
        self.start_speed, self.start_height = float(speed), float(height)
        self.start_angle, self.start_time = float(touchdown_angle), float(time)
        self.reset()

    def reset(self, time: float | None = None) -> None:
        """Back to the start apex at x = 0, at sim time ``time`` (default: the start time)."""
        self.time = self.start_time if time is None else float(time)
        self.x, self.speed, self.height = 0.0, self.start_speed, self.start_height
        self.index = 0
        self.last_angle = self.start_angle
        self.last_thrust = 0.0
        self.previous: StrideTimeline | None = None
        self.failure: Failure | None = None

    @property
    def apex(self) -> Event:
        """The apex the hopper is at (leg angle: the held liftoff angle, or the start angle)."""
        angle = self.start_angle if self.previous is None else self.previous.stride.liftoff_angle
        return Event("apex", self.index, self.time, self.x, self.height, self.speed, 0.0, angle)

    def mirror_angle(self) -> float:
        """-(liftoff angle of the previous stride); the start angle before the first stride."""
        return self.start_angle if self.previous is None else -self.previous.stride.liftoff_angle

    def fallback_angle(self, rule: str) -> float:
        """The touchdown angle of a fallback rule: 'mirror' or 'hold' (last applied angle)."""
        if rule == "mirror":
            return self.mirror_angle()
        if rule == "hold":
            return self.last_angle
        raise ValueError(f"fallback must be one of {FALLBACKS}, got {rule!r}")

    def preview(self, angle: float, thrust: float = 0.0) -> StrideTimeline:
        """The stride from the current apex with this touchdown angle (rad) and thrust
        (fraction of l0, within the robot's max_thrust), without advancing."""
        if self.failure is not None:
            raise RuntimeError(f"the hopper has failed ({self.failure.describe()}); reset() it first")
        check_touchdown_angle(angle)
        self.robot.check_thrust(thrust)
        r, l0, vs = self.robot, self.robot.leg_length, self.robot.velocity_scale
        s = stride(self.speed / vs, self.height / l0, angle, r.R, r.cof, float(thrust))
        return StrideTimeline(r, self.index, self.time, self.x, s)

    def descent(self, angle: float) -> Descent:
        """The fall from the current apex with the leg held at ``angle`` (rad), until touchdown."""
        check_touchdown_angle(angle)
        return Descent(self.robot, self.index, self.time, self.x, self.speed, self.height, angle)

    def step(self, angle: float, timeline: StrideTimeline | None = None,
             thrust: float = 0.0) -> StrideTimeline:
        """Run one stride with touchdown angle ``angle`` (rad) and thrust ``thrust``
        (fraction of l0, within the robot's max_thrust) and advance to its next apex.

        ``timeline`` may pass a ``preview(angle, thrust)`` of the current apex to skip
        recomputing.  A failed stride leaves the hopper at its failure: ``failure`` is set
        and further steps raise until ``reset()``.
        """
        if (timeline is None or timeline.angle != angle or timeline.thrust != thrust
                or timeline.index != self.index or timeline.t_start != self.time):
            timeline = self.preview(angle, thrust)
        self.last_angle = float(angle)
        self.last_thrust = float(thrust)
        self.index += 1
        if timeline.ok:
            a = timeline.apex
            self.time, self.x, self.speed, self.height = a.time, a.x, a.vx, a.z
            self.previous = timeline
        else:
            self.failure = timeline.failure
            self.time = timeline.t_end
        return timeline


def fixed_point_angle(robot: Robot, speed: float, height: float, points: int = 48) -> float:
    """The 1st-order fixed-point touchdown angle (rad) of an apex (speed m/s, height m).

    The touchdown angle of smallest magnitude whose next apex equals this apex, with
    the foot ahead in the direction of motion; found by scanning the stride map (no
    friction limit) and refining the first sign change with scipy.optimize.brentq.
    ValueError when there is none or the refinement does not converge.
    """
    robot.check_apex(speed, height)
    v, h = speed / robot.velocity_scale, height / robot.leg_length
    sign = 1.0 if v >= 0 else -1.0
    if v == 0.0 and h > 1.0:
        return 0.0

    def f(a):
        s = stride(v, h, sign * a, robot.R)
        return s.apex_speed - v if s.ok else math.nan

    lo = math.acos(h) + 1e-9 if h < 1.0 else 0.0
    grid = np.linspace(lo, 0.5 * math.pi - 1e-3, points)
    prev_a, prev_f = None, math.nan
    for a in grid:
        fa = f(a)
        if math.isfinite(fa) and math.isfinite(prev_f):
            if fa == 0.0:
                return sign * float(a)
            if (fa > 0) != (prev_f > 0):
                try:
                    root = brentq(f, prev_a, a, xtol=1e-14, rtol=1e-14)
                except (RuntimeError, ValueError) as exc:
                    raise ValueError(f"the 1st-order fixed point for apex speed {speed:g} m/s, height "
                                     f"{height:g} m was not resolved between {math.degrees(prev_a):.6g} and "
                                     f"{math.degrees(a):.6g} deg: {exc}") from None
                return sign * float(root)
        prev_a, prev_f = a, fa
    raise ValueError(f"no 1st-order fixed point for apex speed {speed:g} m/s, height {height:g} m "
                     f"({robot.describe()})")
