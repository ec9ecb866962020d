"""Robot parameters in SI units and the non-dimensional scaling of the paper (eqs. 12-20).

Non-dimensional units: lengths in l0, time in s = sqrt(l0/g), velocities in
sqrt(g*l0), forces in m*g.  The stance dynamics then depend on the relative leg
stiffness R = k*l0/(m*g) alone (eq. 21).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

__all__ = ["Robot", "PAPER_ROBOT", "check_touchdown_angle", "check_apex"]


def _require_positive(name: str, value: float, unit: str) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive finite number of {unit}, got {value!r}")


@dataclass(frozen=True)
class Robot:
    """A SLIP robot.

    mass (kg), stiffness (N/m), leg_length l0 (m), gravity g (m/s^2),
    cof: Coulomb friction coefficient between toe and ground (dimensionless).
    """

    mass: float = 4.0
    stiffness: float = 12000.0
    leg_length: float = 0.275
    gravity: float = 9.81
    cof: float = 0.7

    def __post_init__(self) -> None:
        _require_positive("mass", self.mass, "kg")
        _require_positive("stiffness", self.stiffness, "N/m")
        _require_positive("leg_length", self.leg_length, "m")
        _require_positive("gravity", self.gravity, "m/s^2")
        if not (isinstance(self.cof, (int, float)) and not math.isnan(self.cof) and self.cof >= 0):
            raise ValueError(f"cof must be a non-negative number, got {self.cof!r}")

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
            math.isclose(a, b, rel_tol=rtol, abs_tol=0.0)
            or (math.isinf(a) and math.isinf(b))
            for a, b in zip(self.to_dict().values(), other.to_dict().values())
        )

    def describe(self) -> str:
        return (f"m={self.mass:g} kg, k={self.stiffness:g} N/m, l0={self.leg_length:g} m, "
                f"g={self.gravity:g} m/s^2, CoF={self.cof:g} (R={self.R:.4g})")


PAPER_ROBOT = Robot()


def check_touchdown_angle(angle: float, name: str = "touchdown angle") -> float:
    """Validate a leg angle from the vertical in rad; it must lie in (-pi/2, pi/2)."""
    if not (isinstance(angle, (int, float)) and math.isfinite(angle)
            and -math.pi / 2 < angle < math.pi / 2):
        deg = math.degrees(angle) if isinstance(angle, (int, float)) else angle
        raise ValueError(f"{name} must lie in (-90, 90) deg from the vertical, got {deg!r} deg")
    return float(angle)


def check_apex(speed: float, height: float) -> None:
    """Validate an apex state (any consistent units): finite speed, positive height."""
    if not (isinstance(speed, (int, float)) and math.isfinite(speed)):
        raise ValueError(f"apex speed must be finite, got {speed!r}")
    if not (isinstance(height, (int, float)) and math.isfinite(height) and height > 0):
        raise ValueError(f"apex height must be positive and finite, got {height!r}")
