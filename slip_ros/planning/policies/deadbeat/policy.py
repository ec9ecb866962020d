"""The time-based deadbeat policy (Wu & Geyer 2013; Ernst, Geyer & Blickhan: the flight
time tells the ground level), blind: the leg follows its apex's schedule (schedule.py),
so the touchdown angle is that of the time the foot meets the ground, and the thrust is
the schedule's at that time: u is fixed at the touchdown by the touchdown time.

* batch form :class:`Deadbeat` (protocol: ``policy(apexes) -> Choice``, the angle at the
  apex; the touchdown follows in flight): :meth:`Deadbeat.schedule` the schedules of the
  apexes (their measured speeds), :func:`schedule_touchdown` the first contact on any
  ground (the robustness study);
* scalar form :class:`DeadbeatScalar`: model.simulate's in-flight policy
  (``touchdown(index, speed, height, previous, terrain, x0, clock, start)``);
* SI: :meth:`Deadbeat.schedule_si` (one apex: times s, angles rad, rest lengths m) and
  :func:`touchdown_si` (where that schedule meets a terrain in SI).

Units: non-dimensional inside (lengths l0, speeds sqrt(g l0), time sqrt(l0/g), angles
rad); SI only in the *_si functions.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ....model.flight import CONTACT, first_contact
from ...foothold import ANGLE_LIMIT
from ..protocol import FAULT_OUTSIDE_DESIGN, Apexes, Choice, Reference
from .schedule import DeadbeatDesign, Schedule, ScheduleSI

__all__ = [
    "Deadbeat",
    "DeadbeatScalar",
    "Touchdown",
    "schedule_touchdown",
    "touchdown_si",
    "DEADBEAT_SPEED",
    "DEADBEAT_HEIGHT",
]

#: the nominal apex speed v*, sqrt(g l0) (1.97 m/s for the paper's robot)
DEADBEAT_SPEED = 1.2
#: the nominal apex height y* above the ground, l0 (0.6875 m for the paper's robot)
DEADBEAT_HEIGHT = 2.5


class Touchdown(NamedTuple):
    """Where each lane's scheduled leg meets the ground: angle (rad), thrust (l0) and time
    (since the arc's apex) of the contact, ground height, and first_contact's outcome
    (angle and thrust the schedule's at the last sample where there is no contact)."""

    angle: np.ndarray
    thrust: np.ndarray
    ground: np.ndarray
    outcome: np.ndarray
    time: np.ndarray


def schedule_touchdown(
    schedule: Schedule, ground, low, x, y, v, offset=0.0, clock=0.0, start=0.0
) -> Touchdown:
    """The first contact of each lane's scheduled foot (model.flight) from the
    apexes (x, y, v) of its arc; ``ground(i, fx)`` the ground under foot x fx of lanes i,
    ``low`` each lane's lowest ground (bounds the search); ``offset`` an error added to
    the leg angle all flight (rad); ``clock`` the schedule's time at this arc's apex (a
    push moved the apex: the leg keeps the time of the apex it answers); ``start`` the
    time since this apex from which the foot moves on this arc (the push)."""
    x, y, v, low, offset, clock, start = (
        np.asarray(a, dtype=float).ravel()
        for a in np.broadcast_arrays(x, y, v, low, offset, clock, start)
    )
    t_max = np.sqrt(2.0 * np.maximum(y - math.cos(ANGLE_LIMIT) - low, 0.0)) + 1e-3 + start
    Ts, As, Us = schedule.knots(t_max + clock)
    c, s0 = clock[:, None], start[:, None]
    T = np.maximum(Ts - c, s0)  # times since this arc's apex
    first_a, _ = schedule.at(start + clock)
    A = np.where(Ts - c < s0, first_a[:, None], As) + offset[:, None]

    def seg(V, i, t, j):
        ta, tb = Ts[i, j - 1], Ts[i, j]
        w = np.clip((t + clock[i] - ta) / np.where(tb > ta, tb - ta, 1.0), 0.0, 1.0)
        return V[i, j - 1] + w * (V[i, j] - V[i, j - 1])

    def angle(i, t, j):
        return seg(As, i, t, j) + offset[i]

    t, G, out, j = first_contact(ground, x, y, v, T, A, angle)
    lanes = np.arange(x.size)
    hit = out == CONTACT
    jj = np.where(hit, j, T.shape[1] - 1)
    tt = np.where(hit, t, T[lanes, -1])
    jj = np.maximum(jj, 1)
    return Touchdown(angle(lanes, tt, jj), seg(Us, lanes, tt, jj), G, out, t)


class Deadbeat:
    """The deadbeat policy of the Reference's nominal apex (deadbeat_speed,
    deadbeat_height) for its robot (R, cof, max_thrust)."""

    def __init__(self, reference: Reference):
        reference.need("deadbeat", "deadbeat_speed", "deadbeat_height", "R", "max_thrust")
        if not reference.cof >= 0:
            raise ValueError(f"policy deadbeat needs a cof >= 0 (inf: none), got {reference.cof!r}")
        self.design = DeadbeatDesign.build(
            reference.deadbeat_speed,
            reference.deadbeat_height,
            reference.R,
            reference.cof,
            reference.max_thrust,
        )
        self.speed, self.height = self.design.speed, self.design.height

    @classmethod
    def for_robot(cls, robot, speed: float = DEADBEAT_SPEED, height: float = DEADBEAT_HEIGHT):
        """The policy of the nominal apex (speed sqrt(g l0), height l0) for a model.robot
        Robot (its R, cof and max_thrust)."""
        return cls(
            Reference(
                angle=0.0,
                deadbeat_speed=speed,
                deadbeat_height=height,
                R=robot.R,
                cof=robot.cof,
                max_thrust=robot.max_thrust,
            )
        )

    def __call__(self, apexes: Apexes) -> Choice:
        """The leg angle at the apex (the touchdown's follows in flight); fault
        FAULT_OUTSIDE_DESIGN where the apex speed is off the design's speed rows."""
        v = np.asarray(apexes.speed, dtype=float)
        inside = self.design.inside(v)
        a = self.design.schedule(np.where(inside, v, self.speed)).angle[:, 0]
        n = apexes.size
        return Choice(a, np.zeros(n), np.where(inside, -1, FAULT_OUTSIDE_DESIGN))

    def schedule(self, speed) -> Schedule:
        """The schedules of apexes of speeds ``speed`` (sqrt(g l0), inside the design)."""
        return self.design.schedule(speed)

    def schedule_si(self, robot, speed: float) -> ScheduleSI:
        """The schedule (SI: s since the apex, rad, m) answering an apex of ``speed`` m/s of
        ``robot`` (the robot the design is for); ValueError off the design's speeds."""
        v = speed / robot.velocity_scale
        if not (math.isfinite(v) and bool(self.design.inside(v))):
            lo, hi = self.design.speeds[[0, -1]] * robot.velocity_scale
            raise ValueError(
                f"deadbeat: apex speed {speed!r} m/s is outside the design's speeds "
                f"{lo:.4g} .. {hi:.4g} m/s (either direction)"
            )
        return self.schedule([v]).si(robot)


def touchdown_si(
    robot, schedule: ScheduleSI, x: float, z: float, vx: float, terrain=None, clock=0.0, start=0.0
):
    """Where the SI schedule meets the ground from the arc's apex (x m, z m, vx m/s)
    (terrain: a model.terrain.Terrain in m, None: flat at 0; clock: the schedule's time at
    this apex, s since the apex it answers, start: s since this apex from which the foot
    moves on this arc; both 0 but after a push): (time s since this apex, leg angle rad,
    rest length m, ground height m), NaN ground where the foot meets a step's face or is
    at or below the ground at the apex (a stumble)."""
    l0, ts = robot.leg_length, robot.time_scale
    sched = Schedule(
        schedule.time[None, :] / ts, schedule.angle[None, :], schedule.rest_length[None, :] / l0 - 1
    )
    scaled = None if terrain is None else terrain.scaled(1.0 / l0)
    v = vx / robot.velocity_scale
    td = _on_terrain(sched, scaled, x / l0, z / l0, v, clock / ts, start / ts)
    g = float(td.ground[0]) * l0 if td.outcome[0] == CONTACT else math.nan
    return float(td.time[0]) * ts, float(td.angle[0]), l0 * (1.0 + float(td.thrust[0])), g


def _on_terrain(sched: Schedule, terrain, x, y, v, clock=0.0, start=0.0) -> Touchdown:
    """schedule_touchdown of one lane over a model.terrain.Terrain (l0; None: flat at 0)."""
    if terrain is None:

        def ground(i, fx):
            return np.zeros(np.shape(fx))

        low = 0.0
    else:

        def ground(i, fx):
            return np.asarray(terrain.height(fx), dtype=float)

        low = min(float(terrain.base), float(np.min(terrain.heights, initial=terrain.base)))
    return schedule_touchdown(sched, ground, low, x, y, v, 0.0, clock, start)


class DeadbeatScalar:
    """model.simulate's deadbeat policy: ``policy(index, speed, height, previous)`` the leg
    angle at the apex; ``policy.touchdown(...)`` the stride's touchdown in flight
    (model.simulate's in-flight hook)."""

    name = "deadbeat"

    def __init__(self, reference: Reference):
        self.batch = Deadbeat(reference)
        self.design = self.batch.design

    def _schedule(self, speed: float) -> Schedule:
        if not bool(self.design.inside(speed)):
            lo, hi = self.design.speeds[[0, -1]]
            raise ValueError(
                f"policy deadbeat: the apex speed {speed:.6g} is outside the design's speeds "
                f"{lo:.4g} .. {hi:.4g} (non-dimensional, either direction)"
            )
        return self.design.schedule([speed])

    def __call__(self, index: int, speed: float, height: float, previous) -> float:
        return float(self._schedule(speed).angle[0, 0])

    def touchdown(
        self,
        index,
        speed,
        height,
        previous,
        terrain=None,
        x0=0.0,
        clock=0.0,
        start=0.0,
        answered=None,
    ):
        """(angle, thrust, ground height: NaN a stumble) of the stride from the arc's apex
        (speed, height) at x0 on the terrain (l0; None: flat), the leg on the schedule of
        the apex of speed ``answered`` (None: this one), ``clock`` its time at this apex."""
        sched = self._schedule(speed if answered is None else answered)
        td = _on_terrain(sched, terrain, x0, height, speed, clock, start)
        g = float(td.ground[0]) if td.outcome[0] == CONTACT else math.nan
        return float(td.angle[0]), float(td.thrust[0]), g
