"""The sim's real-time descent: from the apex to the touchdown, the leg shows the angle in
effect (the fallback until a valid command arrives) and a command applies if it arrives,
in sim time, before the touchdown it would give (nodes.sim.commands).  A push due in the
descent moves the apex and the descent with it before the stride is decided."""

from __future__ import annotations

from typing import Callable

from ...model.hopper import Descent, Hopper, StrideTimeline
from .commands import CommandArbiter, applied_source, fallback_source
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
        angle, thrust, commanded, refused = arbiter.fallback_angle(rule, hop), 0.0, None, None
        margin = None  # s of sim time, arrival -> its touchdown
        previews: dict = {}  # (angle, thrust) -> the stride, once integrated

        def ahead(a: float, u: float) -> None:  # integrate it in a gap of the stream
            def job():
                try:
                    previews[a, u] = world.preview(hop, a, u)
                except Exception:  # noqa: BLE001 - integrated again at touchdown, raising there
                    pass

            if (a, u) not in previews:
                previews[a, u] = None
                self.pacer.idle_jobs.append(job)

        def stride(a: float, u: float) -> StrideTimeline:
            return previews.get((a, u)) or world.preview(hop, a, u)

        descent = world.descent(hop, angle)
        while True:
            reached, push_at = play(descent)
            if reached:
                break  # reached touchdown
            if push_at is not None:  # a push moved the apex: a new descent
                self.pushes.apply(hop, push_at, now, angle=world.actuate(angle))
                previews.clear()
                self.pacer.idle_jobs.clear()
                if commanded is not None:
                    ahead(angle, thrust)
                descent = world.descent(hop, angle)
            for c in arbiter.take():
                t_arrival = max(self.pacer.sim_now(rtf, c.wall), hop.time)
                new_angle, new_thrust, reason = arbiter.check(c, hop.robot)
                if reason is None:
                    t_new = world.descent(hop, new_angle).deadline
                    if t_arrival >= t_new:
                        reason = (
                            f"late: arrived at t={t_arrival:.6f} s, after its touchdown "
                            f"time t={t_new:.6f} s"
                        )
                if reason:
                    refused = (reason, c.value)
                    arbiter.refuse(
                        c,
                        reason,
                        hop.index,
                        t_arrival,
                        angle_in_effect=angle,
                        thrust_in_effect=thrust,
                    )
                    continue
                angle, thrust, commanded = new_angle, new_thrust, c
                margin = t_new - t_arrival
                descent = world.descent(hop, angle)
                ahead(angle, thrust)
        arbiter.close_window()
        self.pacer.idle_jobs.clear()
        if commanded is not None:
            return stride(angle, thrust), applied_source(
                angle, thrust, commanded.topic, hop.index, hop.robot.leg_length, margin
            )
        reason, value = refused if refused else ("missing: no command before touchdown", None)
        angle = arbiter.fallback_angle(rule, hop)
        return stride(angle, 0.0), fallback_source(rule, reason, value, angle, hop.index)
