"""The planner node's parameters: descriptors with their defaults and validation beyond
the descriptors' ranges.

Every double parameter takes an integer literal too (``-p target_speed:=2``, ``ros2
param set /planner jump_height 1``): see ``common.accept_integer_literals``.
"""

from __future__ import annotations

import math

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType

from ...model.robot import DEFAULT_MAX_THRUST, MAX_THRUST
from ...planning.policies import DEADBEAT_HEIGHT, DEADBEAT_SPEED
from ...resources import DEFAULT_TABLE
from ...topics import BEHAVIORS
from ..common import (
    START_TIMEOUT,
    accept_integer_literals,
    declaration_errors,
    declare_robot_parameters,
)

__all__ = [
    "BEHAVIOR_PARAMS",
    "BLIND_POLICIES",
    "MAX_TRANSITION_STRIDES",
    "declare_planner_parameters",
    "parameter_error",
]

#: the run rule's policies without a known terrain (the parameter blind_policy)
BLIND_POLICIES = ("table", "raibert", "deadbeat")
#: the most strides one leg of an energy behaviour may take (the parameter's upper bound)
MAX_TRANSITION_STRIDES = 200

_DOUBLE = ParameterType.PARAMETER_DOUBLE


def _range(lo, hi):
    return [FloatingPointRange(from_value=lo, to_value=hi)]


#: the parameters a behaviour request reads (m, m/s, fraction of l0): name -> descriptor
BEHAVIOR_PARAMS = {
    "obstacle_height": (
        0.1,
        ParameterDescriptor(
            type=_DOUBLE,
            description="obstacle height for clear_obstacle, m",
            floating_point_range=_range(0.001, 10.0),
        ),
    ),
    "target_speed": (
        1.5,
        ParameterDescriptor(
            type=_DOUBLE,
            description="next apex speed for target, and the speed of speed, m/s (signed)",
            floating_point_range=_range(-100.0, 100.0),
        ),
    ),
    "target_height": (
        0.35,
        ParameterDescriptor(
            type=_DOUBLE,
            description="apex height for height, m",
            floating_point_range=_range(0.001, 100.0),
        ),
    ),
    "jump_height": (
        0.0,
        ParameterDescriptor(
            type=_DOUBLE,
            description="jump: the top's height, m, reached with the thrust in the "
            "fewest strides (0 = the paper's jump: all the energy in "
            "height)",
            floating_point_range=_range(0.0, 100.0),
        ),
    ),
    "reverse_speed": (
        0.0,
        ParameterDescriptor(
            type=_DOUBLE,
            description="reverse: the speed after the turn, m/s (magnitude), reached "
            "with the thrust (0 = the paper's reverse to -v)",
            floating_point_range=_range(0.0, 100.0),
        ),
    ),
    "shuttle_speed": (
        0.0,
        ParameterDescriptor(
            type=_DOUBLE,
            description="shuttle: its speed amplitude, m/s, reached with the thrust, "
            "then turns (0 = the paper's shuttle at the current speed)",
            floating_point_range=_range(0.0, 100.0),
        ),
    ),
    "max_thrust": (
        DEFAULT_MAX_THRUST,
        ParameterDescriptor(
            type=_DOUBLE,
            description="largest |thrust| the planner commands, fraction of l0 (also "
            "limited by the sim's max_thrust on /slip/robot)",
            floating_point_range=_range(0.0, MAX_THRUST),
        ),
    ),
}


def declare_planner_parameters(node) -> None:
    """Declare the robot, the table, the behaviour and its parameters, and the start gate;
    ValueError (one line: common.parameter_error_text) for a value or type refused."""
    with declaration_errors():
        _declare(node)


def _declare(node) -> None:
    declare_robot_parameters(node)
    accept_integer_literals(node, tuple(BEHAVIOR_PARAMS) + ("raibert_gain",))
    node.declare_parameter(
        "table",
        "",
        ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING,
            read_only=True,
            description=f"lookup table file ('' = the shipped {DEFAULT_TABLE})",
        ),
    )
    node.declare_parameter(
        "behavior",
        "run",
        ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING,
            additional_constraints=" | ".join(BEHAVIORS),
            description="behaviour of the coming stride; setting it requests the behaviour like "
            "its service; at start: planned from the first apex it can be planned from",
        ),
    )
    for name, (default, descriptor) in BEHAVIOR_PARAMS.items():
        node.declare_parameter(name, default, descriptor)
    node.declare_parameter(
        "max_transition_strides",
        30,
        ParameterDescriptor(
            type=ParameterType.PARAMETER_INTEGER,
            description="the most strides one leg of an energy behaviour may take; a target "
            "further away is refused (actuator_limit)",
            integer_range=[IntegerRange(from_value=1, to_value=MAX_TRANSITION_STRIDES)],
        ),
    )
    node.declare_parameter(
        "use_terrain",
        True,
        ParameterDescriptor(
            type=ParameterType.PARAMETER_BOOL,
            read_only=True,
            description="plan each stride above the ground its foot lands on, from the sim's "
            "/slip/terrain (false: blind, every apex height taken above z = 0)",
        ),
    )
    node.declare_parameter(
        "blind_policy",
        "table",
        ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING,
            read_only=True,
            additional_constraints=" | ".join(BLIND_POLICIES),
            description="run without a known terrain: table (the fixed point of each apex), "
            "raibert (gamma* + raibert_gain (v - v_ref), no apex height used) or deadbeat "
            "(the time-based deadbeat schedule of the apex speed on /slip/leg_trajectory: the "
            "leg angle and rest length against the time since the apex, so the touchdown "
            "angle and thrust follow from when the foot meets the ground; nominal apex "
            f"{DEADBEAT_SPEED:g} sqrt(g l0), {DEADBEAT_HEIGHT:g} l0; designed once at start "
            "for max_thrust; the robustness study's best blind policy on level changes); "
            "other behaviours use the table",
        ),
    )
    node.declare_parameter(
        "raibert_gain",
        10.4,
        ParameterDescriptor(
            type=ParameterType.PARAMETER_DOUBLE,
            read_only=True,
            description="blind_policy raibert: deg of touchdown angle per m/s of speed error",
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=90.0)],
        ),
    )
    node.declare_parameter(
        "wait_for_subscribers",
        0,
        ParameterDescriptor(
            type=ParameterType.PARAMETER_INTEGER,
            read_only=True,
            description="at start: subscribe to /slip/apex only once /slip/touchdown_angle has "
            "this many matched subscribers (with blind deadbeat /slip/leg_trajectory too) and "
            "/slip/prediction, /slip/behavior this many "
            f"minus one (at most {START_TIMEOUT:g} s of wall time, then a warning; "
            "0 = at once)",
            integer_range=[IntegerRange(from_value=0, to_value=1000)],
        ),
    )


def parameter_error(name: str, value) -> str | None:
    """Why a behaviour parameter cannot take ``value`` beyond its descriptor's range, or None."""
    if name in BEHAVIOR_PARAMS and not math.isfinite(value):
        return f"{name} must be finite, got {value}"
    return None
