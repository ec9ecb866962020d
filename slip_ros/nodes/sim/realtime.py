"""The sim's real-time descent: from the apex to the touchdown, the leg shows the angle in
effect (the fallback until a valid command arrives; a trajectory's: its angle of the
time since the apex) and a command applies if it arrives,
in sim time, before the touchdown it would give (nodes.sim.commands).  A push due in the
descent moves the apex and the descent with it before the stride is decided."""

from __future__ import annotations

from typing import Callable

from ...model.hopper import Descent, Hopper, StrideTimeline
from .commands import CommandArbiter, applied_source, fallback_source, trajectory_source
from .pacing import RealTimePacer
from .pushes import Pushes
from .world import World

__all__ = ["RealTimeDescent"]

#: play(descent) -> (reached touchdown, the time s of a push due that stopped it, or None)
Play = Callable[[Descent], "tuple[bool, float | None]"]


class RealTimeDescent:
    """Decides a real-time stride: the ``arbiter``'s commands of the open window, the
    ``world``'s actuated angle, the ``pushes`` due, the ``pacer``'s sim time of a
    command's arrival; the stride a command asks for is integrated in the gaps of the
    stream (``pacer.idle_jobs``), so that deciding it at touchdown holds no message back."""

    def __init__(self, arbiter: CommandArbiter, world: World, pushes: Pushes, pacer: RealTimePacer):
        self.arbiter, self.world, self.pushes, self.pacer = arbiter, world, pushes, pacer

    def run(
        self,
        hopper: Hopper,
        rule: str,
        rtf: float,
        t_published: float,
        play: Play,
        now: Callable[[], float],
    ) -> tuple[StrideTimeline, dict]:
        """(the stride, its "sim: command" report) from the hopper's apex at real-time
        factor ``rtf``; ``rule``: the fallback; ``t_published``: the last sim time
        published (s); ``play(descent)`` publishes the descent paced, until touchdown, a
        push due or a command waiting; ``now()``: the sim time a push is taken at."""
        hop, world, arbiter = hopper, self.world, self.arbiter
        self.pacer.anchor_at_apex(arbiter.apex_wall, max(t_published, hop.time), rtf)
        # what the leg does: (angle rad, thrust) or a trajectory's schedule (ScheduleSI)
        spec, commanded, refused = (arbiter.fallback_angle(rule, hop), 0.0), None, None
        margin = None  # s of sim time, arrival -> its touchdown
        previews: dict = {}  # key of a spec -> the stride, once integrated

        def key(sp):
            return sp if isinstance(sp, tuple) else id(sp)

        def preview(sp) -> StrideTimeline:
            if isinstance(sp, tuple):
                return world.preview(hop, *sp)
            return world.preview_schedule(hop, sp)

        def descent_of(sp) -> Descent:
            if isinstance(sp, tuple):
                return world.descent(hop, sp[0])
            return world.schedule_descent(hop, sp)

        def ahead(sp) -> None:  # integrate it in a gap of the stream
            def job():
                try:
                    previews[key(sp)] = preview(sp)
                except Exception:  # noqa: BLE001 - integrated again at touchdown, raising there
                    pass

            if key(sp) not in previews:
                previews[key(sp)] = None
                self.pacer.idle_jobs.append(job)

        def stride(sp) -> StrideTimeline:
            return previews.get(key(sp)) or preview(sp)

        def in_effect() -> dict:
            if isinstance(spec, tuple):
                return {"angle_in_effect": spec[0], "thrust_in_effect": spec[1]}
            return {"angle_in_effect": "the trajectory of " + commanded.value[:200]}

        descent = descent_of(spec)
        while True:
            reached, push_at = play(descent)
            if reached:
                break  # reached touchdown
            if push_at is not None:  # a push moved the apex: a new descent
                angle = world.actuate(spec[0]) if isinstance(spec, tuple) else None
                self.pushes.apply(hop, push_at, now, angle=angle)
                previews.clear()
                self.pacer.idle_jobs.clear()
                if commanded is not None:
                    ahead(spec)
                descent = descent_of(spec)
            for c in arbiter.take():
                t_arrival = max(self.pacer.sim_now(rtf, c.wall), hop.time)
                new_angle, new_thrust, reason = arbiter.check(c, hop.robot)
                new = c.schedule if c.schedule is not None else (new_angle, new_thrust)
                if reason is None:
                    new_descent = descent_of(new)
                    t_new = new_descent.deadline
                    if t_arrival >= t_new:
                        reason = (
                            f"late: arrived at t={t_arrival:.6f} s, after its touchdown "
                            f"time t={t_new:.6f} s"
                        )
                if reason:
                    refused = (reason, c.value)
                    arbiter.refuse(c, reason, hop.index, t_arrival, **in_effect())
                    continue
                spec, commanded = new, c
                margin = t_new - t_arrival
                descent = new_descent
                ahead(spec)
        arbiter.close_window()
        self.pacer.idle_jobs.clear()
        if commanded is not None:
            tl = stride(spec)
            if commanded.schedule is not None:
                return tl, trajectory_source(tl, commanded, hop, world.schedule_offset, margin)
            angle, thrust = spec
            return tl, applied_source(
                angle, thrust, commanded.topic, hop.index, hop.robot.leg_length, margin
            )
        reason, value = refused if refused else ("missing: no command before touchdown", None)
        angle = arbiter.fallback_angle(rule, hop)
        return stride((angle, 0.0)), fallback_source(rule, reason, value, angle, hop.index)
