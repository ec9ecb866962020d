"""The hopper's strides whose leg follows a schedule (model.flight.ScheduleSI) in flight.

From the apex the window answers (``answered``, s of sim time) the leg takes the angle
angle(t) of the time t since it (linear between the points, held before the first and
after the last; plus ``offset`` rad, the angle noise) at its rest length l0; the foot
meets the ground where model.flight.schedule_contact finds it, and the rest length
sampled at that touchdown time is the one the spring takes at maximum compression:
thrust u = rest_length / l0 - 1 (|u| <= max_thrust).  Flight is ballistic and the leg
massless, so from the touchdown on the stride is model.stride's at the touchdown angle
and that thrust on the ground met (the same touchdown time and state); a foot that
meets a step's face, or is below the ground under it at the apex (or at the push it is
live from), is a stumble.  :class:`ScheduleTimeline` and :class:`ScheduleDescent` show
the scheduled angle in the descending flight.  Units SI outside, non-dimensional inside.
"""

from __future__ import annotations

import math

import numpy as np

from .flight import AT_APEX, CONTACT, FACE, ScheduleSI, schedule_contact
from .stride import stride, stumble_in_flight
from .timeline import FLIGHT, Descent, Samples, StrideTimeline

__all__ = ["ScheduleTimeline", "ScheduleDescent", "schedule_timeline", "schedule_descent"]


class _Scheduled:
    """The descending flight's leg angle of a scheduled stride (a mixin of sample())."""

    schedule: ScheduleSI
    answered: float
    offset: float

    def _on_schedule(self, smp: Samples, until: float) -> Samples:
        fall = (smp.phase == FLIGHT) & (smp.t < until)
        if fall.any():
            since = smp.t[fall] - self.answered
            smp.leg_angle[fall] = self.schedule.angle_at(since) + self.offset
            smp.leg_angle_rate[fall] = self.schedule.angle_rate_at(since)
        return smp


class ScheduleTimeline(_Scheduled, StrideTimeline):
    """A StrideTimeline whose leg follows ``schedule`` (s since sim time ``answered``, plus
    ``offset`` rad) until the touchdown; ``angle``/``thrust`` are those at the touchdown."""

    def __init__(self, *args, schedule: ScheduleSI, answered: float, offset: float, **kw):
        super().__init__(*args, **kw)
        self.schedule, self.answered, self.offset = schedule, float(answered), float(offset)

    def sample(self, times) -> Samples:
        td = self.touchdown.time if self.touchdown is not None else math.inf
        return self._on_schedule(super().sample(times), td)


class ScheduleDescent(_Scheduled, Descent):
    """A Descent whose leg follows ``schedule`` (its ``angle``: the one at the touchdown)."""

    def __init__(self, *args, schedule: ScheduleSI, answered: float, offset: float, **kw):
        super().__init__(*args, **kw)
        self.schedule, self.answered, self.offset = schedule, float(answered), float(offset)

    def sample(self, times) -> Samples:
        return self._on_schedule(super().sample(times), math.inf)


def _contact(hopper, t0, x0, speed, height, sched, answered, live_from, offset):
    """(model.flight.Contact, non-dim ground under x fx of the hopper's terrain)."""
    r = hopper.robot
    l0, ts, vs = r.leg_length, r.time_scale, r.velocity_scale
    nd = hopper._terrain_l0
    if nd is None:

        def ground(fx):
            return np.zeros(np.shape(fx))

        low = 0.0
    else:
        ground = nd.height
        low = min(float(nd.base), float(np.min(nd.heights, initial=nd.base)))
    c = schedule_contact(
        ground,
        low,
        x0 / l0,
        height / l0,
        speed / vs,
        np.asarray(sched.time) / ts,
        sched.angle,
        np.asarray(sched.rest_length) / l0,
        (t0 - answered) / ts,
        max(live_from - t0, 0.0) / ts,
        offset,
    )
    return c, ground


def schedule_timeline(
    hopper, index, t0, x0, speed, height, sched: ScheduleSI, answered, live_from, offset=0.0
) -> ScheduleTimeline:
    """The stride from the apex (t0 s, x0 m, speed m/s, height m) of ``hopper``'s arc, the
    leg on ``sched`` from sim time ``answered``, live from ``live_from`` s (module
    docstring)."""
    r = hopper.robot
    l0, ts = r.leg_length, r.time_scale
    v, h = speed / r.velocity_scale, height / l0
    c, ground = _contact(hopper, t0, x0, speed, height, sched, answered, live_from, offset)
    u = max(-r.max_thrust, min(r.max_thrust, c.rest_length - 1.0))
    terrain = hopper._terrain_l0 is not None
    details: dict = {}
    if c.outcome == CONTACT:
        s = stride(v, h, c.angle, r.R, r.cof, u, ground=c.ground if terrain else 0.0)
        if terrain:
            details["ground_height"] = c.ground * l0
    elif c.outcome in (AT_APEX, FACE):
        fx = x0 / l0 + v * c.time + math.sin(c.angle)
        if c.outcome == AT_APEX:
            g = float(ground(fx))
            details["reason"] = "on its schedule the foot is below the ground " + (
                "when the push leaves the body falling" if c.time > 0 else "at the apex"
            )
        else:  # the ground just before the face, and the step
            before = fx - v * 1e-9 - math.cos(c.angle) * 1e-9
            g = float(ground(before))
            edges = hopper.terrain.edges
            step_x = float(edges[np.argmin(np.abs(edges - fx * l0))])
            details.update(step_x=step_x, step_height=float(ground(fx)) * l0)
        s = stumble_in_flight(v, h, c.angle, r.R, r.cof, u, g, c.time)
        if terrain:
            details = {"ground_height": g * l0, **details}
    else:
        raise RuntimeError(f"schedule contact: no contact found (outcome {c.outcome})")
    tl = ScheduleTimeline(
        r,
        index,
        t0,
        x0,
        s,
        live_from,
        details=details,
        schedule=sched,
        answered=answered,
        offset=offset,
    )
    if c.outcome == CONTACT and abs(s.t_touchdown - c.time) * ts > 1e-6:
        raise RuntimeError(
            f"schedule contact: touchdown at {c.time * ts:.9g} s but the stride's at "
            f"{s.t_touchdown * ts:.9g} s after the apex"
        )
    return tl


def schedule_descent(hopper, sched: ScheduleSI, offset=0.0) -> ScheduleDescent:
    """The fall from ``hopper``'s apex with the leg on ``sched`` (from hopper.answer_time)
    until its touchdown (model.timeline.Descent: stumbles, face_time, floor)."""
    r = hopper.robot
    c, _ = _contact(
        hopper,
        hopper.time,
        hopper.x,
        hopper.speed,
        hopper.height,
        sched,
        hopper.answer_time,
        hopper.live_from,
        offset,
    )
    l0, ts = r.leg_length, r.time_scale
    ground = c.ground * l0 if c.outcome == CONTACT else math.nan
    face = c.time * ts if c.outcome == FACE else None
    floor = 0.0 if hopper.terrain is None else float(hopper.terrain.height(hopper.x))
    return ScheduleDescent(
        r,
        hopper.index,
        hopper.time,
        hopper.x,
        hopper.speed,
        hopper.height,
        c.angle,
        ground,
        face,
        floor,
        hopper.live_from,
        schedule=sched,
        answered=hopper.answer_time,
        offset=offset,
    )
