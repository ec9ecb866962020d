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

With the thrust (energy pumping and dumping, planning.energy) per stride a touchdown
angle and a thrust u, |u| <= u_max; these strides are the "energy" rule:

    speed           the fewest strides to (target_speed, the current height), then run
    height          the fewest strides to (the current speed, target_height), then run
    hold_energy     every stride: back to the energy the behaviour started with (apex
                    energy height z + v^2/2g, m), at the current speed
    jump            with jump_height > 0: the fewest strides to a 0 m/s top at jump_height
                    (pumping when the energy does not reach it), the fewest back to the
                    apex before the jump, then run
    reverse         with reverse_speed > 0: the fewest strides to -sign(v) reverse_speed at
                    the current height, then run
    shuttle         with shuttle_speed > 0: the fewest strides to sign(v) shuttle_speed at
                    the current height, then turns for ever: the fewest strides from the
                    apex at +-shuttle_speed to the one at -+shuttle_speed, each turn the
                    mirror image of the one before (zero mean speed; a one-stride turn is
                    the paper's reverse stride, with the thrust ~0).  The amplitude is
                    shuttle_speed, also where one reverse stride would break the friction
                    cone (the turn then takes more strides)

An energy form is planned whole when it is accepted (planning.energy.plan_transition,
at most max_strides strides a leg), so a request the actuator cannot serve is refused
then, with the reason, and changes nothing.  Each planned stride is commanded as it
was planned when the apex arrives where the plan says (to REPLAN_TOLERANCE); otherwise
the rest of that leg is planned again from the apex as it is.

The opening strides of jump, clear_obstacle, reverse, shuttle and target form a
*sequence*: it is under way from the moment the behaviour is accepted until its last
opening stride has been commanded (``SequencerState.in_sequence``).  A request for any
behaviour while a sequence is under way is refused, with the strides still to come
(``busy_reason``): each opening stride is planned for the apex the one before leads
to, and a new target from a sequence's intermediate apex (the 0 m/s top of a jump, the
high apex over an obstacle) is not what the user asked for -- a second jump from the top
of the first hops in place for ever.  Once the sequence has returned to its steady
behaviour (run, or the shuttle's mirror rule) the next request is planned as usual.

Blind deadbeat (``step(..., deadbeat=policy)``, a planning.policies.Deadbeat): the run
rule's stride is the policy's schedule for the apex speed (Command.schedule, SI: the leg
angle and rest length against the time since the apex), its prediction the stride that
schedule gives on flat ground at z = 0 (blind: the apex height taken above z = 0).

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
from .energy import EnergyPlan, plan_energy_stride, plan_transition
from .policies import Reference, reference_angle, scalar_policy, touchdown_si
from .sequences import (
    ENERGY_BEHAVIORS,
    SEQUENCES,
    SequencerState,
    busy_reason,
    describe_behavior,
)
from .table import LookupTable, Plan, PlanError

__all__ = [
    "SEQUENCES",
    "ENERGY_BEHAVIORS",
    "SequencerState",
    "Command",
    "step",
    "stride_plan",
    "describe_behavior",
    "busy_reason",
    "REPLAN_TOLERANCE",
    "THRUST_EPSILON",
]

#: an apex this far (m/s and m) from where a planned energy stride starts re-plans its leg
REPLAN_TOLERANCE = 1e-4
#: a planned thrust this small is no thrust (the stride is commanded as a touchdown angle)
THRUST_EPSILON = 1e-9


@dataclass(frozen=True)
class Command:
    """One stride's command and its prediction (SI; thrust a fraction of l0)."""

    angle: float
    rule: str
    behavior: str
    plan: Plan | EnergyPlan
    thrust: float = 0.0
    #: blind deadbeat: the leg schedule (model.flight.ScheduleSI) the stride follows
    schedule: object = None


def stride_plan(
    table: LookupTable,
    speed: float,
    height: float,
    angle: float,
    behavior: str,
    what: str,
    thrust: float = 0.0,
) -> Plan:
    """The Plan of the stride at ``angle`` with ``thrust`` (fraction of l0) from the apex
    (speed m/s, height m) on the exact batch map; PlanError (no_angle) naming ``what`` when
    it fails."""
    robot = table.robot
    b = stride_batch(
        speed / robot.velocity_scale, height / robot.leg_length, angle, robot.R, thrust=thrust
    )
    if b.outcome != Outcome.OK:
        raise PlanError(
            "no_angle",
            f"{what} at {math.degrees(angle):+.3f} deg fails ({Outcome(int(b.outcome)).label})",
        )
    fr = float(b.friction_ratio)
    return Plan(
        behavior=behavior,
        angle=angle,
        next_speed=float(b.apex_speed) * robot.velocity_scale,
        next_height=float(b.apex_height) * robot.leg_length,
        next_x=float(b.apex_x) * robot.leg_length,
        liftoff_angle=float(b.liftoff_angle),
        friction_ratio=fr,
        friction_ok=fr <= robot.cof,
        ground_ok=float(b.apex_height - np.cos(b.liftoff_angle)) > 0,
        target_error=0.0,
        thrust=float(thrust),
    )


def _mirror(
    table: LookupTable, speed: float, height: float, previous_liftoff: float | None
) -> Plan:
    if previous_liftoff is None or not math.isfinite(previous_liftoff):
        raise PlanError(
            "invalid_request", "the mirror rule needs the liftoff angle of the stride before"
        )
    return stride_plan(table, speed, height, -previous_liftoff, "mirror", "the mirror stride")


def _transition(table, state, speed, height, target_speed, target_height, what):
    """plan_transition with the state's limits; the refusal says which leg."""
    try:
        return plan_transition(
            table,
            speed,
            height,
            target_speed,
            target_height,
            state.u_max,
            max_strides=state.max_strides,
        )
    except PlanError as exc:
        raise PlanError(exc.reason, f"{state.label}: {what}: {exc}") from None


def _expand(
    table: LookupTable, state: SequencerState, speed: float, height: float
) -> SequencerState:
    """Plan an energy form whole from the apex (speed m/s, height m)."""
    b = state.behavior
    if b in ("reverse", "shuttle") and abs(speed) < 1e-3:
        raise PlanError(
            "invalid_request", f"{b} needs a running hopper: the apex speed is {speed:+.4f} m/s"
        )
    direction = math.copysign(1.0, speed)
    if b == "speed":
        plans = _transition(
            table,
            state,
            speed,
            height,
            state.target_speed,
            height,
            f"to {state.target_speed:+.3f} m/s at {height:.3f} m",
        )
    elif b == "height":
        plans = _transition(
            table,
            state,
            speed,
            height,
            speed,
            state.target_height,
            f"to {state.target_height:.3f} m at {speed:+.3f} m/s",
        )
    elif b == "jump":
        up = _transition(
            table,
            state,
            speed,
            height,
            0.0,
            state.jump_height,
            f"up to a 0 m/s top at {state.jump_height:.3f} m",
        )
        top = up[-1]
        back = _transition(
            table,
            state,
            top.next_speed,
            top.next_height,
            speed,
            height,
            f"back from the top to ({speed:+.3f} m/s, {height:.3f} m)",
        )
        plans = [*up, *back]
    elif b == "reverse":
        plans = _transition(
            table,
            state,
            speed,
            height,
            -direction * state.reverse_speed,
            height,
            f"to {-direction * state.reverse_speed:+.3f} m/s at {height:.3f} m",
        )
    elif b == "shuttle":
        amplitude = direction * state.shuttle_speed
        plans = _transition(
            table,
            state,
            speed,
            height,
            amplitude,
            height,
            f"to the amplitude {amplitude:+.3f} m/s at {height:.3f} m",
        )
        _transition(
            table,
            state,
            amplitude,
            height,
            -amplitude,
            height,  # refused here if it cannot
            f"the turn from {amplitude:+.3f} to {-amplitude:+.3f} m/s at {height:.3f} m",
        )
        state = replace(state, shuttle_height=height)
    else:
        raise PlanError("invalid_request", f"{b} has no energy form")
    return replace(state, plan=tuple(plans), expanded=True)


def _off_plan(state: SequencerState, speed: float, height: float) -> bool:
    first = state.plan[0]
    return (
        abs(first.start_speed - speed) > REPLAN_TOLERANCE
        or abs(first.start_height - height) > REPLAN_TOLERANCE
    )


def _replanned(
    table: LookupTable, state: SequencerState, speed: float, height: float
) -> SequencerState:
    """The rest of the current leg planned again from the apex as it is (it is not where the
    leg's next stride starts)."""
    k = next(i for i, p in enumerate(state.plan) if p.final)  # the leg ends at its final stride
    goal = state.plan[k]
    leg = _transition(
        table,
        state,
        speed,
        height,
        goal.next_speed,
        goal.next_height,
        f"re-planned from ({speed:+.4f} m/s, {height:.4f} m) to "
        f"({goal.next_speed:+.3f} m/s, {goal.next_height:.3f} m)",
    )
    return replace(state, plan=(*leg, *state.plan[k + 1 :]))


def _hold_energy(
    table: LookupTable, state: SequencerState, speed: float, height: float
) -> EnergyPlan:
    """The stride back to the state's energy level at the current speed (or the first stride
    of the fewest that get there)."""
    g = table.robot.gravity
    target = state.energy_height - speed * speed / (2.0 * g)
    if not target > 0:
        raise PlanError(
            "ground_clearance",
            f"hold_energy: at {speed:+.3f} m/s the energy "
            f"{state.energy_height:.4f} m leaves no apex height",
        )
    try:
        return plan_energy_stride(table, speed, height, speed, target, state.u_max)
    except PlanError as exc:
        if exc.reason != "actuator_limit":
            raise PlanError(exc.reason, f"hold_energy: {exc}") from None
    return _transition(
        table,
        state,
        speed,
        height,
        speed,
        target,
        f"back to the energy {state.energy_height:.4f} m",
    )[0]


def _raibert(table: LookupTable, state: SequencerState, speed: float, height: float) -> Plan:
    """Raibert's foot placement, blind (no apex height used): gamma = gamma* + k (v - v_ref),
    gamma* the fixed-point angle of the apex the run started at, v_ref its speed
    (planning.policies' raibert)."""
    vs, l0 = table.robot.velocity_scale, table.robot.leg_length
    policy = scalar_policy(
        "raibert",
        Reference(
            angle=state.reference_angle,
            speed=state.reference_speed / vs,
            raibert_gain=state.raibert_gain,
        ),
    )
    angle = policy(state.index, speed / vs, height / l0, None)
    if not abs(angle) < 1.4:
        raise PlanError(
            "no_angle", f"run (raibert): the angle {math.degrees(angle):+.1f} deg is out of reach"
        )
    return stride_plan(table, speed, height, angle, "run", "run (raibert): the stride")


def _deadbeat(table: LookupTable, policy, speed: float, height: float, u_max: float):
    """(Plan, schedule) of the blind deadbeat run stride from the apex (speed m/s, height m
    above z = 0): the policy's schedule for the speed, predicted on flat ground at z = 0."""
    robot = table.robot
    if policy.design.max_thrust > u_max + 1e-12:
        raise PlanError(
            "actuator_limit",
            f"run (deadbeat): the design's thrust limit {policy.design.max_thrust:g} is beyond "
            f"the thrust limit {u_max:g} (the planner's max_thrust, the sim's if smaller)",
        )
    try:
        schedule = policy.schedule_si(robot, speed)
    except ValueError as exc:
        raise PlanError("no_angle", f"run (deadbeat): {exc}") from None
    _, angle, rest, ground = touchdown_si(robot, schedule, 0.0, height, speed)
    if not math.isfinite(ground):
        raise PlanError(
            "ground_clearance",
            f"run (deadbeat): the apex at {height:.4f} m is too low for the schedule's leg",
        )
    thrust = rest / robot.leg_length - 1.0
    what = "run (deadbeat): the stride on flat ground"
    return stride_plan(table, speed, height, angle, "run", what, thrust), schedule


def step(
    table: LookupTable,
    state: SequencerState,
    speed: float,
    height: float,
    previous_liftoff: float | None,
    deadbeat=None,
) -> tuple[Command, SequencerState]:
    """The command for the stride from apex (speed m/s, height m) and the state after it
    (``deadbeat``: a planning.policies.Deadbeat for the run rule, blind; module docstring).

    Raises PlanError (with its reason) when the stride's rule has no admissible angle:
    no angle, outside the table, friction cone or ground clearance violated, or (energy
    strides) beyond the actuator's thrust limit.
    """
    if state.behavior == "hold_energy" and not math.isfinite(state.energy_height):
        state = replace(state, energy_height=height + speed * speed / (2.0 * table.robot.gravity))
    rule = state.rule()
    thrust = 0.0
    after = None
    schedule = None
    if rule == "turn":  # the shuttle's turns: planned one turn at a time
        if not state.plan:
            goal = -math.copysign(state.shuttle_speed, speed)
            state = replace(
                state,
                plan=tuple(
                    _transition(
                        table,
                        state,
                        speed,
                        height,
                        goal,
                        state.shuttle_height,
                        f"the turn to {goal:+.3f} m/s at {state.shuttle_height:.3f} m",
                    )
                ),
            )
        elif _off_plan(state, speed, height):
            state = _replanned(table, state, speed, height)
        plan = state.plan[0]
        thrust = plan.thrust
        after = replace(state, plan=state.plan[1:])
    elif rule == "energy":
        if not state.expanded:
            state = _expand(table, state, speed, height)
        elif _off_plan(state, speed, height):
            state = _replanned(table, state, speed, height)
        plan = state.plan[0]
        thrust = plan.thrust
    elif rule == "hold_energy":
        plan = _hold_energy(table, state, speed, height)
        thrust = plan.thrust
    elif rule == "run" and deadbeat is not None:
        plan, schedule = _deadbeat(table, deadbeat, speed, height, state.u_max)
        thrust = plan.thrust
    elif rule == "run" and state.raibert_gain > 0:
        if not math.isfinite(state.reference_speed):
            robot = table.robot
            try:
                gamma = reference_angle(
                    speed / robot.velocity_scale, height / robot.leg_length, robot.R
                )
            except ValueError:
                what = f"run (raibert): the apex ({speed:+.4f} m/s, {height:.4f} m)"
                raise PlanError("no_angle", f"{what}: no fixed point as its reference") from None
            state = replace(state, reference_speed=speed, reference_angle=gamma)
        plan = _raibert(table, state, speed, height)
    elif rule == "mirror":
        plan = _mirror(table, speed, height, previous_liftoff)
    else:
        plan = table.plan(
            rule,
            speed,
            height,
            obstacle_height=state.obstacle_height,
            target_speed=state.target_speed,
        )
    if not plan.friction_ok:
        raise PlanError(
            "friction_cone",
            f"{rule}: the stride at {math.degrees(plan.angle):+.2f} deg needs "
            f"CoF {plan.friction_ratio:.3f} > {table.robot.cof:g}: the foot would slip",
        )
    if not plan.ground_ok:
        raise PlanError(
            "ground_clearance",
            f"{rule}: after the stride at {math.degrees(plan.angle):+.2f} deg "
            "the body lifts off downwards: no room for the next touchdown",
        )
    if abs(thrust) < THRUST_EPSILON:
        thrust = 0.0
    return (
        Command(
            angle=plan.angle,
            rule=rule,
            behavior=state.label,
            plan=plan,
            thrust=thrust,
            schedule=schedule,
        ),
        state.advanced() if after is None else after,
    )
