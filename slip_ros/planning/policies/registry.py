"""The policies by name: name -> factory of the batch form, and the scalar form of each."""

from __future__ import annotations

from typing import Callable

from .deadbeat import Deadbeat, DeadbeatScalar
from .lookup import Table
from .protocol import BatchPolicy, Reference, Scalar
from .retraction import Retraction
from .rules import Fixed, Mirror, Raibert

__all__ = [
    "REGISTRY",
    "POLICIES",
    "HEIGHT_POLICIES",
    "IN_FLIGHT",
    "batch_policy",
    "scalar_policy",
    "fixed_policy",
    "mirror_policy",
]

#: name -> factory(Reference) -> BatchPolicy
REGISTRY: dict[str, Callable[[Reference], BatchPolicy]] = {
    "fixed": Fixed,
    "mirror": Mirror,
    "raibert": Raibert,
    "table": lambda reference: Table(reference, "table"),
    "table_thrust": lambda reference: Table(reference, "table_thrust"),
    "retraction": Retraction,
    "deadbeat": Deadbeat,
}
POLICIES = tuple(REGISTRY)
#: the policies that use the apex height, and so the terrain when it is known
HEIGHT_POLICIES = ("table", "table_thrust")
#: the policies with no scalar form (the touchdown angle is decided in flight)
_NO_SCALAR = ("retraction",)
#: the policies whose touchdown is found in flight (the study follows their leg)
IN_FLIGHT = ("retraction", "deadbeat")


def batch_policy(name: str, reference: Reference) -> BatchPolicy:
    """The batch form of the policy ``name``; ValueError for an unknown name or a reference
    without what the policy needs."""
    if name not in REGISTRY:
        raise ValueError(f"policy must be one of {', '.join(POLICIES)}, got {name!r}")
    return REGISTRY[name](reference)


def scalar_policy(name: str, reference: Reference) -> Scalar:
    """The scalar form (model.simulate's ``policy(index, speed, height, previous)``;
    deadbeat's with its in-flight ``touchdown``)."""
    if name == "deadbeat":
        return DeadbeatScalar(reference)
    if name in _NO_SCALAR:
        raise ValueError(
            f"policy {name} has no scalar form: its touchdown angle is decided in "
            "flight, on the ground it meets"
        )
    return Scalar(name, batch_policy(name, reference), reference)


def fixed_policy(angle: float) -> Scalar:
    """The scalar fixed policy: ``angle`` (rad) every stride."""
    return scalar_policy("fixed", Reference(angle=angle))


def mirror_policy(first_angle: float) -> Scalar:
    """The scalar mirror policy: gamma_td,n+1 = -gamma_lo,n, ``first_angle`` (rad) first."""
    return scalar_policy("mirror", Reference(angle=first_angle))
