"""How the planner names heights in its answers, log lines and diagnostics (no ROS).

Every height the planner publishes or says is world z (m, the datum of the sim's frame
world: the flat ground's z = 0), and named so; over a known terrain the ground it is
measured from stands beside it ("0.3613 m world z (0.3413 m above the ground at +0.0200
m)"): a plan's heights are above the ground its stride lands on, an apex's above the ground
of the stance before it.
"""

from __future__ import annotations

__all__ = ["Heights"]


class Heights:
    """Height texts; ``terrain()`` says whether a terrain is known (else flat at z = 0)."""

    def __init__(self, terrain):
        self.terrain = terrain

    def text(self, z: float, ground: float | None) -> str:
        """World z (m) named, over a terrain with the ground (m) it is above beside it."""
        if not self.terrain():
            return f"{z:.4f} m world z"
        return f"{z:.4f} m world z ({z - ground:.4f} m above the ground at {ground:+.4f} m)"

    def describe(self, plan, ground: float) -> str:
        """A plan's one line with its next apex height as world z (its heights are above
        ``ground``, m)."""
        return plan.describe(lambda h: self.text(h + ground, ground))

    def datum(self, **grounds) -> dict:
        """The datum of a diagnostic's heights, and over a terrain the grounds (m) named."""
        if not self.terrain():
            return {"height_datum": "world z (flat ground at z = 0)"}
        named = {k: f"{v:.9g}" for k, v in grounds.items() if v is not None}
        return {"height_datum": "world z", **named}
