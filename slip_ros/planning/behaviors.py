"""What each behaviour does stride by stride: a small state machine over the lookup table.

A behaviour is a sequence of stride rules, then what follows (SI units; angles rad):

    run             fixed point of the current apex, every stride (holds speed and height;
                    backwards when the speed is negative)
    passive         mirror rule every stride (gamma_td = -gamma_lo of the stride before)
    jump            1 jump stride (next apex speed 0: all energy in height), 1 mirror stride
                    (back to the apex before the jump), then run
    clear_obstacle  1 obstacle stride (toe clears obstacle_height at the next apex, at the
                    highest forward speed), 1 mirror stride (back), then run
    reverse         1 stride to -v (orange line), then run backwards
    shuttle         1 stride to -v, then the mirror rule for ever: the hopper oscillates
                    between two places with zero mean speed
    target          1 stride to the next apex speed target_speed (signed), then run

The opening strides of jump, clear_obstacle, reverse, shuttle and target form a
*sequence*: it is under way from the moment the behaviour is accepted until its last
opening stride has been commanded (``SequencerState.in_sequence``).  A request for any
behaviour while a sequence is under way is refused, with the strides still to come
(``busy_reason``): each opening stride is planned for the apex the one before leads
to, and a new target from a sequence's intermediate apex (the 0 m/s top of a jump, the
high apex over an obstacle) is not what the user asked for -- a second jump from the top
of the first hops in place for ever.  Once the sequence has returned to its steady
behaviour (run, or the shuttle's mirror rule) the next request is planned as usual.

``step`` is a pure function of the sequencer state and the apex, so a planner can
compute the next command ahead of time from its own prediction and check it against the
apex that actually arrives.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..model.batch import stride_batch
from ..model.outcome import Outcome
from .table import LookupTable, Plan, PlanError

__all__ = ["SEQUENCES", "SequencerState", "Command", "step", "describe_behavior", "busy_reason"]

#: behaviour -> (rules of its first strides, behaviour that follows)
SEQUENCES = {
    "run": ((), "run"),
    "passive": ((), "passive"),
    "jump": (("jump", "mirror"), "run"),
    "clear_obstacle": (("clear_obstacle", "mirror"), "run"),
    "reverse": (("reverse",), "run"),
    "shuttle": (("reverse",), "shuttle_mirror"),
    "target": (("target",), "run"),
}
_STEADY = {"run": "run", "passive": "mirror", "shuttle_mirror": "mirror"}


def describe_behavior(name: str) -> str:
    rules, after = SEQUENCES[name]
    after = "shuttle (mirror rule)" if after == "shuttle_mirror" else after
    return (" -> ".join(rules) + f" -> {after}") if rules else f"{name} every stride"


@dataclass(frozen=True)
class SequencerState:
    """The behaviour in force (as requested or as reverted to) and how far it has got."""

    behavior: str = "run"
    index: int = 0                       # stride number within the behaviour
    obstacle_height: float = 0.1         # m
    target_speed: float = 0.0            # m/s

    @property
    def label(self) -> str:
        """The behaviour a stride of this state belongs to (published on /slip/behavior)."""
        return "shuttle" if self.behavior == "shuttle_mirror" else self.behavior

    @property
    def in_sequence(self) -> bool:
        """True while the coming stride is one of a behaviour's opening strides."""
        return self.behavior not in _STEADY

    @property
    def steady_label(self) -> str:
        """The behaviour this state settles into once its opening strides are done."""
        behavior = self.behavior
        while behavior not in _STEADY:
            behavior = SEQUENCES[behavior][1]
        return "shuttle" if behavior == "shuttle_mirror" else behavior

    def remaining(self) -> tuple[str, ...]:
        """The rules of the opening strides still to come (empty when steady)."""
        return SEQUENCES[self.behavior][0][self.index:] if self.in_sequence else ()

    def rule(self) -> str:
        """The stride rule of this state: a table behaviour or 'mirror'."""
        if self.behavior in _STEADY:
            return _STEADY[self.behavior]
        return SEQUENCES[self.behavior][0][self.index]

    def advanced(self) -> "SequencerState":
        """The state for the stride after this one."""
        if self.behavior in _STEADY:
            return self
        rules, after = SEQUENCES[self.behavior]
        if self.index + 1 < len(rules):
            return replace(self, index=self.index + 1)
        return replace(self, behavior=after, index=0)


def busy_reason(state: SequencerState) -> str | None:
    """Why no new behaviour can be requested in ``state`` (a sequence under way), or None."""
    rest = state.remaining()
    if not rest:
        return None
    n = len(rest)
    strides = f"{n} more stride{'s' if n > 1 else ''}"
    return (f"the {state.label} sequence is under way: {strides} ({', '.join(rest)}) before it "
            f"settles into {state.steady_label}; ask again after {'those' if n > 1 else 'that'} "
            f"stride{'s' if n > 1 else ''}")


@dataclass(frozen=True)
class Command:
    """One stride's command and its prediction (SI)."""

    angle: float
    rule: str
    behavior: str
    plan: Plan


def _mirror(table: LookupTable, speed: float, height: float, previous_liftoff: float | None) -> Plan:
    if previous_liftoff is None or not math.isfinite(previous_liftoff):
        raise PlanError("invalid_request", "the mirror rule needs the liftoff angle of the stride before")
    robot = table.robot
    angle = -previous_liftoff
    b = stride_batch(speed / robot.velocity_scale, height / robot.leg_length, angle, robot.R)
    if b.outcome != Outcome.OK:
        raise PlanError("no_angle", f"the mirror stride at {math.degrees(angle):+.3f} deg fails "
                        f"({Outcome(int(b.outcome)).label})")
    fr = float(b.friction_ratio)
    return Plan(behavior="mirror", angle=angle, next_speed=float(b.apex_speed) * robot.velocity_scale,
                next_height=float(b.apex_height) * robot.leg_length,
                next_x=float(b.apex_x) * robot.leg_length, liftoff_angle=float(b.liftoff_angle),
                friction_ratio=fr, friction_ok=fr <= robot.cof,
                ground_ok=float(b.apex_height - np.cos(b.liftoff_angle)) > 0, target_error=0.0)


def step(table: LookupTable, state: SequencerState, speed: float, height: float,
         previous_liftoff: float | None) -> tuple[Command, SequencerState]:
    """The command for the stride from apex (speed m/s, height m) and the state after it.

    Raises PlanError (with its reason) when the stride's rule has no admissible angle:
    no angle, outside the table, friction cone or ground clearance violated.
    """
    rule = state.rule()
    if rule == "mirror":
        plan = _mirror(table, speed, height, previous_liftoff)
    else:
        plan = table.plan(rule, speed, height, obstacle_height=state.obstacle_height,
                          target_speed=state.target_speed)
    if not plan.friction_ok:
        raise PlanError("friction_cone", f"{rule}: the stride at {math.degrees(plan.angle):+.2f} deg needs "
                        f"CoF {plan.friction_ratio:.3f} > {table.robot.cof:g}: the foot would slip")
    if not plan.ground_ok:
        raise PlanError("ground_clearance", f"{rule}: after the stride at {math.degrees(plan.angle):+.2f} deg "
                        "the body lifts off downwards: no room for the next touchdown")
    return Command(angle=plan.angle, rule=rule, behavior=state.label, plan=plan), state.advanced()
