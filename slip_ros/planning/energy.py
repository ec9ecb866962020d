"""Energy pumping and dumping: per stride a touchdown angle and a thrust (gamma, u).

Physics.  A touchdown angle gamma only reallocates the apex energy E = y + v^2/2 (non-dim,
m*g*l0) between speed and height; the thrust u (the rest length becomes 1 + u at the
maximum leg compression, fraction of l0) changes the energy level.  The compression comes
before the switch, so the leg length there, l_min, depends on the apex (v, y) and gamma
only, not on u, and the energy after the stride is closed form:

    E' = E + R/2 [max(0, 1 + u - l_min)^2 - (1 - l_min)^2].

For a target apex (v*, y*), E* = y* + v*^2/2, and an angle gamma the thrust is therefore

    u(gamma) = l_min(gamma) - 1 + sqrt((1 - l_min)^2 + 2 (E* - E) / R),

defined where the radicand is >= 0 (below that not even "leave at once at maximum
compression", u = l_min - 1, dumps enough) and admissible where |u| <= u_max.  One stride
then needs a 1-D root in gamma of next_speed(gamma, u(gamma)) = v* on the exact stride
map; the next height is E* - v*^2/2 up to the integration error.

One stride: :mod:`.energy_stride` (:func:`plan_energy_stride`).

Several strides (:func:`plan_transition`).  While the one-stride query refuses, a stride
is taken at the grid angle and the thrust in {-u_max, 0, +u_max} whose (exact) next apex
scores best under the rule; every such apex is asked whether the final stride is possible
from there (one-stride lookahead), so a transition that one intermediate stride allows
is always found in two.  Rules (``rule=``):

    toward  the next apex nearest the target in (speed, height), with the
            energy moving toward E* at the full thrust
    hold    the next apex at the height (speed change) or speed (height change) of the
            start apex, i.e. the energy goes into the quantity that changes

    auto    (default) both, the plan with fewer strides (measured: toward needs 7 strides
            for 1 -> 4 m/s where hold needs 6; hold finds no way to -2.5 m/s, toward 2)

A transition that the limits cannot reach within max_strides, or whose strides would
break the friction cone or the ground clearance, is refused with the reason.  The number
of strides of a plan is len(plan): what a planner promises.

Behaviours this serves (each a target apex per stride; the planner node maps them):

    speed        target_speed at the current apex height, then hold (run at that apex)
    height       the current speed at target_height, then hold
    hold_energy  per stride: u restoring the energy the behaviour started with, gamma the
                 fixed point (target apex = (v, E0 - v^2/2) with v the current speed)
    jump         energy-aware: pump to a top (speed 0) higher than the current energy allows
    reverse      to a different speed: target (-|v_new|, height) with the energy change
    shuttle      at a chosen amplitude: the reverse targets +-v_amp at the current height

All quantities at the interface are SI (m/s, m, rad, J); the thrust is a fraction of l0.
Refusals are PlanError with ``reason`` one of REASONS.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..model.batch import stride_batch
from ..model.outcome import Outcome
from .energy_stride import (
    HEIGHT_TOL,
    REASONS,
    SPEED_TOL,
    EnergyPlan,
    PlanError,
    check_request,
    plan_energy_stride,
    plan_from,
)
from .table import LookupTable

__all__ = [
    "PlanError",
    "REASONS",
    "RULES",
    "EnergyPlan",
    "plan_energy_stride",
    "plan_transition",
    "SPEED_TOL",
    "HEIGHT_TOL",
]

RULES = ("auto", "toward", "hold")


# --- several strides ----------------------------------------------------------------------


def _intermediate(table, v, y, vt, yt, u_max, rule, v_start, y_start):
    """Candidate intermediate strides (exact batch map), best first under the rule."""
    robot = table.robot
    R = robot.R
    E, Et = y + 0.5 * v * v, yt + 0.5 * vt * vt
    angles = table.angles[np.abs(np.tan(table.angles)) <= robot.cof]
    direction = float(np.sign(Et - E))
    thrusts = np.array(sorted({direction * u_max, 0.0}, reverse=direction < 0))
    G, U = np.meshgrid(angles, thrusts, indexing="ij")
    b = stride_batch(v, y, G.ravel(), R, thrust=U.ravel())
    sp, hg = table.speeds, table.heights
    with np.errstate(invalid="ignore"):
        good = (
            (b.outcome == Outcome.OK)
            & (b.friction_ratio <= robot.cof)
            & (b.apex_height - np.cos(b.liftoff_angle) > 0)
            & (b.apex_speed >= sp[0])
            & (b.apex_speed <= sp[-1])
            & (b.apex_height >= hg[0])
            & (b.apex_height <= hg[-1])
        )
    nv, ny = b.apex_speed, b.apex_height
    En = ny + 0.5 * nv * nv
    gap = np.abs(Et - En)  # energy still to go
    if rule == "toward":
        alloc = np.hypot(nv - vt, ny - yt)
    else:  # hold: the start apex's height (speed change) or speed
        alloc = (
            np.abs(ny - y_start) if abs(vt - v_start) >= abs(yt - y_start) else np.abs(nv - v_start)
        )
    score = np.where(good, gap + alloc, np.inf)
    order = [int(k) for k in np.argsort(score) if np.isfinite(score[k])]
    return b, G.ravel(), order


def plan_transition(
    table: LookupTable,
    speed: float,
    height: float,
    target_speed: float,
    target_height: float,
    u_max: float,
    max_strides: int = 50,
    rule: str = "auto",
) -> list[EnergyPlan]:
    """Strides taking the apex (speed m/s, height m) to (target_speed, target_height), the last
    one exact; PlanError with the reason when the limits cannot within max_strides."""
    if rule not in RULES:
        raise PlanError("invalid_request", f"rule must be one of {', '.join(RULES)}, got {rule!r}")
    if rule == "auto":
        best, error = None, None
        for r in ("toward", "hold"):
            try:
                plans = plan_transition(
                    table,
                    speed,
                    height,
                    target_speed,
                    target_height,
                    u_max,
                    max_strides if best is None else len(best) - 1,
                    r,
                )
            except PlanError as exc:
                if exc.reason in ("outside_table", "invalid_request"):
                    raise
                error = error or exc
                continue
            if best is None or len(plans) < len(best):
                best = plans
            if len(best) == 1:
                break
        if best is None:
            raise error
        return best
    if not (isinstance(max_strides, int) and max_strides >= 1):
        raise PlanError(
            "invalid_request", f"max_strides must be a positive integer, got {max_strides!r}"
        )
    check_request(table, speed, height, target_speed, target_height, u_max)
    vs, l0 = table.robot.velocity_scale, table.robot.leg_length
    v0, y0 = speed / vs, height / l0
    vt, yt = target_speed / vs, target_height / l0
    plans: list[EnergyPlan] = []
    v, y = speed, height
    try:
        final = plan_energy_stride(table, v, y, target_speed, target_height, u_max)
    except PlanError as exc:
        if exc.reason in ("outside_table", "invalid_request"):
            raise
        last = exc
    else:
        return [final]
    if u_max == 0.0:  # no thrust: the energy cannot change at all
        raise PlanError(
            "actuator_limit",
            f"the apex ({target_speed:+.3f} m/s, {target_height:.3f} m) is not "
            f"reachable from ({speed:+.3f} m/s, {height:.3f} m) without thrust (u_max 0): {last}",
        )
    lookahead = 6  # intermediate candidates asked for the final stride per step
    while len(plans) + 1 < max_strides:
        b, gammas, order = _intermediate(table, v / vs, y / l0, vt, yt, u_max, rule, v0, y0)
        if not order:
            raise PlanError(
                last.reason,
                f"no admissible stride from ({v:+.3f} m/s, {y:.3f} m) moves toward "
                f"the target: {last}",
            )
        for k in order[:lookahead]:  # is the final stride possible after this one?
            cand = plan_from(table, v / vs, y / l0, b, k, gammas[k], False)
            try:
                final = plan_energy_stride(
                    table, cand.next_speed, cand.next_height, target_speed, target_height, u_max
                )
            except PlanError as exc:
                last = exc
                continue
            out = [*plans, cand, final]
            return [replace(p, strides=len(out)) for p in out]
        step = plan_from(table, v / vs, y / l0, b, order[0], gammas[order[0]], False)
        plans.append(step)
        v, y = step.next_speed, step.next_height
    raise PlanError(
        last.reason if last.reason != "no_angle" else "actuator_limit",
        f"the apex ({target_speed:+.3f} m/s, {target_height:.3f} m) is not reachable from "
        f"({speed:+.3f} m/s, {height:.3f} m) within {max_strides} stride"
        f"{'s' if max_strides > 1 else ''} with |thrust| <= {u_max:g}: {last}",
    )
