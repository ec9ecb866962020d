"""Touchdown policies, one module for the simulator's callers, the planner and the
robustness study: fixed, mirror, raibert, table, table_thrust, retraction and deadbeat,
each a batch form over lanes and (but retraction) a scalar form, built by name from a
Reference.

protocol: what a policy is given and returns (Apexes -> Choice; the scalar form
model.simulate calls); rules: fixed, mirror, raibert; lookup: the table policies;
retraction: swing-leg retraction; deadbeat: the time-based deadbeat schedule; flight:
the contact search of a leg moving in flight; registry: name -> factory.  Units:
non-dimensional (the Raibert gain in rad per sqrt(g l0)).
"""

from .deadbeat import (
    DEADBEAT_HEIGHT,
    DEADBEAT_SPEED,
    Deadbeat,
    DeadbeatDesign,
    DeadbeatScalar,
    Schedule,
    ScheduleSI,
    schedule_touchdown,
    touchdown_si,
)
from .lookup import TABLE_POLICIES, Table, TablePolicies, table_foothold
from .protocol import (
    FAULT_LABELS,
    FAULT_NO_ANGLE,
    FAULT_OUTSIDE_DESIGN,
    FAULT_OUTSIDE_TABLE,
    Apexes,
    BatchPolicy,
    Choice,
    Reference,
    Scalar,
    ScalarPolicy,
)
from .registry import (
    HEIGHT_POLICIES,
    IN_FLIGHT,
    POLICIES,
    REGISTRY,
    batch_policy,
    fixed_policy,
    mirror_policy,
    scalar_policy,
)
from .retraction import (
    RETRACTION_APEX,
    RETRACTION_GAIN,
    RETRACTION_RATE,
    Retraction,
    retraction_angle,
    retraction_touchdown,
)
from .rules import (
    RAIBERT_GAIN,
    Fixed,
    Mirror,
    Raibert,
    gain_from_deg_per_mps,
    gain_to_deg_per_mps,
    raibert_angle,
    reference_angle,
)

__all__ = [
    "Apexes",
    "Choice",
    "Reference",
    "BatchPolicy",
    "ScalarPolicy",
    "Scalar",
    "REGISTRY",
    "POLICIES",
    "HEIGHT_POLICIES",
    "IN_FLIGHT",
    "batch_policy",
    "scalar_policy",
    "fixed_policy",
    "mirror_policy",
    "Fixed",
    "Mirror",
    "Raibert",
    "Table",
    "Retraction",
    "Deadbeat",
    "DeadbeatScalar",
    "DeadbeatDesign",
    "Schedule",
    "ScheduleSI",
    "schedule_touchdown",
    "touchdown_si",
    "DEADBEAT_SPEED",
    "DEADBEAT_HEIGHT",
    "TablePolicies",
    "TABLE_POLICIES",
    "table_foothold",
    "FAULT_OUTSIDE_TABLE",
    "FAULT_NO_ANGLE",
    "FAULT_OUTSIDE_DESIGN",
    "FAULT_LABELS",
    "RAIBERT_GAIN",
    "gain_from_deg_per_mps",
    "gain_to_deg_per_mps",
    "raibert_angle",
    "reference_angle",
    "RETRACTION_RATE",
    "RETRACTION_APEX",
    "RETRACTION_GAIN",
    "retraction_angle",
    "retraction_touchdown",
]
