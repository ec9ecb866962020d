"""A plan's answer: the touchdown command and the next apex it predicts, or why there is none."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["PlanError", "Plan"]


class PlanError(ValueError):
    """No admissible angle: ``reason`` is one of outside_table, beyond_energy, no_angle,
    friction_cone, ground_clearance, invalid_request."""

    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason


@dataclass(frozen=True)
class Plan:
    """The chosen touchdown angle and the predicted next apex (SI: rad, m/s, m)."""

    behavior: str
    angle: float
    next_speed: float
    next_height: float
    next_x: float  # forward travel from this apex to the next, m
    liftoff_angle: float
    friction_ratio: float
    friction_ok: bool
    ground_ok: bool
    target_error: float  # error bound of the refinement: next speed (m/s) or toe clearance (m)
    thrust: float = 0.0  # the stride's rest-length change at maximum compression (l0)

    @property
    def feasible(self) -> bool:
        return self.friction_ok and self.ground_ok

    def describe(self, height_text=None) -> str:
        """One line; height_text(next_height) -> text names the height's datum (default
        "H m", the datum of the plan: above the ground of its stride)."""
        at = f"{self.next_height:.4f} m" if height_text is None else height_text(self.next_height)
        thrust = f", thrust {self.thrust:+.4f}" if self.thrust else ""
        return (
            f"{self.behavior}: touchdown {math.degrees(self.angle):+.3f} deg{thrust} -> next "
            f"apex {self.next_speed:+.4f} m/s at {at} (CoF needed {self.friction_ratio:.3f})"
        )
