"""Stride-by-stride SLIP hopper in SI units: the engine behind the simulator node.

``Hopper`` keeps the absolute horizontal position x (m) and the sim time (s) of the
apex the hopper is at; ``Hopper.step(angle, thrust=u)`` runs one apex-to-apex stride with
``stride.stride`` (non-dimensional inside, SI outside) and returns a ``StrideTimeline``:
the SI event records (start apex, touchdown, liftoff, next apex) and ``sample(times)``,
the full state at any sim times within the stride.

Frame: x forward, z up, origin on the ground (x = 0 at the start apex; with a terrain
the world datum z = 0 is the flat ground's level and every height is above it).  Leg angle:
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

Terrain (``Hopper(..., terrain=Terrain)``, lengths in m, x on the hopper's axis: 0 at
the start apex; default None = flat ground at z = 0, the paper's).  Each stride lands on
the ground where its descending foot meets the terrain (``model.terrain.descend``);
stance runs with the foot at that height; a foot that meets a step's face, or is below
the ground under it at the apex, is a stumble, reported with the step (``step_x``,
``step_height``) or the ground (``ground_height``) in the failure's details.

Pushes (``Hopper.push(dvx, dvz, time)``, m/s): a velocity change, as in
``model.simulate``.  In a descending flight the stride restarts from the apex of the new
ballistic arc through the pushed state (model.push; ``StrideTimeline.live_from``: the push
time; the arc's apex is in the past for a downward push, and the foot then meets the
terrain from where it is at the push on), same touchdown angle and thrust; in
stance it acts at the liftoff; in the rising flight (or at liftoff) it moves the next
apex to the new arc's apex (in the past when the push leaves the body falling: the next
stride is then live from the push on, and one whose foot would be below the ground at
the push is a stumble).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np
from scipy.optimize import brentq

from .dynamics import ground_force
from .outcome import Outcome
from .robot import Robot, check_touchdown_angle
from .push import push_arc
from .stride import Stride, stride
from .terrain import Terrain, TerrainGround, descend

__all__ = ["FLIGHT", "STANCE", "Event", "Failure", "Samples", "StrideTimeline", "Descent", "Hopper",
           "Push", "fixed_point_angle", "FALLBACKS", "PUSH_WHERE"]

#: phase codes of ``Samples.phase``
FLIGHT, STANCE = 0, 1
#: fallback rules for a missing or refused touchdown command
FALLBACKS = ("mirror", "hold")
#: where a push acts: in a flight phase at its time, or at the liftoff ending the stance it fell in
PUSH_WHERE = ("flight", "at liftoff")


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

    def __init__(self, robot: Robot, index: int, t_start: float, x_start: float, s: Stride,
                 live_from: float | None = None, rises: tuple = (), details: dict | None = None,
                 pushes: tuple = ()):
        self.robot, self.index, self.stride = robot, index, s
        self.t_start, self.x_start = float(t_start), float(x_start)
        self.live_from = self.t_start if live_from is None else float(live_from)
        # (tau, x, y, vx, vy): the rising flight from a push on (non-dim, x from the start apex)
        self._rises = tuple(rises)
        self.details = dict(details or {})        # added to a failure's details
        self.pushes = tuple(pushes)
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
            px, py = s.touchdown[0] - s.foot_x, s.touchdown[1] - s.ground
            tvx, tvy = s.touchdown[2], s.touchdown[3]
            details = {"leg_rate": (px * tvx + py * tvy) * vs, "touchdown_angle": s.touchdown_angle}
        details.update(self.details)
        return Failure(s.outcome, s.fail_phase, self.t_start + s.fail_time * self._ts,
                       self.x_start + x * l0, y * l0, vx * vs, vy * vs, details)

    # -- dense state ------------------------------------------------------------------
    def sample(self, times) -> Samples:
        """State at sim times (s) within [live_from, t_end]; ValueError outside."""
        t = _sample_times(times, self.live_from, self.t_end, "stride")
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
        # descending flight from the start apex (before it: the rising arc to it)
        tf = tau[fall]
        x[fall], y[fall] = s.start_speed * tf, s.start_height - 0.5 * tf * tf
        vx[fall], vy[fall] = s.start_speed, -tf
        if has_stance:
            st = ~fall & (tau <= t_lo)
            if st.any():
                px, py, svx, svy = s.stance_state(tau[st] - t_td)   # py: above the foot's ground
                x[st], y[st], vx[st], vy[st] = px, py + s.ground, svx, svy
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
                tr = tau[rise]
                t0, x0, y0, vx0, vy0 = (np.full(tr.shape, v) for v in (t_lo, lx, ly, lvx, lvy))
                for tp, *pushed in self._rises:        # from a push on: the pushed arc
                    later = tr >= tp
                    for arr, v in zip((t0, x0, y0, vx0, vy0), (tp, *pushed)):
                        arr[later] = v
                d = tr - t0
                x[rise], y[rise] = x0 + vx0 * d, y0 + vy0 * d - 0.5 * d * d
                vx[rise], vy[rise] = vx0, vy0 - d
                angle[rise] = s.liftoff_angle
                if s.thrust != 0.0:         # the leg holds its liftoff length up to the apex
                    length[rise] = math.hypot(lx - s.foot_x, ly - s.ground)
        return Samples(t, self.x_start + x * l0, y * l0, vx * vs, vy * vs, phase, angle,
                       angle_rate / ts, length * l0, rate * vs, spring * fs, fx * fs, fz * fs)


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

    def __init__(self, robot: Robot, index: int, t_start: float, x_start: float,
                 speed: float, height: float, angle: float, ground: float = 0.0,
                 face_time: float | None = None, floor: float = 0.0, live_from: float | None = None):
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
        return Samples(t, self.x_start + self.speed * tf, self.height - 0.5 * g * tf * tf,
                       np.full(t.shape, self.speed), -g * tf, np.full(t.shape, FLIGHT, dtype=np.int8),
                       np.full(t.shape, self.angle), zero, np.full(t.shape, self.robot.leg_length),
                       zero, zero, zero, zero)


def _stumble(robot: Robot, speed: float, height: float, angle: float, thrust: float,
             ground: float, tau: float) -> Stride:
    """A stride (non-dim) that stumbles in its descending flight tau after its apex."""
    return Stride(R=robot.R, cof=robot.cof, start_speed=float(speed), start_height=float(height),
                  touchdown_angle=float(angle), thrust=float(thrust), ground=float(ground),
                  outcome=Outcome.STUMBLE, fail_phase="flight", fail_time=float(tau),
                  fail_state=(speed * tau, height - 0.5 * tau * tau, float(speed), -tau))


def _level(terrain: Terrain, piece: int) -> float:
    return float(terrain.heights[piece]) if piece >= 0 else terrain.base


class Hopper:
    """A SLIP hopper advanced stride by stride, in SI units.

    robot: the Robot; speed (m/s), height (m): the start apex; touchdown_angle (rad):
    the start angle, used by the fallback rules before any stride was run ('mirror' of
    the start state and 'hold' both give it); time (s): sim time of the start apex;
    terrain: the ground (model.terrain.Terrain, m, x from the start apex; None: flat at
    z = 0).  ``current`` is the stride stepped last (None before the first);
    ``live_from`` the earliest time the state describes the body (the apex time, or a
    push after it).
    """

    def __init__(self, robot: Robot, speed: float, height: float, touchdown_angle: float,
                 time: float = 0.0, terrain: Terrain | None = None):
        if not isinstance(robot, Robot):
            raise TypeError(f"robot must be a Robot, got {type(robot).__name__}")
        if terrain is not None and not isinstance(terrain, Terrain):
            raise TypeError(f"terrain must be a Terrain or None, got {type(terrain).__name__}")
        robot.check_apex(speed, height)
        check_touchdown_angle(touchdown_angle, "start touchdown angle")
        if not math.isfinite(time):
            raise ValueError(f"start time must be finite, got {time!r}")
        self.robot = robot
        self.terrain = terrain
        self._terrain_l0 = None if terrain is None else terrain.scaled(1.0 / robot.leg_length)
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
        self.current: StrideTimeline | None = None
        self.failure: Failure | None = None
        self.live_from = self.time
        self._apex_pushes: tuple = ()          # pushes that moved the apex the hopper is at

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

    @staticmethod
    def _beyond_reach(angle: float, actuated: bool) -> bool:
        """True for an actuated angle at or beyond the horizontal (it cannot reach the
        ground); otherwise the angle must be a valid touchdown angle."""
        if actuated and math.isfinite(angle) and abs(angle) >= 0.5 * math.pi:
            return True
        check_touchdown_angle(angle)
        return False

    def preview(self, angle: float, thrust: float = 0.0, actuated: bool = False) -> StrideTimeline:
        """The stride from the current apex with this touchdown angle (rad) and thrust
        (fraction of l0, within the robot's max_thrust), without advancing.  actuated:
        the angle is what an actuator did, and a finite one at or beyond +-90 deg (the
        leg horizontal or above: it cannot reach the ground) is a stumble at the apex
        instead of a ValueError."""
        if self.failure is not None:
            raise RuntimeError(f"the hopper has failed ({self.failure.describe()}); reset() it first")
        beyond = self._beyond_reach(angle, actuated)
        self.robot.check_thrust(thrust)
        if beyond:
            r = self.robot
            s = _stumble(r, self.speed / r.velocity_scale, self.height / r.leg_length, angle, thrust, 0.0, 0.0)
            return StrideTimeline(r, self.index, self.time, self.x, s, self.live_from,
                                  details={"reason": "the leg is at or beyond the horizontal"},
                                  pushes=self._apex_pushes)
        tl = self._timeline(self.index, self.time, self.x, self.speed, self.height, float(angle),
                            float(thrust), self.live_from)
        tl.pushes = self._apex_pushes
        return tl

    def _landing(self, t0: float, x0: float, speed: float, height: float, angle: float,
                 live_from: float):
        """Where the descending foot meets the terrain: (ground l0, ground m, None) where it
        lands; (NaN, ground m under the foot, None) below the ground at the apex; (NaN,
        ground m before the step, (tau non-dim, step x m, step height m)) at a face.  A
        descent live from after its apex (a push) meets the ground from the foot at
        live_from on (model.push)."""
        r = self.robot
        l0 = r.leg_length
        nd, si = self._terrain_l0, self.terrain
        v, h, x = speed / r.velocity_scale, height / l0, x0 / l0
        start = None
        if live_from > t0:
            start = (x0 + speed * (live_from - t0)) / l0 + math.sin(angle)
        land = descend(TerrainGround(nd), 0, x, h, v, angle, nd.edges.size, start)
        ground, piece, tau = float(land.ground[0]), int(land.piece[0]), float(land.face_time[0])
        if not math.isnan(ground):
            return ground, _level(si, piece), None
        if math.isnan(tau):                                # below the ground under it at the apex
            return math.nan, _level(si, piece), None
        k = piece if v > 0 else piece + 1                  # the step's edge; piece: beyond it
        return math.nan, _level(si, piece - 1 if v > 0 else piece + 1), (tau, float(si.edges[k]), _level(si, piece))

    def _timeline(self, index: int, t0: float, x0: float, speed: float, height: float,
                  angle: float, thrust: float, live_from: float) -> StrideTimeline:
        """The stride from the apex (t0 s, x0 m, speed m/s, height m) on the terrain."""
        r = self.robot
        l0, vs, ts = r.leg_length, r.velocity_scale, r.time_scale
        v, h = speed / vs, height / l0
        details: dict = {}
        if self._terrain_l0 is None:
            s = stride(v, h, angle, r.R, r.cof, thrust)
        else:
            ground, ground_m, face = self._landing(t0, x0, speed, height, angle, live_from)
            details = {"ground_height": ground_m}
            if face is not None:                  # the foot meets a step's face
                tau, step_x, step_height = face
                s = _stumble(r, v, h, angle, thrust, ground_m / l0, tau)
                details.update(step_x=step_x, step_height=step_height)
            elif math.isnan(ground):              # the foot below the ground under it at the apex
                s = _stumble(r, v, h, angle, thrust, ground_m / l0, 0.0)
            else:
                s = stride(v, h, angle, r.R, r.cof, thrust, ground=ground)
        if live_from > t0:          # a stride live from a push on: nothing of it happens before
            first = s.t_touchdown if math.isfinite(s.t_touchdown) else s.fail_time
            if math.isfinite(first) and t0 + first * ts < live_from:
                s = _stumble(r, v, h, angle, thrust, s.ground, (live_from - t0) / ts)
                details["reason"] = ("at this touchdown angle the foot is below the ground when "
                                     "the push leaves the body falling")
        return StrideTimeline(r, index, t0, x0, s, live_from, details=details)

    def descent(self, angle: float, actuated: bool = False) -> Descent:
        """The fall from the current apex with the leg held at ``angle`` (rad), until
        touchdown (actuated: as in preview)."""
        beyond = self._beyond_reach(angle, actuated)
        r = self.robot
        ts = r.time_scale
        ground, face_time, floor = 0.0, None, 0.0
        if beyond:
            ground = math.nan
        elif self._terrain_l0 is not None:
            landing, ground, face = self._landing(self.time, self.x, self.speed, self.height, angle,
                                                  self.live_from)
            if math.isnan(landing):
                ground = math.nan
                face_time = None if face is None else face[0] * ts
            floor = float(self.terrain.height(self.x))
        d = Descent(r, self.index, self.time, self.x, self.speed, self.height, angle, ground,
                    face_time, floor, self.live_from)
        if not d.stumbles and d.touchdown_time < self.live_from:     # the foot below the ground at the push
            d = Descent(r, self.index, self.time, self.x, self.speed, self.height, angle, math.nan,
                        self.live_from - self.time, floor, self.live_from)
        return d

    def step(self, angle: float, timeline: StrideTimeline | None = None,
             thrust: float = 0.0) -> StrideTimeline:
        """Run one stride with touchdown angle ``angle`` (rad) and thrust ``thrust``
        (fraction of l0, within the robot's max_thrust) and advance to its next apex.

        ``timeline`` may pass a ``preview(angle, thrust)`` of the current apex to skip
        recomputing.  A failed stride leaves the hopper at its failure: ``failure`` is set
        and further steps raise until ``reset()`` (a push before the failure can still
        re-plan the stride: see ``push``).
        """
        if (timeline is None or timeline.angle != angle or timeline.thrust != thrust
                or timeline.index != self.index or timeline.t_start != self.time):
            timeline = self.preview(angle, thrust)
        self.last_angle = float(angle)
        self.last_thrust = float(thrust)
        self.index += 1
        self._advance(timeline)
        return timeline

    def _advance(self, timeline: StrideTimeline) -> None:
        """The hopper at the end of ``timeline``, the stride stepped last."""
        self.current = timeline
        self._apex_pushes = ()
        if timeline.ok:
            a = timeline.apex
            self.time, self.x, self.speed, self.height = a.time, a.x, a.vx, a.z
            self.previous = timeline
            self.failure = None
            self.live_from = max([a.time, timeline.live_from, *(p.time for p in timeline.pushes)])
        else:
            self.failure = timeline.failure
            self.time = timeline.t_end

    # -- pushes ---------------------------------------------------------------------------
    def _arc(self, x: float, z: float, vx: float, vz: float, t: float) -> tuple[float, float, float]:
        """(x m, z m, time s) of the apex of the ballistic arc through (x, z) at time t with
        velocity (vx, vz) (model.simulate's arc, in SI)."""
        r = self.robot
        l0, vs = r.leg_length, r.velocity_scale
        xa, za, _, ta = push_arc(x / l0, z / l0, vx / vs, vz / vs)
        return xa * l0, za * l0, t + ta * r.time_scale

    def _record(self, requested, t, where, dvx, dvz, index, x, z, vx, vz) -> Push:
        m = self.robot.mass
        de = 0.5 * m * ((vx + dvx) ** 2 + (vz + dvz) ** 2 - vx * vx - vz * vz)
        return Push(float(requested), float(t), where, float(dvx), float(dvz), int(index),
                    float(x), float(z), float(vx), float(vz), float(de))

    def push(self, dvx: float, dvz: float, time: float | None = None, angle: float | None = None) -> Push:
        """A velocity change (dvx, dvz m/s) at sim time ``time`` (s; default the hopper's
        time, the apex it is at), as model.simulate applies pushes: in the descending
        flight the stride restarts from the new arc's apex with the same touchdown angle
        and thrust; in stance the push acts at the liftoff; in the rising flight the next
        apex moves to the new arc's apex.

        A time within the stride stepped last (``current``: from its live_from to its end,
        a failure included) re-plans that stride from the push; a time at or after the
        apex the hopper is at moves that apex (the push is in its descending flight:
        ``angle``, the leg angle in effect, checks that it comes before the touchdown).
        Returns the ``Push`` record (its ``timeline``: the re-planned stride, or None).
        ValueError (nothing changed) for a non-finite value, a time before the state the
        hopper holds, one after the touchdown at ``angle``, a push in a stance that fails
        before its liftoff, or a new apex beyond the stride maps' range.
        """
        for name, value in (("dvx", dvx), ("dvz", dvz)):
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ValueError(f"push {name} must be a finite number (m/s), got {value!r}")
        t = self.time if time is None else time
        if not (isinstance(t, (int, float)) and math.isfinite(t)):
            raise ValueError(f"push time must be a finite number (s), got {time!r}")
        t = float(t)
        tl = self.current
        if tl is not None and tl.live_from <= t < tl.t_end:
            return self._push_stride(tl, t, float(dvx), float(dvz))
        if self.failure is not None:
            raise RuntimeError(f"the hopper has failed ({self.failure.describe()}); reset() it first")
        if t < self.live_from - 1e-12:
            raise ValueError(f"a push at t={t:.9g} s comes before the hopper's state (t={self.live_from:.9g} s)")
        if angle is not None:
            d = self.descent(angle, actuated=True)
            limit = d.deadline if d.stumbles else d.touchdown_time
            if t >= limit:
                raise ValueError(f"a push at t={t:.9g} s comes after the touchdown (t={limit:.9g} s) "
                                 f"at the leg angle {angle:.6g} rad")
        g, tau = self.robot.gravity, t - self.time
        x, z, vx, vz = self.x + self.speed * tau, self.height - 0.5 * g * tau * tau, self.speed, -g * tau
        vx2, vz2 = vx + dvx, vz + dvz
        xa, za, ta = self._arc(x, z, vx2, vz2, t)
        if za > 0:
            self.robot.check_apex(vx2, za)
        record = self._record(t, t, "flight", dvx, dvz, self.index, x, z, vx, vz)
        self.time, self.x, self.speed, self.height = ta, xa, vx2, za
        self.live_from = t
        self._apex_pushes += (record,)
        return record

    def _push_stride(self, tl: StrideTimeline, t: float, dvx: float, dvz: float) -> Push:
        """Re-plan the stride stepped last with a push at t (within it)."""
        r = self.robot
        l0, vs, ts = r.leg_length, r.velocity_scale, r.time_scale
        t_td = tl.touchdown.time if tl.touchdown is not None else math.inf
        if t < t_td:                                       # descending flight: a new arc, same angle
            smp = tl.sample([t])
            x, z, vx, vz = (float(a[0]) for a in (smp.x, smp.z, smp.vx, smp.vz))
            vx2, vz2 = vx + dvx, vz + dvz
            xa, za, ta = self._arc(x, z, vx2, vz2, t)
            record = self._record(t, t, "flight", dvx, dvz, tl.index, x, z, vx, vz)
            new = self._timeline(tl.index, ta, xa, vx2, za, tl.angle, tl.thrust, live_from=t)
            new.pushes = tl.pushes + (record,)
        else:
            lo = tl.liftoff
            if lo is None:
                raise ValueError(f"the stride fails in stance ({tl.outcome.label} at t={tl.t_end:.6g} s) "
                                 "before its liftoff: no flight phase follows for the push")
            if t <= lo.time:
                where, t_act = ("at liftoff" if t < lo.time else "flight"), lo.time
                x, z, vx, vz = lo.x, lo.z, lo.vx, lo.vz
            else:
                where, t_act = "flight", t
                smp = tl.sample([t])
                x, z, vx, vz = (float(a[0]) for a in (smp.x, smp.z, smp.vx, smp.vz))
            vx2, vz2 = vx + dvx, vz + dvz
            xa, za, ta = self._arc(x, z, vx2, vz2, t_act)
            record = self._record(t, t_act, where, dvx, dvz, tl.index, x, z, vx, vz)
            s = tl.stride
            tau = (t_act - tl.t_start) / ts
            fields = dict(apex_x=(xa - tl.x_start) / l0, apex_height=za / l0, apex_speed=vx2 / vs,
                          t_rise=(ta - lo.time) / ts, push=(tau, dvx / vs, dvz / vs))
            if s.outcome is Outcome.NO_APEX and vz2 > 0:      # pushed up at liftoff: an apex after all
                fields.update(outcome=Outcome.OK, fail_phase=None, fail_time=math.nan,
                              fail_state=(math.nan,) * 4)
            rises = tl._rises + ((tau, (x - tl.x_start) / l0, z / l0, vx2 / vs, vz2 / vs),)
            new = StrideTimeline(r, tl.index, tl.t_start, tl.x_start, replace(s, **fields), tl.live_from,
                                 rises, tl.details, tl.pushes + (record,))
            if new.ok and za > 0:
                r.check_apex(vx2, za)
        self._advance(new)
        return replace(record, timeline=new)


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
