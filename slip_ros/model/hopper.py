"""Stride-by-stride SLIP hopper in SI units: the engine behind the simulator node.

``Hopper`` keeps the absolute horizontal position x (m) and the sim time (s) of the
apex the hopper is at; ``Hopper.step(angle, thrust=u)`` runs one apex-to-apex stride with
``stride.stride`` (non-dimensional inside, SI outside) and returns a ``StrideTimeline``
(model.timeline): the SI event records (start apex, touchdown, liftoff, next apex) and
``sample(times)``, the full state at any sim times within the stride.

Frame: x forward, z up, origin on the ground (x = 0 at the start apex; with a terrain
the world datum z = 0 is the flat ground's level and every height is above it).  Leg angle:
rad from the vertical, positive when the foot is ahead of the body (+x).  The leg is
massless: in flight it holds its angle at rest length.  Before touchdown it holds the
commanded touchdown angle (set at the apex the stride starts from); after liftoff it
keeps the liftoff angle until the next apex, where the next command takes over; or the
leg follows a schedule of the time since the apex (``preview_schedule``: model.scheduled).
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
from dataclasses import replace

import numpy as np

from .flight import ScheduleSI
from .pushed import arc_apex, push_after_liftoff, push_record
from .robot import Robot, check_touchdown_angle
from .scheduled import schedule_descent, schedule_timeline
from .stride import stride, stumble_in_flight
from .terrain import Terrain, TerrainGround, descend
from .timeline import (
    FLIGHT,
    PUSH_WHERE,
    STANCE,
    Descent,
    Event,
    Failure,
    Push,
    Samples,
    StrideTimeline,
)

__all__ = [
    "FLIGHT",
    "STANCE",
    "Event",
    "Failure",
    "Samples",
    "StrideTimeline",
    "Descent",
    "Hopper",
    "Push",
    "fixed_point_angle",
    "FALLBACKS",
    "PUSH_WHERE",
]

#: fallback rules for a missing or refused touchdown command
FALLBACKS = ("mirror", "hold")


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

    def __init__(
        self,
        robot: Robot,
        speed: float,
        height: float,
        touchdown_angle: float,
        time: float = 0.0,
        terrain: Terrain | None = None,
    ):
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
        self.answer_time = self.time  # s: the apex as reached, before a push moved it
        self._apex_pushes: tuple = ()  # pushes that moved the apex the hopper is at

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
            raise RuntimeError(
                f"the hopper has failed ({self.failure.describe()}); reset() it first"
            )
        beyond = self._beyond_reach(angle, actuated)
        self.robot.check_thrust(thrust)
        if beyond:
            r = self.robot
            v, h = self.speed / r.velocity_scale, self.height / r.leg_length
            s = stumble_in_flight(v, h, angle, r.R, r.cof, thrust, 0.0, 0.0)
            return StrideTimeline(
                r,
                self.index,
                self.time,
                self.x,
                s,
                self.live_from,
                details={"reason": "the leg is at or beyond the horizontal"},
                pushes=self._apex_pushes,
            )
        tl = self._timeline(
            self.index,
            self.time,
            self.x,
            self.speed,
            self.height,
            float(angle),
            float(thrust),
            self.live_from,
        )
        tl.pushes = self._apex_pushes
        return tl

    def preview_schedule(self, schedule: ScheduleSI, offset: float = 0.0) -> StrideTimeline:
        """The stride from the current apex with the leg on ``schedule`` (a checked
        model.flight.ScheduleSI: s since the apex as reached, ``answer_time``), ``offset``
        rad added all flight, without advancing; ``step(tl.angle, tl, tl.thrust)`` steps it."""
        if self.failure is not None:
            raise RuntimeError(
                f"the hopper has failed ({self.failure.describe()}); reset() it first"
            )
        tl = schedule_timeline(
            self, self.index, self.time, self.x, self.speed, self.height, schedule,
            self.answer_time, self.live_from, offset,
        )  # fmt: skip
        tl.pushes = self._apex_pushes
        return tl

    def schedule_descent(self, schedule: ScheduleSI, offset: float = 0.0) -> Descent:
        """The fall from the current apex with the leg on ``schedule``, until touchdown."""
        return schedule_descent(self, schedule, offset)

    def _landing(
        self, t0: float, x0: float, speed: float, height: float, angle: float, live_from: float
    ):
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
        if math.isnan(tau):  # below the ground under it at the apex
            return math.nan, _level(si, piece), None
        k = piece if v > 0 else piece + 1  # the step's edge; piece: beyond it
        before = _level(si, piece - 1 if v > 0 else piece + 1)
        return math.nan, before, (tau, float(si.edges[k]), _level(si, piece))

    def _timeline(
        self,
        index: int,
        t0: float,
        x0: float,
        speed: float,
        height: float,
        angle: float,
        thrust: float,
        live_from: float,
    ) -> StrideTimeline:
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
            if face is not None:  # the foot meets a step's face
                tau, step_x, step_height = face
                s = stumble_in_flight(v, h, angle, r.R, r.cof, thrust, ground_m / l0, tau)
                details.update(step_x=step_x, step_height=step_height)
            elif math.isnan(ground):  # the foot below the ground under it at the apex
                s = stumble_in_flight(v, h, angle, r.R, r.cof, thrust, ground_m / l0, 0.0)
            else:
                s = stride(v, h, angle, r.R, r.cof, thrust, ground=ground)
        if live_from > t0:  # a stride live from a push on: nothing of it happens before
            first = s.t_touchdown if math.isfinite(s.t_touchdown) else s.fail_time
            if math.isfinite(first) and t0 + first * ts < live_from:
                s = stumble_in_flight(
                    v, h, angle, r.R, r.cof, thrust, s.ground, (live_from - t0) / ts
                )
                details["reason"] = (
                    "at this touchdown angle the foot is below the ground when "
                    "the push leaves the body falling"
                )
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
            landing, ground, face = self._landing(
                self.time, self.x, self.speed, self.height, angle, self.live_from
            )
            if math.isnan(landing):
                ground = math.nan
                face_time = None if face is None else face[0] * ts
            floor = float(self.terrain.height(self.x))

        def fall(ground: float, face_time: float | None) -> Descent:
            return Descent(
                r,
                self.index,
                self.time,
                self.x,
                self.speed,
                self.height,
                angle,
                ground,
                face_time,
                floor,
                self.live_from,
            )

        d = fall(ground, face_time)
        if not d.stumbles and d.touchdown_time < self.live_from:  # foot below ground at the push
            d = fall(math.nan, self.live_from - self.time)
        return d

    def step(
        self, angle: float, timeline: StrideTimeline | None = None, thrust: float = 0.0
    ) -> StrideTimeline:
        """Run one stride with touchdown angle ``angle`` (rad) and thrust ``thrust``
        (fraction of l0, within the robot's max_thrust) and advance to its next apex.

        ``timeline`` may pass a ``preview(angle, thrust)`` (or a ``preview_schedule``) of
        the current apex to skip recomputing.  A failed stride leaves the hopper at its
        failure: ``failure`` is set and further steps raise until ``reset()`` (a push
        before the failure can still re-plan the stride: see ``push``).
        """
        if (
            timeline is None
            or timeline.angle != angle
            or timeline.thrust != thrust
            or timeline.index != self.index
            or timeline.t_start != self.time
        ):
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
            self.answer_time = a.time
            self.previous = timeline
            self.failure = None
            self.live_from = max([a.time, timeline.live_from, *(p.time for p in timeline.pushes)])
        else:
            self.failure = timeline.failure
            self.time = timeline.t_end

    # -- pushes ---------------------------------------------------------------------------
    def push(
        self, dvx: float, dvz: float, time: float | None = None, angle: float | None = None
    ) -> Push:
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
            raise RuntimeError(
                f"the hopper has failed ({self.failure.describe()}); reset() it first"
            )
        if t < self.live_from - 1e-12:
            raise ValueError(
                f"a push at t={t:.9g} s comes before the hopper's state (t={self.live_from:.9g} s)"
            )
        if angle is not None:
            d = self.descent(angle, actuated=True)
            limit = d.deadline if d.stumbles else d.touchdown_time
            if t >= limit:
                raise ValueError(
                    f"a push at t={t:.9g} s comes after the touchdown "
                    f"(t={limit:.9g} s) at the leg angle {angle:.6g} rad"
                )
        g, tau = self.robot.gravity, t - self.time
        x, z = self.x + self.speed * tau, self.height - 0.5 * g * tau * tau
        vx, vz = self.speed, -g * tau
        vx2, vz2 = vx + dvx, vz + dvz
        xa, za, ta = arc_apex(self.robot, x, z, vx2, vz2, t)
        if za > 0:
            self.robot.check_apex(vx2, za)
        record = push_record(self.robot, t, t, "flight", dvx, dvz, self.index, x, z, vx, vz)
        self.time, self.x, self.speed, self.height = ta, xa, vx2, za
        self.live_from = t
        self._apex_pushes += (record,)
        return record

    def _push_stride(self, tl: StrideTimeline, t: float, dvx: float, dvz: float) -> Push:
        """Re-plan the stride stepped last with a push at t (within it)."""
        r = self.robot
        t_td = tl.touchdown.time if tl.touchdown is not None else math.inf
        if t < t_td:  # descending flight: a new arc, same angle
            smp = tl.sample([t])
            x, z, vx, vz = (float(a[0]) for a in (smp.x, smp.z, smp.vx, smp.vz))
            vx2, vz2 = vx + dvx, vz + dvz
            xa, za, ta = arc_apex(self.robot, x, z, vx2, vz2, t)
            record = push_record(r, t, t, "flight", dvx, dvz, tl.index, x, z, vx, vz)
            if getattr(tl, "schedule", None) is not None:  # the leg keeps its schedule
                new = schedule_timeline(
                    self, tl.index, ta, xa, vx2, za, tl.schedule, tl.answered, t, tl.offset
                )
            else:
                new = self._timeline(tl.index, ta, xa, vx2, za, tl.angle, tl.thrust, live_from=t)
            new.pushes = tl.pushes + (record,)
        else:
            record, new = push_after_liftoff(r, tl, t, dvx, dvz)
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
                from scipy.optimize import brentq  # here: scipy.optimize takes 0.5 s to import

                try:
                    root = brentq(f, prev_a, a, xtol=1e-14, rtol=1e-14)
                except (RuntimeError, ValueError) as exc:
                    raise ValueError(
                        f"the 1st-order fixed point for apex speed {speed:g} m/s, "
                        f"height {height:g} m was not resolved between "
                        f"{math.degrees(prev_a):.6g} and {math.degrees(a):.6g} deg: "
                        f"{exc}"
                    ) from None
                return sign * float(root)
        prev_a, prev_f = a, fa
    raise ValueError(
        f"no 1st-order fixed point for apex speed {speed:g} m/s, height {height:g} m "
        f"({robot.describe()})"
    )
