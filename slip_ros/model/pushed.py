"""A push on a stride in SI: the new arc's apex, the push's record, and the stride a push
at or after its liftoff leaves (the hopper's pushes, model.hopper).

A push in the rising flight (or at the liftoff, for one that falls in the stance) moves
the stride's next apex to the apex of the ballistic arc through the pushed state
(model.push); a push up at a liftoff that had no apex (the body lifting off downwards)
gives the stride one.
"""

from __future__ import annotations

import math
from dataclasses import replace

from .outcome import Outcome
from .push import push_arc
from .robot import Robot
from .timeline import Push, StrideTimeline

__all__ = ["arc_apex", "push_record", "push_after_liftoff"]


def arc_apex(
    robot: Robot, x: float, z: float, vx: float, vz: float, t: float
) -> tuple[float, float, float]:
    """(x m, z m, time s) of the apex of the ballistic arc through (x, z) at time t with
    velocity (vx, vz) (model.push's arc, in SI)."""
    l0, vs = robot.leg_length, robot.velocity_scale
    xa, za, _, ta = push_arc(x / l0, z / l0, vx / vs, vz / vs)
    return xa * l0, za * l0, t + ta * robot.time_scale


def push_record(robot: Robot, requested, t, where, dvx, dvz, index, x, z, vx, vz) -> Push:
    """The Push record of (dvx, dvz) m/s asked for at ``requested`` s and acting at ``t`` s
    on the body at (x, z) m with velocity (vx, vz) m/s, in stride ``index``."""
    m = robot.mass
    de = 0.5 * m * ((vx + dvx) ** 2 + (vz + dvz) ** 2 - vx * vx - vz * vz)
    return Push(
        float(requested),
        float(t),
        where,
        float(dvx),
        float(dvz),
        int(index),
        float(x),
        float(z),
        float(vx),
        float(vz),
        float(de),
    )


def push_after_liftoff(
    robot: Robot, tl: StrideTimeline, t: float, dvx: float, dvz: float
) -> tuple[Push, StrideTimeline]:
    """A push (dvx, dvz m/s) at sim time t (s) at or after the touchdown of stride ``tl``:
    at its liftoff when t falls in the stance, else at t.  Returns (its record, the stride
    with the next apex moved).  ValueError for a stride that fails before its liftoff, or
    a new apex beyond the stride maps' range."""
    l0, vs, ts = robot.leg_length, robot.velocity_scale, robot.time_scale
    lo = tl.liftoff
    if lo is None:
        raise ValueError(
            f"the stride fails in stance ({tl.outcome.label} at "
            f"t={tl.t_end:.6g} s) before its liftoff: no flight phase "
            "follows for the push"
        )
    if t <= lo.time:
        where, t_act = ("at liftoff" if t < lo.time else "flight"), lo.time
        x, z, vx, vz = lo.x, lo.z, lo.vx, lo.vz
    else:
        where, t_act = "flight", t
        smp = tl.sample([t])
        x, z, vx, vz = (float(a[0]) for a in (smp.x, smp.z, smp.vx, smp.vz))
    vx2, vz2 = vx + dvx, vz + dvz
    xa, za, ta = arc_apex(robot, x, z, vx2, vz2, t_act)
    record = push_record(robot, t, t_act, where, dvx, dvz, tl.index, x, z, vx, vz)
    s = tl.stride
    tau = (t_act - tl.t_start) / ts
    fields = dict(
        apex_x=(xa - tl.x_start) / l0,
        apex_height=za / l0,
        apex_speed=vx2 / vs,
        t_rise=(ta - lo.time) / ts,
        push=(tau, dvx / vs, dvz / vs),
    )
    if s.outcome is Outcome.NO_APEX and vz2 > 0:  # pushed up at liftoff: an apex
        fields.update(
            outcome=Outcome.OK,
            fail_phase=None,
            fail_time=math.nan,
            fail_state=(math.nan,) * 4,
        )
    rises = tl.rises + ((tau, (x - tl.x_start) / l0, z / l0, vx2 / vs, vz2 / vs),)
    new = StrideTimeline(
        robot,
        tl.index,
        tl.t_start,
        tl.x_start,
        replace(s, **fields),
        tl.live_from,
        rises,
        tl.details,
        tl.pushes + (record,),
    )
    if new.ok and za > 0:
        robot.check_apex(vx2, za)
    return record, new
