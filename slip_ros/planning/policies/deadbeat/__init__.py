"""The time-based deadbeat policy, blind: a leg-angle and thrust schedule of the time
since the apex, derived from the stride map so that every ground level change in the
design range returns the stride to the nominal apex above the new ground.

design: the deadbeat stride solve and the design range; schedule: the design of a
nominal apex (with the speed feedback rows) and the per-apex schedules; policy: the
batch, scalar and SI forms and the contact search.  Units: non-dimensional (lengths l0,
speeds sqrt(g l0), time sqrt(l0/g), angles rad); SI in ScheduleSI and touchdown_si.
"""

from .design import DESIGN_SPAN, END_REASONS, Solution, design_range, solve_levels, solve_strides
from .policy import (
    DEADBEAT_HEIGHT,
    DEADBEAT_SPEED,
    Deadbeat,
    DeadbeatScalar,
    Touchdown,
    schedule_touchdown,
    touchdown_si,
)
from .schedule import LEVELS, SPEED_OFFSETS, DeadbeatDesign, Schedule, ScheduleSI

__all__ = [
    "Deadbeat",
    "DeadbeatScalar",
    "DeadbeatDesign",
    "Schedule",
    "ScheduleSI",
    "Touchdown",
    "schedule_touchdown",
    "touchdown_si",
    "solve_levels",
    "solve_strides",
    "design_range",
    "Solution",
    "END_REASONS",
    "DESIGN_SPAN",
    "LEVELS",
    "SPEED_OFFSETS",
    "DEADBEAT_SPEED",
    "DEADBEAT_HEIGHT",
]
