"""The analytic stance approximation (paper Sect. IV, eqs. 26-29) as a second stride map.

Stance follows Geyer, Seyfarth & Blickhan, J. Theor. Biol. 232 (2005) 315-328: small
spring compression and angular sweep, angular momentum about the foot linearised in the
compression.  In their frame (foot at the origin, phi from the +x axis, angle of attack
alpha0 = pi/2 - gamma from the horizontal, phi0 = pi - alpha0 = pi/2 + gamma), with the
touchdown radial speed rdot0 (< 0) and angular speed omega0 (= dphi/dt, < 0 running in +x):

    w   = sqrt(k/m + 3*omega0^2)
    r   = l0 + (rdot0/w) sin(w t) + ((omega0^2 l0 - g)/w^2) (1 - cos(w t))
    a   = (g - omega0^2 l0) / (l0 w^2)
    phi = phi0 + omega0 (1 + 2a) t - (2 omega0 a / w) sin(w t)
               - (2 omega0 rdot0 / (l0 w^2)) (1 - cos(w t))
    t_s = [pi + 2 atan((g - l0 omega0^2) / (|rdot0| w))] / w           (eq. 29)

The liftoff state follows from r, phi and their analytic time derivatives.  Because
r(t_s) = l0, rdot(t_s) = -rdot0 and dphi/dt(t_s) = omega0, the approximation is exactly
time-reversible and keeps the speed |v| of touchdown, so it changes the energy by
cos(gamma_lo) - cos(gamma_td) (units m*g*l0).  With ``energy_consistent=True`` the
vertical liftoff velocity is kept and the horizontal one is set by energy conservation
instead; that variant reproduces the paper's Table II at the second apex to its printed
precision, so it is evidently what the paper computed.

Flight is ballistic in closed form.  Everything here is non-dimensional like
``stride.stride`` (lengths in l0, time in sqrt(l0/g), velocities in sqrt(g*l0), so g = l0 = 1
and k/m = R; angles in rad from the vertical, positive = foot ahead in +x; x from the
start apex); ``table_ii`` converts to SI.  Functions are vectorised over numpy arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from .outcome import Outcome
from .robot import PAPER_ROBOT, Robot
from .stride import stride as numeric_stride

__all__ = [
    "AnalyticStride",
    "analytic_stride",
    "stance_polar",
    "VALID_COMPRESSION",
    "VALID_SWEEP",
    "VALID_ATTACK",
    "TABLE_II_COLUMNS",
    "TABLE_II_ROWS",
    "TABLE_II_PAPER",
    "table_ii",
]

#: Validity range of the approximation quoted by the paper: compression up to 20 %,
#: angular sweep up to 60 deg, angle of attack (from the horizontal) at least 60 deg.
VALID_COMPRESSION = 0.20
VALID_SWEEP = math.radians(60.0)
VALID_ATTACK = math.radians(60.0)


@dataclass
class AnalyticStride:
    """One predicted stride per input element (arrays of the broadcast input shape).

    Non-dimensional; states (x, y, vx, vy) of the body with x from the start apex.
    phi_rate_td is d(phi)/dt at touchdown (phi from +x about the foot: negative running
    forwards); rdot_td the leg's radial speed there.  Past a failure the fields are NaN:
    STUMBLE (apex too low for the leg), UNLOADED_TOUCHDOWN (rdot_td >= 0) or NO_APEX
    (liftoff moving down or, energy-consistent, no energy left for a horizontal speed).
    in_range marks strides inside the approximation's validity range (compression, sweep
    and angle of attack, see VALID_*).
    """

    outcome: np.ndarray
    t_touchdown: np.ndarray
    touchdown_height: np.ndarray
    td_vx: np.ndarray
    td_vy: np.ndarray
    foot_x: np.ndarray
    rdot_td: np.ndarray
    phi_rate_td: np.ndarray
    omega_hat: np.ndarray
    stance_time: np.ndarray
    lo_x: np.ndarray
    lo_y: np.ndarray
    lo_vx: np.ndarray
    lo_vy: np.ndarray
    liftoff_angle: np.ndarray
    t_rise: np.ndarray
    apex_speed: np.ndarray
    apex_height: np.ndarray
    apex_x: np.ndarray
    max_compression: np.ndarray
    sweep: np.ndarray
    in_range: np.ndarray

    @property
    def ok(self) -> np.ndarray:
        return self.outcome == Outcome.OK

    def item(self, index=()) -> "AnalyticStride":
        """One element (default: the only one of a 0-d result) with Python scalars."""
        return AnalyticStride(**{f.name: getattr(self, f.name)[index].item() for f in fields(self)})


def stance_polar(t, rdot0, omega0, R):
    """The approximate stance in polar coordinates about the foot, t since touchdown.

    Returns (r - 1, phi - phi0, dr/dt, dphi/dt) (non-dimensional, l0 = g = 1, k/m = R),
    the time derivatives taken analytically from the formulas.  Broadcasts its inputs.
    """
    w = np.sqrt(R + 3.0 * omega0 * omega0)
    b = (omega0 * omega0 - 1.0) / (w * w)  # (omega0^2 l0 - g)/w^2 = -a
    a = -b
    s, c = np.sin(w * t), np.cos(w * t)
    dr = rdot0 / w * s + b * (1.0 - c)
    dphi = (
        omega0 * (1.0 + 2.0 * a) * t
        - 2.0 * omega0 * a / w * s
        - 2.0 * omega0 * rdot0 / (w * w) * (1.0 - c)
    )
    rdot = rdot0 * c + b * w * s
    phidot = omega0 * (1.0 + 2.0 * a) - 2.0 * omega0 * a * c - 2.0 * omega0 * rdot0 / w * s
    return dr, dphi, rdot, phidot


def analytic_stride(speed, height, angle, R, energy_consistent: bool = False) -> AnalyticStride:
    """Apex (speed, height) and touchdown angle -> next apex by the analytic approximation.

    speed (sqrt(g*l0), signed), height (l0), angle (rad from the vertical, in
    (-pi/2, pi/2)) and the relative stiffness R broadcast together.  energy_consistent:
    horizontal liftoff velocity from energy conservation (the paper's Table II), else
    from the differentiated formulas (see the module docstring).
    """
    v0, y0, g0, Rr = np.broadcast_arrays(
        *(np.asarray(x, dtype=float) for x in (speed, height, angle, R))
    )
    _validate(v0, y0, g0, Rr)
    nan = np.full(v0.shape, np.nan)
    outcome = np.full(v0.shape, Outcome.OK, dtype=np.int8)

    # Ballistic fall from the apex to touchdown (leg at rest length, foot on the ground).
    drop = y0 - np.cos(g0)
    stumble = ~(drop > 0)
    outcome[stumble] = Outcome.STUMBLE
    t_td = np.sqrt(np.where(stumble, np.nan, 2.0 * np.where(stumble, 0.0, drop)))
    vy_td = -t_td
    x_td = v0 * t_td
    px, py = -np.sin(g0), np.cos(g0)  # body relative to the foot, |p| = 1
    rdot0 = px * v0 + py * vy_td
    omega0 = px * vy_td - py * v0  # dphi/dt = p x v / |p|^2
    unloaded = ~stumble & (rdot0 >= 0)
    outcome[unloaded] = Outcome.UNLOADED_TOUCHDOWN
    live = ~stumble & ~unloaded
    rdot0 = np.where(live, rdot0, np.nan)
    omega0 = np.where(live, omega0, np.nan)

    w = np.sqrt(Rr + 3.0 * omega0 * omega0)
    t_s = (math.pi + 2.0 * np.arctan2(1.0 - omega0 * omega0, np.abs(rdot0) * w)) / w
    dr, dphi, rdot, phidot = stance_polar(t_s, rdot0, omega0, Rr)
    phi0 = 0.5 * math.pi + g0
    r, phi = 1.0 + dr, phi0 + dphi
    lo_px, lo_py = r * np.cos(phi), r * np.sin(phi)
    lo_vx = rdot * np.cos(phi) - r * phidot * np.sin(phi)
    lo_vy = rdot * np.sin(phi) + r * phidot * np.cos(phi)
    foot_x = x_td - px
    b = (omega0 * omega0 - 1.0) / (w * w)
    compression = np.hypot(rdot0 / w, b) - b  # l0 - min r, at t_s/2 by symmetry
    sweep = np.abs(dphi)

    if energy_consistent:
        with np.errstate(invalid="ignore"):
            spare = 2.0 * (y0 + 0.5 * v0 * v0 - lo_py) - lo_vy * lo_vy
            lo_vx = np.where(
                spare >= 0, np.sign(lo_vx) * np.sqrt(np.where(spare >= 0, spare, 0.0)), np.nan
            )
    no_apex = live & ~((lo_vy > 0) & np.isfinite(lo_vx))
    outcome[no_apex] = Outcome.NO_APEX
    good = outcome == Outcome.OK
    t_rise = np.where(good, lo_vy, np.nan)
    in_range = (
        good
        & (compression <= VALID_COMPRESSION)
        & (sweep <= VALID_SWEEP)
        & (0.5 * math.pi - np.abs(g0) >= VALID_ATTACK)
    )
    return AnalyticStride(
        outcome=outcome,
        t_touchdown=t_td,
        touchdown_height=np.where(stumble, np.nan, py),
        td_vx=np.where(stumble, np.nan, v0),
        td_vy=vy_td,
        foot_x=foot_x,
        rdot_td=rdot0,
        phi_rate_td=omega0,
        omega_hat=w,
        stance_time=t_s,
        lo_x=foot_x + lo_px,
        lo_y=lo_py,
        lo_vx=lo_vx,
        lo_vy=lo_vy,
        liftoff_angle=phi - 0.5 * math.pi,
        t_rise=t_rise,
        apex_speed=np.where(good, lo_vx, nan),
        apex_height=np.where(good, lo_py + 0.5 * lo_vy**2, nan),
        apex_x=np.where(good, foot_x + lo_px + lo_vx * lo_vy, nan),
        max_compression=compression,
        sweep=sweep,
        in_range=in_range,
    )


def _validate(speed, height, angle, R):
    checks = (
        (~np.isfinite(speed), "apex speed must be finite", speed, ""),
        (
            ~(np.isfinite(height) & (height > 0)),
            "apex height must be positive and finite",
            height,
            "",
        ),
        (
            ~(np.abs(angle) < 0.5 * math.pi),
            "touchdown angle must lie in (-90, 90) deg from the vertical",
            np.degrees(angle),
            " deg",
        ),
        (~(np.isfinite(R) & (R > 0)), "relative stiffness R must be positive and finite", R, ""),
    )
    for bad, message, values, unit in checks:
        if bad.any():
            raise ValueError(f"{message}, got {float(values[bad].flat[0])!r}{unit}")


# --- Table II ---------------------------------------------------------------------------

#: Column name -> (apex speed m/s, apex height m, first touchdown angle deg).
TABLE_II_COLUMNS = {
    "Fixed Point": (1.0, 0.35, 6.13),
    "Point 1": (1.5, 0.35, 6.13),
    "Point 2": (1.0, 0.35, 12.0),
}

_UNITS = {
    "xdot": "m/s",
    "y": "m",
    "gamma_td": "deg",
    "t_fl": "s",
    "y_td": "m",
    "phidot_td": "rad/s",
    "t_st": "s",
}
_APEX_ROWS = ("xdot", "y", "gamma_td", "t_fl", "y_td")
_TD_ROWS = ("phidot_td", "t_st")

#: (apex, variable, unit) in the paper's order: apex state, fall time to touchdown,
#: touchdown height, then (after apexes 1 and 2) phidot at touchdown and stance time.
TABLE_II_ROWS = [
    (apex, var, _UNITS[var])
    for apex, variables in (
        ("Apex1", _APEX_ROWS + _TD_ROWS),
        ("Apex2", _APEX_ROWS + _TD_ROWS),
        ("Apex3", _APEX_ROWS),
    )
    for var in variables
]

#: The values printed in the paper's Table II (its analytic calculation), same row order.
TABLE_II_PAPER = {
    "Fixed Point": [
        1.000,
        0.350,
        6.13,
        0.125,
        0.273,
        -3.140,
        0.060,
        0.999,
        0.350,
        6.11,
        0.125,
        0.273,
        -3.138,
        0.060,
        0.999,
        0.350,
        6.11,
        0.125,
        0.273,
    ],
    "Point 1": [
        1.500,
        0.350,
        6.13,
        0.125,
        0.273,
        -4.948,
        0.058,
        1.652,
        0.326,
        12.31,
        0.108,
        0.269,
        -5.049,
        0.058,
        1.505,
        0.349,
        6.41,
        0.124,
        0.273,
    ],
    "Point 2": [
        1.000,
        0.350,
        12.00,
        0.129,
        0.269,
        -2.604,
        0.061,
        0.580,
        0.384,
        -1.73,
        0.149,
        0.275,
        -2.269,
        0.061,
        0.993,
        0.357,
        11.95,
        0.130,
        0.270,
    ],
}


def _rows(step, speed: float, height: float, angle: float) -> list[float]:
    """Table II rows (non-dimensional, angles rad) over two strides of a stride predictor.

    step(speed, height, angle) -> (phidot_td, stance_time, next speed, next height,
    liftoff angle), NaN where the stride fails; the next touchdown is -liftoff angle.
    """
    rows: list[float] = []
    for n in range(3):
        # a predicted liftoff angle beyond +-90 deg (the approximation far outside its
        # range) gives no next touchdown: the rows past it are NaN like a failed stride's
        feasible = abs(angle) < 0.5 * math.pi and height > math.cos(angle)
        t_td = math.sqrt(2.0 * (height - math.cos(angle))) if feasible else math.nan
        rows += [speed, height, angle, t_td, math.cos(angle) if feasible else math.nan]
        if n == 2:
            break
        if feasible:
            phidot, t_st, speed, height, lo = step(speed, height, angle)
        else:
            phidot = t_st = speed = height = lo = math.nan
        rows += [phidot, t_st]
        angle = -lo
    return rows


def _numeric_step(R: float):
    def step(speed, height, angle):
        s = numeric_stride(speed, height, angle, R)
        px, py = -math.sin(angle), math.cos(angle)
        phidot = px * s.touchdown[3] - py * s.touchdown[2]
        if not s.ok:
            return phidot, s.stance_time, math.nan, math.nan, math.nan
        return phidot, s.stance_time, s.apex_speed, s.apex_height, s.liftoff_angle

    return step


def _analytic_step(R: float, energy_consistent: bool):
    def step(speed, height, angle):
        a = analytic_stride(speed, height, angle, R, energy_consistent).item()
        if a.outcome != Outcome.OK:
            return a.phi_rate_td, a.stance_time, math.nan, math.nan, math.nan
        return a.phi_rate_td, a.stance_time, a.apex_speed, a.apex_height, a.liftoff_angle

    return step


def _to_si(robot: Robot, rows: list[float]) -> list[float]:
    l0, ts, vs = robot.leg_length, robot.time_scale, robot.velocity_scale
    scale = {"m/s": vs, "m": l0, "s": ts, "rad/s": 1.0 / ts}
    return [
        math.degrees(v) if unit == "deg" else v * scale[unit]
        for v, (_, _, unit) in zip(rows, TABLE_II_ROWS, strict=False)
    ]


def table_ii(robot: Robot, columns: dict | None = None) -> dict:
    """The paper's Table II over two strides, mirror rule at the 2nd and 3rd touchdown.

    Returns {column: {"start": (speed m/s, height m, angle deg), "paper": [...] or None,
    "analytic": [...], "analytic_energy": [...], "numeric": [...]}} with values in
    TABLE_II_ROWS order, SI units (m/s, m, deg, s, rad/s): "analytic" is analytic_stride,
    "analytic_energy" the same with energy_consistent=True, "numeric" stride.stride;
    "paper" holds the printed values for the paper's robot and columns, else None.  The
    touchdown angle at apex n+1 is -(liftoff angle of stride n) of the same predictor;
    phidot_td is d(phi)/dt at touchdown (phi from +x about the foot), t_fl the fall from
    apex to touchdown.  NaN past a failed stride.
    """
    columns = TABLE_II_COLUMNS if columns is None else columns
    l0, vs = robot.leg_length, robot.velocity_scale
    paper_robot = all(
        math.isclose(getattr(robot, k), getattr(PAPER_ROBOT, k), rel_tol=1e-9)
        for k in ("mass", "stiffness", "leg_length", "gravity")
    )
    out = {}
    for name, (speed, height, angle_deg) in columns.items():
        try:
            robot.check_apex(speed, height)
        except ValueError as exc:
            raise ValueError(f"Table II column {name!r}: {exc}") from None
        start = (speed / vs, height / l0, math.radians(angle_deg))
        printed = paper_robot and TABLE_II_COLUMNS.get(name) == (speed, height, angle_deg)
        out[name] = {
            "start": (speed, height, angle_deg),
            "paper": list(TABLE_II_PAPER[name]) if printed else None,
            "analytic": _to_si(robot, _rows(_analytic_step(robot.R, False), *start)),
            "analytic_energy": _to_si(robot, _rows(_analytic_step(robot.R, True), *start)),
            "numeric": _to_si(robot, _rows(_numeric_step(robot.R), *start)),
        }
    return out
