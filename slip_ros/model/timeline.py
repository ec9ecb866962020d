"""One stride of the hopper in SI units, as records: its events, its failure, the dense
state at any time (:class:`StrideTimeline`), and the closed-form fall before a touchdown
is decided (:class:`Descent`).  model.hopper builds them; frame, angles, thrust and forces
are as model.hopper describes them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from .dynamics import ground_force
from .outcome import Outcome
from .robot import Robot
from .stride import Stride

__all__ = [
    "FLIGHT",
    "STANCE",
    "PUSH_WHERE",
    "Event",
    "Failure",
    "Samples",
    "Push",
    "StrideTimeline",
    "Descent",
]

#: phase codes of ``Samples.phase``
FLIGHT, STANCE = 0, 1
#: where a push acts: in a flight phase at its time, or at the liftoff ending the stance it fell in
PUSH_WHERE = ("flight", "at liftoff")


def _sample_times(times, t_start: float, t_end: float, what: str) -> np.ndarray:
    """Sim times (s) as an array, ValueError unless all lie in [t_start, t_end]."""
    t = np.asarray(times, dtype=float)
    tol = 1e-9 * max(1.0, abs(t_end))
    if t.size and (not np.all(np.isfinite(t)) or t.min() < t_start - tol or t.max() > t_end + tol):
        raise ValueError(
            f"sample times must lie in the {what} [{t_start:.9g}, {t_end:.9g}] s, "
            f"got [{t.min():.9g}, {t.max():.9g}] s"
        )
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
        extra = ", ".join(
            f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}" for k, v in self.details.items()
        )
        return (
            f"{self.outcome.label} in {self.phase} at t={self.time:.6g} s, "
            f"x={self.x:.6g} m, z={self.z:.6g} m" + (f" ({extra})" if extra else "")
        )


class Samples(NamedTuple):
    """Body and leg state at an array of sim times (SI; arrays of the times' shape)."""

    t: np.ndarray
    x: np.ndarray
    z: np.ndarray
    vx: np.ndarray
    vz: np.ndarray
    phase: np.ndarray  # FLIGHT or STANCE
    leg_angle: np.ndarray  # rad from the vertical, + = foot ahead
    leg_angle_rate: np.ndarray  # rad/s
    leg_length: np.ndarray  # m
    leg_rate: np.ndarray  # m/s, + = extending
    spring_force: np.ndarray  # N, + = compression
    ground_force_x: np.ndarray  # N, horizontal force of the ground on the foot
    ground_force_z: np.ndarray  # N, normal force


@dataclass(frozen=True)
class Push:
    """A push the hopper took (SI).  ``requested``: the time asked for (s); ``time``: when
    it acted (s; the liftoff for one that fell in a stance); ``where``: 'flight' or 'at
    liftoff'; dvx, dvz (m/s); ``stride``: the index of the stride it acted in; x, z, vx,
    vz: the body just before it (m, m/s); ``energy_change``: m/2 (|v + dv|^2 - |v|^2)
    (J); ``timeline``: the stride in progress as re-planned by the push (None when the
    push moved the apex the hopper was at)."""

    requested: float
    time: float
    where: str
    dvx: float
    dvz: float
    stride: int
    x: float
    z: float
    vx: float
    vz: float
    energy_change: float
    timeline: object = field(default=None, repr=False, compare=False)


class StrideTimeline:
    """One stride in SI units, starting at sim time ``t_start`` and position ``x_start``.

    ``start`` is the apex the stride starts from; ``touchdown``, ``liftoff`` and ``apex``
    (the next apex) are Events, or None where the stride failed before reaching them
    (a slip voids the liftoff: the foot no longer stays pinned).  ``failure`` is None
    for an OK stride.  ``t_end`` is the next apex time, or the failure time.

    ``live_from`` (s, default t_start) is the earliest time the timeline describes the
    body: after a push in the descending flight the stride starts at the apex of the
    new arc (earlier or later than the push), and only the part from the push on is
    the body's.  ``pushes``: the ``Push`` records that acted in the stride.  ``details``:
    values a failure reports besides its own (on a terrain: ground_height, and step_x,
    step_height at a step's face).  Heights are above the world datum; in stance the
    foot stands at (foot x, the stride's ground).
    """

    def __init__(
        self,
        robot: Robot,
        index: int,
        t_start: float,
        x_start: float,
        s: Stride,
        live_from: float | None = None,
        rises: tuple = (),
        details: dict | None = None,
        pushes: tuple = (),
    ):
        self.robot, self.index, self.stride = robot, index, s
        self.t_start, self.x_start = float(t_start), float(x_start)
        self.live_from = self.t_start if live_from is None else float(live_from)
        # (tau, x, y, vx, vy): the rising flight from a push on (non-dim, x from the start apex)
        self.rises = tuple(rises)
        self.details = dict(details or {})  # added to a failure's details
        self.pushes = tuple(pushes)
        self.angle = s.touchdown_angle
        self.thrust = s.thrust
        l0, ts, vs = robot.leg_length, robot.time_scale, robot.velocity_scale
        self._l0, self._ts, self._vs, self._fs = l0, ts, vs, robot.force_scale

        def event(kind, tau, state, angle):
            x, y, vx, vy = state
            return Event(
                kind,
                index,
                self.t_start + tau * ts,
                self.x_start + x * l0,
                y * l0,
                vx * vs,
                vy * vs,
                float(angle),
            )

        self.start = event(
            "apex", 0.0, (0.0, s.start_height, s.start_speed, 0.0), s.touchdown_angle
        )
        has_td = math.isfinite(s.t_touchdown)
        self.touchdown = (
            event("touchdown", s.t_touchdown, s.touchdown, s.touchdown_angle) if has_td else None
        )
        physical_lo = math.isfinite(s.stance_time) and s.outcome in (Outcome.OK, Outcome.NO_APEX)
        self.liftoff = (
            event("liftoff", s.t_touchdown + s.stance_time, s.liftoff, s.liftoff_angle)
            if physical_lo
            else None
        )
        if s.ok:
            self.apex = event(
                "apex", s.duration, (s.apex_x, s.apex_height, s.apex_speed, 0.0), s.liftoff_angle
            )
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
    def ground(self) -> float:
        """Height (m) of the ground the foot lands on (0 on flat ground; with a terrain its
        height as given, or of the ground under the foot where it stumbles)."""
        return self.details.get("ground_height", self.stride.ground * self._l0)

    @property
    def energy_change(self) -> float:
        """Next apex energy - start apex energy (J) from the thrust; 0 at zero thrust; NaN
        where the stride does not lift off.  (A push's energy is its Push record's.)"""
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
            details = {
                "apex_height": s.start_height * l0,
                "leg_reach": l0 * math.cos(s.touchdown_angle),
                "touchdown_angle": s.touchdown_angle,
            }
        elif s.outcome is Outcome.SLIP:
            details = {
                "friction_ratio": s.friction_ratio,
                "cof": r.cof,
                "touchdown_angle": s.touchdown_angle,
            }
        elif s.outcome is Outcome.FALL:
            details = {
                "max_compression": s.max_compression * l0,
                "touchdown_angle": s.touchdown_angle,
            }
        elif s.outcome is Outcome.NO_LIFTOFF:
            details = {
                "stance_time_limit": (s.fail_time - s.t_touchdown) * self._ts,
                "max_compression": s.max_compression * l0,
            }
        elif s.outcome is Outcome.NO_APEX:
            details = {"liftoff_vz": s.liftoff[3] * vs, "liftoff_angle": s.liftoff_angle}
        elif s.outcome is Outcome.UNLOADED_TOUCHDOWN:
            px, py = s.touchdown[0] - s.foot_x, s.touchdown[1] - s.ground
            tvx, tvy = s.touchdown[2], s.touchdown[3]
            details = {"leg_rate": (px * tvx + py * tvy) * vs, "touchdown_angle": s.touchdown_angle}
        details.update(self.details)
        return Failure(
            s.outcome,
            s.fail_phase,
            self.t_start + s.fail_time * self._ts,
            self.x_start + x * l0,
            y * l0,
            vx * vs,
            vy * vs,
            details,
        )

    # -- dense state ------------------------------------------------------------------
    def sample(self, times) -> Samples:
        """State at sim times (s) within [live_from, t_end]; ValueError outside."""
        t = _sample_times(times, self.live_from, self.t_end, "stride")
        s, l0, ts, vs, fs = self.stride, self._l0, self._ts, self._vs, self._fs
        tau = (t - self.t_start) / ts  # non-dim time since the start apex
        shape = t.shape
        x, y, vx, vy = (np.empty(shape) for _ in range(4))
        angle = np.full(shape, s.touchdown_angle)
        angle_rate, length, rate = np.zeros(shape), np.ones(shape), np.zeros(shape)
        fx, fz, spring = np.zeros(shape), np.zeros(shape), np.zeros(shape)  # spring: units of m*g
        phase = np.full(shape, FLIGHT, dtype=np.int8)

        t_td = s.t_touchdown if math.isfinite(s.t_touchdown) else math.inf
        t_lo = s.t_touchdown + s.stance_time if math.isfinite(s.stance_time) else math.inf
        has_stance = s.stance_solution is not None
        fall = tau < t_td if has_stance else np.ones(shape, bool)
        # descending flight from the start apex (before it: the rising arc to it)
        tf = tau[fall]
        x[fall], y[fall] = s.start_speed * tf, s.start_height - 0.5 * tf * tf
        vx[fall], vy[fall] = s.start_speed, -tf
        if has_stance:
            st = ~fall & (tau <= t_lo)
            if st.any():
                px, py, svx, svy = s.stance_state(tau[st] - t_td)  # py: above the foot's ground
                x[st], y[st], vx[st], vy[st] = px, py + s.ground, svx, svy
                rx = px - s.foot_x
                leg = np.hypot(rx, py)
                rest = s.rest_length(tau[st] - t_td)
                angle[st] = np.arctan2(-rx, py)
                angle_rate[st] = (rx * svy - py * svx) / (leg * leg)
                length[st], rate[st] = leg, (rx * svx + py * svy) / leg
                gx, gz = ground_force(np.stack((rx, py)), s.R, rest)
                fx[st], fz[st] = gx, gz
                spring[st] = (rest - leg) * s.R
                phase[st] = STANCE
            rise = ~fall & ~st
            if rise.any():
                lx, ly, lvx, lvy = s.liftoff
                tr = tau[rise]
                t0, x0, y0, vx0, vy0 = (np.full(tr.shape, v) for v in (t_lo, lx, ly, lvx, lvy))
                for tp, *pushed in self.rises:  # from a push on: the pushed arc
                    later = tr >= tp
                    for arr, v in zip((t0, x0, y0, vx0, vy0), (tp, *pushed), strict=False):
                        arr[later] = v
                d = tr - t0
                x[rise], y[rise] = x0 + vx0 * d, y0 + vy0 * d - 0.5 * d * d
                vx[rise], vy[rise] = vx0, vy0 - d
                angle[rise] = s.liftoff_angle
                if s.thrust != 0.0:  # the leg holds its liftoff length up to the apex
                    length[rise] = math.hypot(lx - s.foot_x, ly - s.ground)
        return Samples(
            t,
            self.x_start + x * l0,
            y * l0,
            vx * vs,
            vy * vs,
            phase,
            angle,
            angle_rate / ts,
            length * l0,
            rate * vs,
            spring * fs,
            fx * fs,
            fz * fs,
        )


class Descent:
    """The ballistic fall from the hopper's apex toward touchdown with the leg held at
    ``angle``: closed form, cheap, for showing the descent before the stride is decided.

    ``touchdown_time`` (= ``t_end``) is when the foot reaches the ground at this angle
    (``ground``, m: the height it lands on).  If the foot does not land (``stumbles``:
    the stride at this angle fails) touchdown_time is ``t_start``; the descent then runs
    until the foot meets a step's face (``face_time`` s after the apex: the fault), or
    else until the body would reach the ground under it (``floor``, m), the latest any
    angle could touch down.  ``deadline``: the latest sim time a command for this angle
    can still act (its touchdown, the face, or inf).  Duck-types the part of
    StrideTimeline a publisher needs: sample(), t_start, live_from, t_end, ok (True),
    touchdown/liftoff (None: no event inside a descent).
    """

    ok = True
    touchdown = liftoff = None

    def __init__(
        self,
        robot: Robot,
        index: int,
        t_start: float,
        x_start: float,
        speed: float,
        height: float,
        angle: float,
        ground: float = 0.0,
        face_time: float | None = None,
        floor: float = 0.0,
        live_from: float | None = None,
    ):
        self.robot, self.index, self.angle = robot, index, float(angle)
        self.t_start, self.x_start, self.speed, self.height = t_start, x_start, speed, height
        self.live_from = t_start if live_from is None else float(live_from)
        self.ground = ground
        g = robot.gravity
        drop = height - robot.leg_length * math.cos(angle) - ground
        self.stumbles = not drop > 0
        self.touchdown_time = t_start + (0.0 if self.stumbles else math.sqrt(2.0 * drop / g))
        if face_time is not None:
            self.t_end = self.deadline = t_start + face_time
        elif self.stumbles:
            self.t_end = t_start + math.sqrt(2.0 * max(height - floor, 0.0) / g)
            self.deadline = math.inf
        else:
            self.t_end = self.deadline = self.touchdown_time

    def sample(self, times) -> Samples:
        """State at sim times (s) within [live_from, t_end]; ValueError outside."""
        t = _sample_times(times, self.live_from, self.t_end, "descent")
        g, tf = self.robot.gravity, t - self.t_start
        zero = np.zeros(t.shape)
        return Samples(
            t,
            self.x_start + self.speed * tf,
            self.height - 0.5 * g * tf * tf,
            np.full(t.shape, self.speed),
            -g * tf,
            np.full(t.shape, FLIGHT, dtype=np.int8),
            np.full(t.shape, self.angle),
            zero,
            np.full(t.shape, self.robot.leg_length),
            zero,
            zero,
            zero,
            zero,
        )
