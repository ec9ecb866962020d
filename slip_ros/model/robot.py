"""Robot parameters in SI units and the non-dimensional scaling of the paper (eqs. 12-20).

Non-dimensional units: lengths in l0, time in s = sqrt(l0/g), velocities in
sqrt(g*l0), forces in m*g.  The stance dynamics then depend on the relative leg
stiffness R = k*l0/(m*g) alone (eq. 21).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

__all__ = [
    "Robot",
    "PAPER_ROBOT",
    "ROBOT_PARAMETERS",
    "ROBOT_UNITS",
    "check_touchdown_angle",
    "check_apex",
    "check_apex_bounds",
    "check_relative_stiffness",
    "check_thrust",
    "MAX_APEX_ENERGY",
    "MAX_SPEED",
    "MAX_HEIGHT",
    "MAX_RELATIVE_STIFFNESS",
    "MAX_THRUST",
    "DEFAULT_MAX_THRUST",
]

#: Largest apex energy y + v^2/2 (units of m*g*l0) the stride maps accept.  Energy is
#: conserved, so every apex a stride reaches stays below it too; it bounds the body's
#: speed anywhere in the stride to sqrt(2*5000) = 100 sqrt(g*l0).  Up to there the
#: 8th-order batch map and a tight solve_ivp agree to about 1e-11 of the energy (next
#: apex height 1e-10 l0 at 100 sqrt(g*l0), 2e-8 l0 from 5000 l0; errors grow with E);
#: beyond it lies nothing a legged robot does: a Froude number v^2/(g*l0) of 10^4, or a
#: drop of 5000 leg lengths.
MAX_APEX_ENERGY = 5000.0
#: the speed and height limits MAX_APEX_ENERGY implies: height -> 0, speed -> 0
MAX_SPEED = math.sqrt(2.0 * MAX_APEX_ENERGY)
MAX_HEIGHT = MAX_APEX_ENERGY
#: Largest relative stiffness R = k*l0/(m*g): the spring force R*(1/l - 1) is computed
#: with a rounding error of about 1e-16 R (units of m*g), 1e-10 of the weight here.
MAX_RELATIVE_STIFFNESS = 1e6
#: Largest rest-length thrust |u| (fraction of l0) the stride maps accept: the rest length
#: after maximum compression stays within l0*(1 +- 0.5).
MAX_THRUST = 0.5
#: The robots' default actuator limit |u| <= 0.05 (5 % of the leg length).
DEFAULT_MAX_THRUST = 0.05


#: the physical parameters of a Robot: its fields but the actuator limit max_thrust
ROBOT_PARAMETERS = ("mass", "stiffness", "leg_length", "gravity", "cof")
#: the unit of each field of a Robot ('' for a ratio)
ROBOT_UNITS = {
    "mass": "kg",
    "stiffness": "N/m",
    "leg_length": "m",
    "gravity": "m/s^2",
    "cof": "",
    "max_thrust": "",
}


def _require_positive(name: str, value: float, unit: str) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive finite number of {unit}, got {value!r}")


@dataclass(frozen=True)
class Robot:
    """A SLIP robot.

    mass (kg), stiffness (N/m), leg_length l0 (m), gravity g (m/s^2),
    cof: Coulomb friction coefficient between toe and ground (dimensionless),
    max_thrust: actuator limit |u| <= max_thrust of the per-stride rest-length change
    (fraction of l0) at maximum compression.
    """

    mass: float = 4.0
    stiffness: float = 12000.0
    leg_length: float = 0.275
    gravity: float = 9.81
    cof: float = 0.7
    max_thrust: float = DEFAULT_MAX_THRUST

    def __post_init__(self) -> None:
        for name in ("mass", "stiffness", "leg_length", "gravity"):
            _require_positive(name, getattr(self, name), ROBOT_UNITS[name])
        if not (isinstance(self.cof, (int, float)) and not math.isnan(self.cof) and self.cof >= 0):
            raise ValueError(f"cof must be a non-negative number, got {self.cof!r}")
        if not (isinstance(self.max_thrust, (int, float)) and 0 <= self.max_thrust <= MAX_THRUST):
            raise ValueError(
                f"max_thrust must lie in [0, {MAX_THRUST:g}] (a fraction of the leg "
                f"length), got {self.max_thrust!r}"
            )
        r = self.stiffness * self.leg_length / (self.mass * self.gravity)
        if not r <= MAX_RELATIVE_STIFFNESS:
            raise ValueError(
                f"relative stiffness R = k*l0/(m*g) = {r:.4g} exceeds "
                f"{MAX_RELATIVE_STIFFNESS:g} (m={self.mass!r} kg, "
                f"k={self.stiffness!r} N/m, l0={self.leg_length!r} m, "
                f"g={self.gravity!r} m/s^2): the spring force would be lost to "
                "rounding"
            )
        scales = (
            math.sqrt(self.leg_length / self.gravity),
            math.sqrt(self.gravity * self.leg_length),
            self.mass * self.gravity,
        )
        if not all(math.isfinite(x) and x > 0 for x in scales):
            raise ValueError(
                f"leg_length {self.leg_length!r} m, gravity {self.gravity!r} m/s^2 "
                f"and mass {self.mass!r} kg give a time, velocity or force scale "
                "that is 0 or infinite in floating point"
            )

    # --- non-dimensional form ---------------------------------------------------------
    @property
    def relative_stiffness(self) -> float:
        """R = k*l0/(m*g) (eq. 20)."""
        return self.stiffness * self.leg_length / (self.mass * self.gravity)

    R = relative_stiffness

    @property
    def time_scale(self) -> float:
        """s = sqrt(l0/g) in seconds (eq. 13)."""
        return math.sqrt(self.leg_length / self.gravity)

    @property
    def velocity_scale(self) -> float:
        """sqrt(g*l0) in m/s: the unit of non-dimensional velocity (eq. 14)."""
        return math.sqrt(self.gravity * self.leg_length)

    @property
    def force_scale(self) -> float:
        """m*g in N: the unit of non-dimensional force."""
        return self.mass * self.gravity

    def to_dict(self) -> dict:
        return asdict(self)

    def same_as(self, other: "Robot", rtol: float = 1e-9) -> bool:
        """True when both robots have the same parameters to relative tolerance rtol."""
        return all(
            math.isclose(a, b, rel_tol=rtol, abs_tol=0.0) or (math.isinf(a) and math.isinf(b))
            for a, b in zip(self.to_dict().values(), other.to_dict().values(), strict=False)
        )

    def apex_limits(self) -> str:
        """The accepted apex range in SI units, as a phrase for help texts and errors."""
        return (
            f"0 < height, g*height + speed^2/2 <= {MAX_APEX_ENERGY:g} g*l0 "
            f"(this robot: speed up to {MAX_SPEED * self.velocity_scale:.4g} m/s, "
            f"height up to {MAX_HEIGHT * self.leg_length:.4g} m)"
        )

    def check_apex(self, speed: float, height: float) -> None:
        """Validate an apex in SI units (m/s, m) against the limits of the stride maps."""
        check_apex(speed, height)
        v = speed / self.velocity_scale
        energy = height / self.leg_length + 0.5 * v * v
        if not energy <= MAX_APEX_ENERGY:
            raise ValueError(
                f"apex {speed!r} m/s, {height!r} m is beyond the range the stride map "
                f"resolves: {self.apex_limits()}"
            )

    def check_thrust(self, thrust, name: str = "thrust") -> None:
        """Validate thrusts (scalar or array, fraction of l0) against this robot's max_thrust."""
        check_thrust(thrust, self.max_thrust, name, "the actuator limit max_thrust =")

    def describe(self) -> str:
        return (
            f"m={self.mass:g} kg, k={self.stiffness:g} N/m, l0={self.leg_length:g} m, "
            f"g={self.gravity:g} m/s^2, CoF={self.cof:g} (R={self.R:.4g})"
        )


PAPER_ROBOT = Robot()


def check_touchdown_angle(angle: float, name: str = "touchdown angle") -> float:
    """Validate a leg angle from the vertical in rad; it must lie in (-pi/2, pi/2)."""
    if not (
        isinstance(angle, (int, float))
        and math.isfinite(angle)
        and -math.pi / 2 < angle < math.pi / 2
    ):
        deg = math.degrees(angle) if isinstance(angle, (int, float)) else angle
        raise ValueError(f"{name} must lie in (-90, 90) deg from the vertical, got {deg!r} deg")
    return float(angle)


def check_apex(speed: float, height: float) -> None:
    """Validate an apex state (any consistent units): finite speed, positive height."""
    if not (isinstance(speed, (int, float)) and math.isfinite(speed)):
        raise ValueError(f"apex speed must be finite, got {speed!r}")
    if not (isinstance(height, (int, float)) and math.isfinite(height) and height > 0):
        raise ValueError(f"apex height must be positive and finite, got {height!r}")


def check_apex_bounds(speed, height) -> None:
    """Validate non-dimensional apexes (scalars or arrays; speed in sqrt(g*l0), height in l0):
    finite speed, positive height, energy height + speed^2/2 at most MAX_APEX_ENERGY."""
    speed, height = np.broadcast_arrays(
        np.asarray(speed, dtype=float), np.asarray(height, dtype=float)
    )
    bad = ~np.isfinite(speed)
    if bad.any():
        raise ValueError(f"apex speed must be finite, got {float(speed[bad].flat[0])!r}")
    bad = ~(np.isfinite(height) & (height > 0))
    if bad.any():
        raise ValueError(
            f"apex height must be positive and finite, got {float(height[bad].flat[0])!r}"
        )
    with np.errstate(over="ignore"):
        bad = ~(height + 0.5 * speed * speed <= MAX_APEX_ENERGY)
    if bad.any():
        v, y = float(speed[bad].flat[0]), float(height[bad].flat[0])
        raise ValueError(
            f"apex speed {v!r} sqrt(g*l0), height {y!r} l0 is beyond the range the "
            "stride map resolves: height + speed^2/2 must be at most "
            f"{MAX_APEX_ENERGY:g} (speed up to {MAX_SPEED:g} sqrt(g*l0), height up "
            f"to {MAX_HEIGHT:g} l0)"
        )


def check_relative_stiffness(R) -> None:
    """Validate relative stiffnesses (scalar or array): positive, at most MAX_RELATIVE_STIFFNESS."""
    R = np.asarray(R, dtype=float)
    bad = ~((R > 0) & (R <= MAX_RELATIVE_STIFFNESS))
    if bad.any():
        raise ValueError(
            "relative stiffness R must be positive and at most "
            f"{MAX_RELATIVE_STIFFNESS:g}, got {float(R[bad].flat[0])!r}"
        )


def check_thrust(
    thrust,
    limit: float = MAX_THRUST,
    name: str = "thrust",
    limit_name: str = "the stride maps' limit",
) -> None:
    """Validate rest-length thrusts u (scalar or array; fraction of l0): finite, |u| <= limit.

    A thrust beyond the limit is refused with its value and the limit, never clipped.
    """
    try:
        u = np.asarray(thrust, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be a finite number (fraction of the leg length), got {thrust!r}"
        ) from None
    bad = ~np.isfinite(u)
    if bad.any():
        raise ValueError(
            f"{name} must be finite (fraction of the leg length), got {float(u[bad].flat[0])!r}"
        )
    bad = ~(np.abs(u) <= limit)
    if bad.any():
        raise ValueError(
            f"{name} {float(u[bad].flat[0])!r} is beyond {limit_name} {limit:g} "
            f"(|thrust| at most {limit:g} of the leg length)"
        )
