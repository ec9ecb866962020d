"""Energy pumping and dumping in one stride: the touchdown angle and thrust (gamma, u) that
take an apex to a target apex (planning.energy explains the physics and plans several).

One stride (:func:`plan_energy_stride`).  The lookup table (planning.table, version 2)
holds l_min of the conservative stride on its grid; along the angle axis, interpolated
bilinearly in (v, y) as the other queries do, it gives u(gamma) and a predicted next speed
(the conservative next speed scaled by the change of the kinetic energy at liftoff,
sqrt((E* - (1+u) cos g_lo) / (E - cos g_lo))).  Its sign changes bracket the angle; each
bracket, nearest the vertical first, is refined by Newton's method on the exact batch map
(one vectorised call per iteration: the stride and its two finite-difference neighbours
in gamma and u, the stride's own l_min fixing u) until the next apex is within 1e-7 of
the target (non-dim: ~2e-7 m/s, ~3e-8 m), then the stride is checked against the
friction cone and the ground clearance.  Where the prediction brackets nothing, the
exact map is evaluated along the grid angles once and bracketed again.

All quantities at the interface are SI (m/s, m, rad, J); the thrust is a fraction of l0.
Refusals are PlanError with ``reason`` one of REASONS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.batch import stride_batch
from ..model.dynamics import thrust_energy_change, thrust_for_energy
from ..model.outcome import Outcome
from ..model.robot import MAX_THRUST
from .table import LookupTable, PlanError

__all__ = [
    "PlanError",
    "REASONS",
    "EnergyPlan",
    "plan_energy_stride",
    "plan_from",
    "check_request",
    "SPEED_TOL",
    "HEIGHT_TOL",
]

REASONS = (
    "actuator_limit",
    "friction_cone",
    "ground_clearance",
    "outside_table",
    "no_angle",
    "invalid_request",
)
#: accuracy every planned final stride meets on the exact batch map (SI)
SPEED_TOL = 1e-3
HEIGHT_TOL = 1e-3
_TOL = 1e-5  # non-dim Newton tolerance on next speed and next height
_MAX_NEWTON = 8
_FD = 1e-6  # finite-difference steps in gamma (rad) and u
_CANDIDATES = 4  # brackets refined per query at most


@dataclass(frozen=True)
class EnergyPlan:
    """One stride's (gamma, u) and its predicted next apex on the exact batch map (SI)."""

    angle: float  # touchdown angle, rad from the vertical
    thrust: float  # rest-length change at maximum compression, fraction of l0
    start_speed: float
    start_height: float
    next_speed: float
    next_height: float
    next_x: float  # forward travel to the next apex, m
    liftoff_angle: float
    friction_ratio: float
    friction_ok: bool
    ground_ok: bool
    energy_change: float  # J
    min_length: float  # leg length at maximum compression, m
    final: bool  # True: the stride that lands on the target
    speed_error: float  # |next - target| (m/s); NaN for an intermediate stride
    height_error: float  # m; NaN for an intermediate stride
    strides: int = 1  # strides of the plan this stride belongs to

    @property
    def feasible(self) -> bool:
        return self.friction_ok and self.ground_ok

    def describe(self, height_text=None) -> str:
        """One line; height_text as Plan.describe's."""
        at = f"{self.next_height:.4f} m" if height_text is None else height_text(self.next_height)
        return (
            f"touchdown {math.degrees(self.angle):+.3f} deg, thrust {self.thrust:+.4f} -> next "
            f"apex {self.next_speed:+.4f} m/s at {at} (energy {self.energy_change:+.3f} J, "
            f"CoF needed {self.friction_ratio:.3f})"
        )


# --- helpers ------------------------------------------------------------------------------


def check_request(table, speed, height, target_speed, target_height, u_max):
    for name, value in (
        ("speed", speed),
        ("height", height),
        ("target_speed", target_speed),
        ("target_height", target_height),
        ("u_max", u_max),
    ):
        if not (isinstance(value, (int, float)) and math.isfinite(value)):
            raise PlanError("invalid_request", f"{name} must be a finite number, got {value!r}")
    if not 0.0 <= u_max <= MAX_THRUST:
        raise PlanError(
            "invalid_request",
            f"u_max {u_max!r} must lie in [0, {MAX_THRUST:g}] (fraction of the leg length)",
        )
    if not target_height > 0:
        raise PlanError(
            "invalid_request", f"target_height must be positive, got {target_height!r} m"
        )
    vs, l0 = table.robot.velocity_scale, table.robot.leg_length
    sp, hg = table.speeds, table.heights
    v, y = target_speed / vs, target_height / l0
    if not (sp[0] <= v <= sp[-1] and hg[0] <= y <= hg[-1]):
        raise PlanError(
            "outside_table",
            f"target apex ({target_speed:+.3f} m/s, {target_height:.3f} m) is outside the table "
            f"(speed {sp[0] * vs:+.2f}..{sp[-1] * vs:+.2f} m/s, height {hg[0] * l0:.3f}.."
            f"{hg[-1] * l0:.3f} m): the stride after it could not be planned",
        )


def plan_from(table, v, y, b, k, angle, final, vt=None, yt=None, strides=1):
    """EnergyPlan of stride k of batch b from the non-dim apex (v, y)."""
    robot = table.robot
    vs, l0, mgl = robot.velocity_scale, robot.leg_length, robot.force_scale * robot.leg_length
    nv, ny = float(b.apex_speed[k]), float(b.apex_height[k])
    fr = float(b.friction_ratio[k])
    return EnergyPlan(
        angle=float(angle),
        thrust=float(b.thrust[k]),
        start_speed=v * vs,
        start_height=y * l0,
        next_speed=nv * vs,
        next_height=ny * l0,
        next_x=float(b.apex_x[k]) * l0,
        liftoff_angle=float(b.liftoff_angle[k]),
        friction_ratio=fr,
        friction_ok=fr <= robot.cof,
        ground_ok=ny - math.cos(float(b.liftoff_angle[k])) > 0,
        energy_change=(ny + 0.5 * nv * nv - y - 0.5 * v * v) * mgl,
        min_length=float(b.min_length[k]) * l0,
        final=final,
        speed_error=abs(nv - vt) * vs if final else math.nan,
        height_error=abs(ny - yt) * l0 if final else math.nan,
        strides=strides,
    )


# --- one stride ---------------------------------------------------------------------------


def _newton(table, v, y, vt, yt, dE, gamma, l_est):
    """Refine gamma (and u(gamma)) on the exact batch map; (batch, index) or None."""
    R = table.robot.R
    for _ in range(_MAX_NEWTON):
        u = float(thrust_for_energy(dE, l_est, R))
        if not (math.isfinite(u) and abs(u) <= MAX_THRUST - 2 * _FD and abs(gamma) < 1.5):
            return None
        b = stride_batch(
            v, y, np.array([gamma, gamma + _FD, gamma]), R, thrust=np.array([u, u, u + _FD])
        )
        if not np.all(b.outcome == Outcome.OK):
            return None
        lmin = b.min_length
        if abs(b.apex_speed[0] - vt) <= _TOL and abs(b.apex_height[0] - yt) <= _TOL:
            return b, 0, gamma
        dv_dg = (b.apex_speed[1] - b.apex_speed[0]) / _FD
        dv_du = (b.apex_speed[2] - b.apex_speed[0]) / _FD
        dl_dg = (lmin[1] - lmin[0]) / _FD
        u_exact = float(thrust_for_energy(dE, lmin[0], R))
        if not math.isfinite(u_exact):
            return None
        room = u_exact + 1.0 - lmin[0]
        du_dl = 1.0 - (1.0 - lmin[0]) / room if room > 0 else 0.0
        slope = dv_dg + dv_du * du_dl * dl_dg
        if not (math.isfinite(slope) and slope != 0.0):
            return None
        step = (vt - b.apex_speed[0] - dv_du * (u_exact - u)) / slope
        step = float(np.clip(step, -0.05, 0.05))
        gamma += step
        l_est = lmin[0] + dl_dg * step
    return None


def _roots(values, angles):
    """Linearly interpolated roots of values along angles (NaN never brackets)."""
    a, b = values[:-1], values[1:]
    with np.errstate(invalid="ignore"):
        hit = np.flatnonzero(np.isfinite(a) & np.isfinite(b) & (np.sign(a) != np.sign(b)))
    t = -a[hit] / (b[hit] - a[hit])
    return hit, angles[hit] + t * (angles[hit + 1] - angles[hit]), t


def plan_energy_stride(
    table: LookupTable,
    speed: float,
    height: float,
    target_speed: float,
    target_height: float,
    u_max: float,
) -> EnergyPlan:
    """(gamma, u) taking the apex (speed m/s, height m) to (target_speed, target_height) in one
    stride, |u| <= u_max; PlanError with the reason when no admissible stride does."""
    check_request(table, speed, height, target_speed, target_height, u_max)
    robot = table.robot
    vs, l0, R = robot.velocity_scale, robot.leg_length, robot.R
    v, y, vt, yt = speed / vs, height / l0, target_speed / vs, target_height / l0
    curves = table.curves(v, y, speed, height)  # outside_table for an apex off the grid
    E, Et = y + 0.5 * v * v, yt + 0.5 * vt * vt
    dE = Et - E
    angles = table.angles
    lmin = curves["min_length"]
    u = thrust_for_energy(dE, lmin, R)
    cone = np.abs(np.tan(angles)) <= robot.cof  # the touchdown alone needs |tan gamma|
    with np.errstate(invalid="ignore"):
        usable = np.isfinite(lmin) & np.isfinite(u) & (np.abs(u) <= u_max)
    mgl = robot.force_scale * l0
    if not (usable & cone).any():
        ok = np.isfinite(lmin) & cone
        if not ok.any():
            raise PlanError(
                "no_angle",
                f"no stride from the apex ({speed:+.3f} m/s, {height:.3f} m) within "
                f"the friction cone succeeds",
            )
        hi = float(np.max(thrust_energy_change(u_max, lmin[ok], R))) * mgl
        lo = float(np.min(thrust_energy_change(-u_max, lmin[ok], R))) * mgl
        raise PlanError(
            "actuator_limit",
            f"the apex ({target_speed:+.3f} m/s, {target_height:.3f} m) needs an energy change of "
            f"{dE * mgl:+.3f} J; from ({speed:+.3f} m/s, {height:.3f} m) |thrust| <= {u_max:g} "
            f"gives {lo:+.3f}..{hi:+.3f} J in one stride",
        )
    glo = curves["liftoff_angle"]
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.sqrt((Et - (1.0 + u) * np.cos(glo)) / (E - np.cos(glo)))
        # next speed with thrust u: Lagrange through the table's thrust axis and u = 0 where all
        # those strides succeed, else the conservative next speed scaled by the liftoff energy
        nodes = np.concatenate((table.thrusts, [0.0]))
        values = np.concatenate(
            (curves["thrust_next_speed"], curves["next_speed"][:, None]), axis=1
        )
        lagrange = np.zeros(angles.shape)
        for a, ua in enumerate(nodes):
            w = np.ones(angles.shape)
            for c, uc in enumerate(nodes):
                if c != a:
                    w = w * (u - uc) / (ua - uc)
            lagrange = lagrange + w * values[:, a]
        speed_u = np.where(np.isfinite(lagrange), lagrange, curves["next_speed"] * scale)
    pred = np.where(usable, speed_u - vt, np.nan)
    tried = set()
    failure = None
    for attempt in range(2):
        if attempt == 1:  # the prediction bracketed nothing usable: the exact map along the grid
            idx = np.flatnonzero(usable)
            b = stride_batch(v, y, angles[idx], R, thrust=u[idx])
            pred = np.full(angles.shape, np.nan)
            pred[idx] = np.where(b.outcome == Outcome.OK, b.apex_speed - vt, np.nan)
        hit, roots, t = _roots(pred, angles)
        order = np.argsort(np.abs(roots))
        for k in order[:_CANDIDATES]:
            j = int(hit[k])
            key = (j, round(float(roots[k]), 3))
            if key in tried:
                continue
            tried.add(key)
            l_est = lmin[j] + t[k] * (lmin[j + 1] - lmin[j])
            found = _newton(table, v, y, vt, yt, dE, float(roots[k]), l_est)
            if found is None:
                continue
            b, i, gamma = found
            plan = plan_from(table, v, y, b, i, gamma, True, vt, yt)
            if abs(plan.thrust) > u_max:
                failure = failure or PlanError(
                    "actuator_limit",
                    f"the stride at {math.degrees(plan.angle):+.2f} deg needs thrust "
                    f"{plan.thrust:+.4f}, beyond u_max {u_max:g}",
                )
                continue
            if not plan.friction_ok:
                failure = failure or PlanError(
                    "friction_cone",
                    f"the stride at {math.degrees(plan.angle):+.2f} deg, thrust "
                    f"{plan.thrust:+.4f} needs CoF {plan.friction_ratio:.3f} > {robot.cof:g}: "
                    "the foot would slip",
                )
                continue
            if not plan.ground_ok:
                failure = failure or PlanError(
                    "ground_clearance",
                    f"after the stride at {math.degrees(plan.angle):+.2f} deg the body "
                    "lifts off downwards: no room for the next touchdown",
                )
                continue
            if (
                plan.speed_error > SPEED_TOL or plan.height_error > HEIGHT_TOL
            ):  # cannot happen past Newton
                continue
            return plan
        if failure is not None:
            raise failure
    # would a larger thrust do it?  (the prediction with the model's limit in place of u_max)
    with np.errstate(invalid="ignore"):
        wider = np.isfinite(lmin) & np.isfinite(u) & (np.abs(u) <= MAX_THRUST) & cone
    hit, roots, t = _roots(np.where(wider, speed_u - vt, np.nan), angles)
    if hit.size:
        k = int(np.argmin(np.abs(roots)))
        need = float(u[hit[k]] + t[k] * (u[hit[k] + 1] - u[hit[k]]))
        raise PlanError(
            "actuator_limit",
            f"taking the apex ({speed:+.3f} m/s, {height:.3f} m) to ({target_speed:+.3f} m/s, "
            f"{target_height:.3f} m) in one stride needs thrust about {need:+.3f} (touchdown "
            f"{math.degrees(float(roots[k])):+.1f} deg), beyond u_max {u_max:g}",
        )
    raise PlanError(
        "no_angle",
        f"no touchdown angle with |thrust| <= {u_max:g} takes the apex ({speed:+.3f} m/s, "
        f"{height:.3f} m) to ({target_speed:+.3f} m/s, {target_height:.3f} m): the energy change "
        f"{dE * mgl:+.3f} J is within reach but no angle allocates it so",
    )
