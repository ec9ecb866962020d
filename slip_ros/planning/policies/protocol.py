"""The touchdown policies' protocol: what a policy is given, what it returns, what it is
built from, and its scalar form.

Units: non-dimensional (lengths l0, speeds sqrt(g l0), time sqrt(l0/g), angles rad from
the vertical, + = foot ahead); heights on the world datum z = 0 (the start's ground).

* batch form, :class:`BatchPolicy`: ``policy(apexes) -> Choice``, the touchdown angle,
  thrust and fault of every lane of :class:`Apexes` (the robustness study's runs);
* scalar form, :class:`ScalarPolicy`: ``policy(index, speed, height, previous) -> angle``
  (model.simulate's policy; ``previous`` the stride before, a model.stride.Stride, None for
  the first), with ``policy.thrust`` of the same arguments.  :class:`Scalar` is the
  scalar form of any batch policy: one lane, a fault raised as ValueError.

A policy is built from a :class:`Reference` (planning.policies.registry: name -> factory).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

import numpy as np

__all__ = [
    "Apexes",
    "Choice",
    "Reference",
    "BatchPolicy",
    "ScalarPolicy",
    "Scalar",
    "FAULT_OUTSIDE_TABLE",
    "FAULT_NO_ANGLE",
    "FAULT_OUTSIDE_DESIGN",
    "FAULT_LABELS",
]

#: fault codes of a Choice (beyond the stride outcomes; -1 none) and their names
FAULT_OUTSIDE_TABLE = 100
FAULT_NO_ANGLE = 101
FAULT_OUTSIDE_DESIGN = 103  # an apex speed off the deadbeat design's speed rows
FAULT_LABELS = {
    FAULT_OUTSIDE_TABLE: "outside_table",
    FAULT_NO_ANGLE: "no_angle",
    FAULT_OUTSIDE_DESIGN: "outside_design",
}


@dataclass(frozen=True)
class Apexes:
    """The apexes a policy decides from, one per lane (1-D arrays).

    speed, height: the apex as the policy is given it (a measurement: noise included);
    x: its x on the terrain's axis; liftoff: the liftoff angle of the stride before (the
    start: -angle of the Reference, so that mirror repeats it); stance_ground: the height
    of the ground of the stance before (0 at the start).  A policy that knows the terrain
    is given it as ``ground`` (model.terrain's ground protocol, lane i of these apexes) or,
    for ground that changes per stride, as ``level`` (the level this stride lands on) and
    ``level_ahead`` (the highest of the next levels); None: blind.
    """

    speed: np.ndarray
    height: np.ndarray
    x: np.ndarray
    liftoff: np.ndarray
    stance_ground: np.ndarray
    ground: Any = None
    level: np.ndarray | None = None
    level_ahead: np.ndarray | None = None

    @property
    def size(self) -> int:
        return int(np.size(self.speed))


class Choice(NamedTuple):
    """A policy's decision per lane: touchdown angle (rad), thrust (fraction of l0) and
    fault code (-1: none; FAULT_OUTSIDE_TABLE, FAULT_NO_ANGLE)."""

    angle: np.ndarray
    thrust: np.ndarray
    fault: np.ndarray


@dataclass(frozen=True)
class Reference:
    """What the policies are built from (non-dimensional).

    angle: the reference touchdown angle (rad): fixed holds it, mirror starts with it,
    raibert and the table policies fall back to it; speed, height: the reference apex
    (v_ref, y_ref: the speed the feedback policies return to, the height table_thrust aims
    at); raibert_gain: rad of touchdown angle per sqrt(g l0) of speed error; retraction_*:
    see planning.policies.retraction; tables: the lookup table's TablePolicies (table,
    table_thrust); deadbeat_speed, deadbeat_height: the deadbeat policy's nominal apex
    (planning.policies.deadbeat), designed for the robot's R, cof and max_thrust (l0).
    A field a policy needs and is not given is a ValueError when it is built.
    """

    angle: float
    speed: float = math.nan
    height: float = math.nan
    raibert_gain: float = math.nan
    retraction_rate: float = math.nan
    retraction_apex: float | None = None
    retraction_gain: float = 0.0
    tables: Any = None
    deadbeat_speed: float = math.nan
    deadbeat_height: float = math.nan
    R: float = math.nan
    cof: float = math.inf
    max_thrust: float = math.nan

    def need(self, policy: str, *names: str) -> None:
        """ValueError unless the fields ``names`` that ``policy`` is built from are finite."""
        for name in names:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ValueError(f"policy {policy} needs a finite {name}, got {value!r}")


class BatchPolicy(Protocol):
    """A policy over lanes: the choice at each apex."""

    def __call__(self, apexes: Apexes) -> Choice: ...


class ScalarPolicy(Protocol):
    """model.simulate's policy: the touchdown angle (rad) of stride ``index`` from the apex
    (speed, height), ``previous`` the stride before (None for the first)."""

    def __call__(self, index: int, speed: float, height: float, previous) -> float: ...


class Scalar:
    """The scalar form of a batch policy: ``policy(index, speed, height, previous)`` the
    angle, ``policy.thrust(...)`` the thrust; a fault raises ValueError."""

    def __init__(self, name: str, batch: BatchPolicy, reference: Reference):
        self.name, self.batch, self.reference = name, batch, reference

    def choice(self, speed: float, height: float, previous) -> Choice:
        def one(value):
            return np.array([float(value)])

        liftoff = -self.reference.angle if previous is None else previous.liftoff_angle
        ground = 0.0 if previous is None else previous.ground
        c = self.batch(Apexes(one(speed), one(height), one(0.0), one(liftoff), one(ground)))
        if c.fault[0] >= 0:
            label = FAULT_LABELS.get(int(c.fault[0]), str(int(c.fault[0])))
            raise ValueError(
                f"policy {self.name}: no touchdown from the apex ({speed:.6g}, "
                f"{height:.6g}) (non-dimensional): {label}"
            )
        return c

    def __call__(self, index: int, speed: float, height: float, previous) -> float:
        return float(self.choice(speed, height, previous).angle[0])

    def thrust(self, index: int, speed: float, height: float, previous) -> float:
        return float(self.choice(speed, height, previous).thrust[0])
