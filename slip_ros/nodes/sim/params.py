"""The sim node's parameters: descriptors with their defaults, validation beyond the
descriptors' ranges, the command checks, the usage text, and :class:`Settings`, what the
stepping reads at every stride.  No node here: nodes.sim.node_params declares them on
the node.  The world's parameters (terrain, noise; off by default) are described in
nodes.sim.world.

Every double parameter takes an integer literal too (``-p speed:=2``, ``ros2 param set
/sim speed 2``): see ``common.accept_integer_literals``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Iterable, Mapping

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType

from ...model.hopper import FALLBACKS
from ...model.robot import DEFAULT_MAX_THRUST, MAX_THRUST, ROBOT_PARAMETERS, Robot
from ...model.terrain import BOUNDS
from ..common import START_TIMEOUT, robot_parameter_error
from .world import TERRAIN_SYNTAX, check_start_apex, parse_terrain

__all__ = [
    "DESCRIPTORS",
    "DOUBLE_PARAMS",
    "ON_FAULT",
    "ROBOT_NOTE",
    "HALF_PI",
    "LEG_JOINTS",
    "NOISE_PARAMS",
    "check_command",
    "check_leg_command",
    "validate_parameter",
    "world_error",
    "refusal",
    "WORLD_PARAMS",
    "usage",
    "Settings",
]

ON_FAULT = ("stop", "reset")
HALF_PI = 0.5 * math.pi
ROBOT_NOTE = " (takes effect at the next /sim/reset)"
#: the joints of /slip/leg and /slip/leg_command
LEG_JOINTS = ("leg_angle", "leg_length")
#: the world's noise parameters: name -> (upper bound, unit)
NOISE_PARAMS = {
    "apex_noise_speed": (10.0, "m/s"),
    "apex_noise_height": (1.0, "m"),
    "angle_noise": (0.5, "rad"),
}
#: a commanded rest length within this fraction of l0 beyond l0*(1 +- max_thrust) is taken
#: as the limit itself: the rounding of l0*(1 + u) by the sender, not a thrust beyond it
THRUST_ROUNDING = 1e-12


def check_command(value: float) -> str | None:
    """Why a commanded touchdown angle (rad) cannot be applied, or None if it can."""
    if math.isnan(value):
        return "NaN"
    if math.isinf(value):
        return f"infinite ({value})"
    if not -HALF_PI < value < HALF_PI:
        return (
            f"out of range: {value:.6g} rad = {math.degrees(value):.6g} deg, outside (-90, 90) deg"
        )
    return None


def check_leg_command(names, positions, robot: Robot) -> tuple[float, float, str | None]:
    """(touchdown angle rad, thrust u, None) of a /slip/leg_command JointState's ``name``
    and ``position`` (joints leg_angle, rad, and leg_length, m: the rest length after the
    thrust, l0*(1 + u)), or (nan, nan, why it cannot be applied)."""
    names, positions = list(names), [float(p) for p in positions]
    bad = (math.nan, math.nan)
    if sorted(names) != sorted(LEG_JOINTS):
        return (*bad, f"joints must be {' and '.join(LEG_JOINTS)} (each once), got {names!r}")
    if len(positions) != len(names):
        return (*bad, f"{len(names)} joint names but {len(positions)} positions")
    given = dict(zip(names, positions, strict=True))
    angle, length = given["leg_angle"], given["leg_length"]
    reason = check_command(angle)
    if reason:
        return (*bad, f"leg_angle {reason}")
    if not math.isfinite(length):
        return (*bad, f"leg_length {'NaN' if math.isnan(length) else f'infinite ({length})'}")
    l0, limit = robot.leg_length, robot.max_thrust
    u = length / l0 - 1.0
    if not abs(u) <= limit + THRUST_ROUNDING:
        return (
            *bad,
            f"thrust beyond the actuator limit: leg_length {length:.9g} m is "
            f"l0*(1 + {u:.6g}) with l0 = {l0:g} m, |thrust| at most "
            f"max_thrust = {limit:g} (leg_length within "
            f"[{l0 * (1 - limit):.9g}, {l0 * (1 + limit):.9g}] m)",
        )
    return angle, max(-limit, min(limit, u)), None


def _float_param(description, lo, hi, extra=""):
    return ParameterDescriptor(
        type=ParameterType.PARAMETER_DOUBLE,
        description=description,
        additional_constraints=extra,
        floating_point_range=[FloatingPointRange(from_value=lo, to_value=hi)],
    )


#: name -> (default, descriptor); touchdown_angle's default (None) is the 1st-order fixed
#: point of the start apex, computed by the node
DESCRIPTORS = {
    "speed": (1.0, _float_param("start apex horizontal speed, m/s (next reset)", -100.0, 100.0)),
    "height": (0.35, _float_param("start apex height, m (next reset)", 0.0, 1000.0, "> 0")),
    "touchdown_angle": (
        None,
        _float_param(
            "start touchdown angle, rad from the vertical, + = foot ahead (next reset); until set "
            "it follows the start apex, recomputed at each reset",
            -HALF_PI,
            HALF_PI,
            "open interval (-pi/2, pi/2)",
        ),
    ),
    "max_thrust": (
        DEFAULT_MAX_THRUST,
        _float_param(
            "robot actuator limit: largest |thrust| of /slip/leg_command, a fraction of the leg "
            "length (the rest length after maximum compression within l0*(1 +- max_thrust))"
            + ROBOT_NOTE,
            0.0,
            MAX_THRUST,
        ),
    ),
    "real_time_factor": (
        1.0,
        _float_param(
            "sim time / wall time (1 = real time); 0 = as fast as possible, in lockstep with the "
            "commands",
            0.0,
            1000.0,
        ),
    ),
    "state_rate": (
        200.0,
        _float_param(
            "rate of /slip/state, /slip/leg, /slip/ground_force, Hz of sim time",
            0.0,
            100000.0,
            "> 0",
        ),
    ),
    "marker_rate": (
        30.0,
        _float_param("rate of /slip/markers, Hz of sim time (0 = off)", 0.0, 10000.0),
    ),
    "command_timeout": (
        1.0,
        _float_param(
            "lockstep: wall seconds to wait for a command after each apex", 0.0, 3600.0, "> 0"
        ),
    ),
    "fallback": (
        "mirror",
        ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING,
            additional_constraints="mirror | hold",
            description="angle used when a command is missing or refused: mirror = -(previous "
            "liftoff angle), hold = last applied angle",
        ),
    ),
    "max_strides": (
        0,
        ParameterDescriptor(
            type=ParameterType.PARAMETER_INTEGER,
            description="stop stepping after this many "
            "strides since start or reset (0 = unlimited)",
            integer_range=[IntegerRange(from_value=0, to_value=2**31 - 1)],
        ),
    ),
    "wait_for_subscribers": (
        0,
        ParameterDescriptor(
            type=ParameterType.PARAMETER_INTEGER,
            description="at start: hold the first /clock and "
            "apex back until /slip/apex has this many matched subscribers (at most "
            f"{START_TIMEOUT:g} s of wall time, then a warning; 0 = start at once)",
            read_only=True,
            integer_range=[IntegerRange(from_value=0, to_value=1000)],
        ),
    ),
    "on_fault": (
        "stop",
        ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING,
            additional_constraints="stop | reset",
            description="after a failed stride: stop (halt until /sim/reset) or reset (restart "
            "from the start apex and keep going)",
        ),
    ),
    "terrain": (
        "",
        ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING,
            additional_constraints=TERRAIN_SYNTAX,
            description="the ground: '' = flat at z = 0; a YAML file steps: [[x, height], ...] "
            "(m, x from the start apex, the ground at height from x on, 0 before the "
            "first step); random:AMPLITUDE,BLOCK_LENGTH,SEED[,LENGTH[,START]] (m, m, "
            "integer, m = 200, m = 0): blocks of uniform random height in "
            "[-AMPLITUDE, AMPLITUDE]; bounded in leg "
            f"lengths l0 ({BOUNDS}), the start apex above the ground" + ROBOT_NOTE,
        ),
    ),
    "apex_noise_speed": (
        0.0,
        _float_param(
            "standard deviation of the Gaussian noise on the speed of /slip/apex (what the "
            "planner is given; the true apex on /slip/apex_true), m/s" + ROBOT_NOTE,
            0.0,
            NOISE_PARAMS["apex_noise_speed"][0],
        ),
    ),
    "apex_noise_height": (
        0.0,
        _float_param(
            "standard deviation of the Gaussian noise on the height of /slip/apex, m" + ROBOT_NOTE,
            0.0,
            NOISE_PARAMS["apex_noise_height"][0],
        ),
    ),
    "angle_noise": (
        0.0,
        _float_param(
            "standard deviation of the Gaussian noise on the touchdown angle the sim applies, rad"
            + ROBOT_NOTE,
            0.0,
            NOISE_PARAMS["angle_noise"][0],
        ),
    ),
    "noise_seed": (
        0,
        ParameterDescriptor(
            type=ParameterType.PARAMETER_INTEGER,
            description="seed of the noise (numpy default_rng; "
            "three standard normals per apex: speed, height, angle), restarted at each /sim/reset"
            + ROBOT_NOTE,
            integer_range=[IntegerRange(from_value=0, to_value=2**31 - 1)],
        ),
    ),
}

#: the double parameters of DESCRIPTORS (the robot's are declared by common)
DOUBLE_PARAMS = tuple(
    name for name, (_, d) in DESCRIPTORS.items() if d.type == ParameterType.PARAMETER_DOUBLE
)


def validate_parameter(name: str, value) -> str | None:
    """Why a parameter value is refused, or None.  Ranges beyond the descriptors'."""
    if name in ROBOT_PARAMETERS:
        return robot_parameter_error(name, value)
    if name in ("height", "state_rate", "command_timeout"):
        if not (math.isfinite(value) and value > 0):
            return f"{name} must be a positive finite number, got {value!r}"
    elif name == "max_thrust":
        if not (math.isfinite(value) and 0 <= value <= MAX_THRUST):
            return (
                f"max_thrust must lie in [0, {MAX_THRUST:g}] (a fraction of the leg "
                f"length), got {value!r}"
            )
    elif name in ("real_time_factor", "marker_rate"):
        if not (math.isfinite(value) and value >= 0):
            return f"{name} must be a non-negative finite number, got {value!r}"
    elif name == "speed":
        if not math.isfinite(value):
            return f"speed must be finite, got {value!r}"
    elif name == "touchdown_angle":
        reason = check_command(value)
        if reason:
            return f"touchdown_angle {reason}"
    elif name == "fallback":
        if value not in FALLBACKS:
            return f"fallback must be one of {'|'.join(FALLBACKS)}, got {value!r}"
    elif name == "on_fault":
        if value not in ON_FAULT:
            return f"on_fault must be one of {'|'.join(ON_FAULT)}, got {value!r}"
    elif name in ("max_strides", "wait_for_subscribers", "noise_seed"):
        if value < 0:
            return f"{name} must be >= 0, got {value!r}"
    elif name in NOISE_PARAMS:
        bound, unit = NOISE_PARAMS[name]
        if not (math.isfinite(value) and 0 <= value <= bound):
            return f"{name} must lie in [0, {bound:g}] {unit} (a standard deviation), got {value!r}"
    return None


#: the parameters :func:`world_error` reads together (a set of any of them checks them all)
WORLD_PARAMS = ("terrain", "leg_length", "height")


def world_error(terrain: str, leg_length: float, height: float) -> str | None:
    """Why the terrain parameter cannot be the ground of a robot of ``leg_length`` (m)
    starting at an apex ``height`` (m) above the datum, or None: the terrain's syntax and
    bounds (nodes.sim.world.parse_terrain), and the start apex above the ground under it."""
    try:
        ground = parse_terrain(terrain, leg_length)
    except ValueError as exc:
        return str(exc)
    reason = check_start_apex(ground, height)
    return None if reason is None else f"terrain {terrain!r}: {reason}"


def usage(prog: str) -> str:
    lines = [
        f"usage: {prog} [--ros-args -p NAME:=VALUE ...]",
        "",
        "SLIP hopper simulator node 'sim'. Parameters:",
    ]
    lines.append(
        f"  {' '.join(ROBOT_PARAMETERS)}: the robot (kg, N/m, m, m/s^2, -; "
        f"default the paper's){ROBOT_NOTE}"
    )
    for name, (default, d) in DESCRIPTORS.items():
        shown = (
            "the 1st-order fixed point of the start apex"
            if default is None
            else "'' = flat"
            if default == ""
            else default
        )
        lines.append(f"  {name:<17} (default {shown}) {d.description}")
    return "\n".join(lines)


def refusal(changes: Iterable[tuple[str, object]], current: Mapping[str, object]) -> str | None:
    """Why a set of parameters (name, value) is refused, or None: each value by
    :func:`validate_parameter`, then the world they give with the ``current`` values of
    WORLD_PARAMS (those declared so far; the world is checked once all are)."""
    changes = list(changes)
    for name, value in changes:
        if name not in DESCRIPTORS and name not in ROBOT_PARAMETERS:
            continue
        reason = validate_parameter(name, value)
        if reason:
            return reason
    if not any(name in WORLD_PARAMS for name, _ in changes):
        return None
    values = {name: current[name] for name in WORLD_PARAMS if name in current}
    values.update({name: value for name, value in changes if name in WORLD_PARAMS})
    if len(values) < len(WORLD_PARAMS):
        return None
    return world_error(values["terrain"], float(values["leg_length"]), float(values["height"]))


@dataclass(frozen=True)
class Settings:
    """The parameters the stepping reads at every stride (a ``ros2 param set`` takes
    effect at the next one; those of the robot, the start and the world at /sim/reset)."""

    real_time_factor: float  # sim time / wall time; 0: lock-step
    state_rate: float  # Hz of sim time
    marker_rate: float  # Hz of sim time (0: off)
    command_timeout: float  # s of wall time (lock-step)
    fallback: str  # one of model.hopper.FALLBACKS
    max_strides: int  # 0: unlimited
    on_fault: str  # one of ON_FAULT

    @classmethod
    def read(cls, value: Callable[[str], object]) -> Settings:
        """The settings of ``value(name)``, a parameter's current value."""
        return cls(
            float(value("real_time_factor")),
            float(value("state_rate")),
            float(value("marker_rate")),
            float(value("command_timeout")),
            str(value("fallback")),
            int(value("max_strides")),
            str(value("on_fault")),
        )
