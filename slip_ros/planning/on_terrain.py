"""A behaviour's stride over known terrain: what the planner node commands with
``use_terrain`` (the sim's /slip/terrain), decided as the robustness study decides it.

SI at the interface (m/s, m, rad; x on the terrain's axis, m); the ground is a
planning.foothold.TerrainGround in l0 (``TerrainGround(terrain.scaled(1 / l0))``).

* ``run`` and ``hold_energy`` are the robustness study's known-terrain policies, the
  same code (planning.policies, planning.foothold): run is ``table`` (the angle whose next
  apex speed is the reference speed, angle only: the apex height follows the ground),
  hold_energy is ``table_thrust`` (the target apex at the reference speed, its height the
  reference height above the highest ground within LOOKAHEAD ahead; the thrust restores
  that energy).  The reference apex is the behaviour's first: its speed, its height above
  the ground of the stance before it (the world datum z = 0 at the start; hold_energy: that
  energy, z + v^2/2g above that ground), and its fixed-point angle, the nominal landing's
  angle: at the start apex (the sim's x = 0 above z = 0) exactly the study's.  The
  study's numbers (docs/robustness.md: table and table_thrust with terrain known)
  are this planner's.
* every other behaviour plans its own rule (planning.behaviors.step) above each candidate
  piece of ground, placed by the same foothold decision; a thrust is recomputed at a
  moved angle for the energy the rule planned (closed form, saturated at u_max).

The command's plan predicts the stride from the apex over the ground the foot actually
lands on at the angle commanded (heights above that ground: add it for world z).
"""

from __future__ import annotations

import functools
import math
from dataclasses import replace

import numpy as np

from ..model.batch import stride_batch
from ..model.dynamics import thrust_for_energy
from .behaviors import THRUST_EPSILON, Command, SequencerState, step, stride_plan
from .foothold import ANGLE_OFFSETS, FOOTHOLD_SPAN, TerrainGround, choose_foothold
from .policies import FAULT_OUTSIDE_TABLE, TablePolicies, reference_angle, table_foothold
from .table import LookupTable, PlanError

__all__ = ["STUDY_POLICIES", "step_on_terrain", "table_policies"]

#: behaviour rule -> the robustness study's policy it is over known terrain
STUDY_POLICIES = {"run": "table", "hold_energy": "table_thrust"}
_LANE = np.zeros(1, dtype=np.int64)
_TRIED = (
    f"at every angle tried (planned {np.degrees(ANGLE_OFFSETS).min():+g} .. "
    f"{np.degrees(ANGLE_OFFSETS).max():+g} deg, on the {len(FOOTHOLD_SPAN)} pieces of "
    "ground near its landing)"
)


@functools.lru_cache(maxsize=16)
def table_policies(table: LookupTable, v_ref: float, u_max: float) -> TablePolicies:
    """The study's TablePolicies for the reference speed v_ref (non-dim) and |u| <= u_max."""
    return TablePolicies(table, v_ref, u_max)


def step_on_terrain(
    table: LookupTable,
    state: SequencerState,
    speed: float,
    height: float,
    x: float,
    previous_liftoff: float | None,
    ground: TerrainGround,
    stance_ground: float = 0.0,
) -> tuple[Command, SequencerState, float]:
    """The command for the stride from the apex (speed m/s, height m world z, x m) over the
    ground, the state after it, and the height (m) of the ground its foot lands on.
    ``stance_ground``: the ground of the stance before this apex (m; 0, the world datum, at
    the start), the datum of the reference apex.  PlanError (with its reason) when the rule
    has no stride; ``ground_clearance`` when the foot meets a step's face at every angle
    tried."""
    robot = table.robot
    vs, l0 = robot.velocity_scale, robot.leg_length
    v, Y, X = speed / vs, height / l0, x / l0
    under = float(ground.level(_LANE, ground.piece(_LANE, np.array([X])))[0])
    rule = state.rule()
    if rule in STUDY_POLICIES and state.raibert_gain == 0.0:
        state, angle, thrust, plans = _study_choice(
            table, state, v, Y, X, stance_ground / l0, ground
        )
    else:
        state, angle, thrust, plans = _rule_choice(
            table, state, speed, v, Y, X, under, previous_liftoff, ground
        )
    G = ground.touchdown(_LANE, np.array([X]), np.array([Y]), np.array([v]), np.array([angle]))[0]
    G = float(G[0])
    if math.isnan(G):
        raise PlanError(
            "ground_clearance",
            f"{rule}: the foot meets a step's face ahead of x = "
            f"{x:.3f} m {_TRIED}: the apex ({height:.4f} m world z, the ground under "
            f"it at {under * l0:+.4f} m) is too low for the ground ahead",
        )
    kept = plans.get(round(G, 9))
    if kept is not None and kept[0].angle == angle:  # the rule's own stride, unmoved
        return kept[0], kept[1], G * l0
    plan = stride_plan(
        table,
        speed,
        height - G * l0,
        angle,
        rule,
        f"{rule} over the terrain: the stride",
        thrust=thrust,
    )
    _check(robot, rule, plan, G * l0)
    after = kept[1] if kept is not None else state.advanced()
    if kept is not None and rule == "energy" and getattr(kept[0].plan, "final", False):
        # the foot was moved off the leg's final stride, which then misses the leg's target:
        # the leg stays on, re-planned from the apex this stride reaches
        rest = after.plan if after.behavior == state.behavior else ()
        after = replace(after, behavior=state.behavior, plan=(kept[0].plan, *rest), expanded=True)
    return (
        Command(
            angle=angle,
            rule=rule,
            behavior=state.label,
            plan=plan,
            thrust=0.0 if abs(thrust) < THRUST_EPSILON else thrust,
        ),
        after,
        G * l0,
    )


def _check(robot, rule, plan, ground_m):
    if not plan.friction_ok:
        raise PlanError(
            "friction_cone",
            f"{rule}: the stride at {math.degrees(plan.angle):+.2f} "
            f"deg needs CoF {plan.friction_ratio:.3f} > {robot.cof:g}: the foot would "
            "slip",
        )
    if not plan.ground_ok:
        raise PlanError(
            "ground_clearance",
            f"{rule}: after the stride at "
            f"{math.degrees(plan.angle):+.2f} deg (on the ground at {ground_m:+.4f} m) "
            "the body lifts off downwards",
        )


def _study_choice(table, state, v, Y, X, base, ground):
    """The study's table / table_thrust policy: (state, angle, thrust, {}); base: the
    ground (l0) the reference apex is above."""
    robot = table.robot
    vs, l0 = robot.velocity_scale, robot.leg_length
    rule = state.rule()
    name = STUDY_POLICIES[rule]
    if not math.isfinite(state.reference_speed):  # the first stride: the reference apex
        try:
            gamma = reference_angle(v, Y - base, robot.R)
        except ValueError:
            raise PlanError(
                "no_angle",
                f"{rule}: the apex ({v * vs:+.4f} m/s, "
                f"{(Y - base) * l0:.4f} m above the ground at {base * l0:+.4f} m) "
                "has no fixed point to run at",
            ) from None
        state = replace(state, reference_speed=v * vs, reference_angle=gamma)
        if rule == "hold_energy" and not math.isfinite(state.energy_height):
            state = replace(state, energy_height=(Y - base) * l0 + 0.5 * v * v * l0)
    v_ref = state.reference_speed / vs
    policies = table_policies(table, v_ref, state.u_max)
    y_ref = state.energy_height / l0 - 0.5 * v_ref * v_ref if name == "table_thrust" else Y
    hold = table_foothold(
        policies,
        name,
        ground,
        _LANE,
        np.array([X]),
        np.array([Y]),
        np.array([v]),
        y_ref,
        state.reference_angle,
    )
    if hold.fault[0] >= 0:
        h = (Y - float(hold.ground[0])) * l0
        where = (
            f"({v * vs:+.4f} m/s, {h:.4f} m above the ground at "
            f"{float(hold.ground[0]) * l0:+.4f} m)"
        )
        if hold.fault[0] == FAULT_OUTSIDE_TABLE:
            raise PlanError(
                "outside_table",
                f"{rule} ({name}): the apex {where} is outside the "
                f"table (height {table.heights[0] * l0:.3f}.."
                f"{table.heights[-1] * l0:.3f} m above the ground)",
            )
        raise PlanError(
            "no_angle",
            f"{rule} ({name}): no angle from the apex {where} gives the "
            f"next apex speed {state.reference_speed:+.4f} m/s",
        )
    return state, float(hold.angle[0]), float(hold.thrust[0]), {}


def _rule_choice(table, state, speed, v, Y, X, under, previous_liftoff, ground):
    """The behaviour's own rule above each candidate piece, placed by choose_foothold:
    (state, angle, thrust, {ground level (l0, rounded): (command, state after)})."""
    robot = table.robot
    l0 = robot.leg_length
    plans, errors = {}, {}

    def rule_at(h):  # the rule's stride from the apex h (l0) above a level
        key = round(Y - h, 9)
        if key not in plans and key not in errors:
            try:
                plans[key] = step(table, state, speed, h * l0, previous_liftoff)
            except PlanError as exc:
                errors[key] = PlanError(
                    exc.reason, f"{exc} (heights above the ground at {key * l0:+.4f} m)"
                )
        return key

    def plan(i, yb, ytb):
        out = np.full((3, yb.size), np.nan)
        out[2] = 0
        for j, h in enumerate(yb):
            if not np.isfinite(h):
                continue
            key = rule_at(float(h))
            if key in plans:
                command = plans[key][0]
                out[:, j] = command.angle, command.thrust, -1
        return out[0], out[1], out[2]

    def replan(i, yb, ytb, gam):  # the energy the rule planned, at the angle kept
        u = np.zeros(yb.size)
        for j, (h, a) in enumerate(zip(yb, gam, strict=True)):
            p = plans[round(Y - float(h), 9)][0].plan
            e_next = p.next_height / l0 + 0.5 * (p.next_speed / robot.velocity_scale) ** 2
            b = stride_batch(v, float(h), float(a), robot.R)
            need = thrust_for_energy(e_next - float(h) - 0.5 * v * v, float(b.min_length), robot.R)
            u[j] = np.clip(need if np.isfinite(need) else -state.u_max, -state.u_max, state.u_max)
        return u

    key = rule_at(Y - under)
    if key in plans:
        reference = plans[key][0].angle
    elif previous_liftoff is not None and math.isfinite(previous_liftoff):
        reference = -previous_liftoff
    else:
        reference = 0.0
    thrusting = any(c.thrust != 0.0 for c, _ in plans.values())
    apex = (np.array([X]), np.array([Y]), np.array([v]))
    hold = choose_foothold(
        ground,
        _LANE,
        *apex,
        np.array([Y]),
        reference,
        plan,
        replan if thrusting or state.energy_form else None,
    )
    level = round(float(hold.ground[0]), 9)
    if hold.fault[0] >= 0:
        raise errors.get(level) or PlanError(
            "no_angle", f"{state.rule()}: no stride over the terrain"
        )
    return state, float(hold.angle[0]), float(hold.thrust[0]), {lv: plans[lv] for lv in plans}
