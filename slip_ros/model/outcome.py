"""How a stride ends."""

from __future__ import annotations

from enum import IntEnum

__all__ = ["Outcome", "UnresolvedStride"]


class Outcome(IntEnum):
    """Outcome codes of one apex-to-apex stride.

    OK                  the stride reaches its next apex and respects the friction cone
    STUMBLE             apex too low for the leg to reach touchdown: y <= l0*cos(gamma_td)
    SLIP                the ground force leaves the friction cone |F_G| <= CoF*N_G in stance
    FALL                the body reaches the ground (y <= 0) during stance
    NO_LIFTOFF          the leg never regains its rest length within the stance time limit
    NO_APEX             the body lifts off moving downwards: no flight apex follows
    UNLOADED_TOUCHDOWN  at touchdown the leg would lengthen (dl/dt >= 0): it never compresses
    """

    OK = 0
    STUMBLE = 1
    SLIP = 2
    FALL = 3
    NO_LIFTOFF = 4
    NO_APEX = 5
    UNLOADED_TOUCHDOWN = 6

    @property
    def label(self) -> str:
        return self.name.lower()

    @property
    def ok(self) -> bool:
        return self is Outcome.OK


class UnresolvedStride(ValueError):
    """The integrator could not resolve a stride: a step or event search reached its
    iteration cap, or the step size underflowed.  Inside the apex and stiffness limits
    of ``robot`` this does not happen; it is raised rather than reported as an outcome
    because it says nothing about the hopper, only about the numerics."""
