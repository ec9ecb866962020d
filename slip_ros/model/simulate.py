"""Multi-stride simulation with a touchdown policy, and SI records of strides.

A policy chooses the touchdown angle (rad from the vertical) of each stride from the
apex it starts at and the stride before it:

    policy(index, speed, height, previous) -> angle

with index the stride number (0 first), speed and height the non-dimensional apex, and
previous the preceding ``Stride`` (None for the first).  The thrust of each stride (the
rest-length change at maximum compression, fraction of l0) is a constant or a callable
of the same arguments.
"""
from __future__ import annotations

import math
import numbers
from typing import Callable, Iterator, Union

from .outcome import Outcome
from .robot import Robot, check_thrust, check_touchdown_angle
from .stride import Stride, stride

__all__ = ["Policy", "fixed_policy", "mirror_policy", "make_policy", "iter_strides", "simulate",
           "simulate_si", "stride_record", "MAX_STRIDES"]

Policy = Callable[[int, float, float, Union[Stride, None]], float]

#: Most strides one simulation runs: a stride takes a few ms with solve_ivp, so this is
#: about a minute of work and, as SI records, about 10 MB.
MAX_STRIDES = 10_000


def fixed_policy(angle: float) -> Policy:
    """Touch down at the same angle (rad) every stride."""
    check_touchdown_angle(angle)
    return lambda index, speed, height, previous: angle


def mirror_policy(first_angle: float) -> Policy:
    """The mirror rule of the 2nd-order fixed points: gamma_td,n+1 = -gamma_lo,n.

    By time reversibility of the conservative SLIP it returns the body to its start
    apex after two strides.
    """
    check_touchdown_angle(first_angle)

    def policy(index, speed, height, previous):
        return first_angle if previous is None else -previous.liftoff_angle
    return policy


def make_policy(policy: Union[str, Policy], first_angle: float) -> Policy:
    """'fixed', 'mirror' or a callable (returned as is)."""
    if callable(policy):
        return policy
    if policy == "fixed":
        return fixed_policy(first_angle)
    if policy == "mirror":
        return mirror_policy(first_angle)
    raise ValueError(f"policy must be 'fixed', 'mirror' or a callable, got {policy!r}")


def iter_strides(speed: float, height: float, first_angle: float, R: float,
                 policy: Union[str, Policy] = "fixed", strides: int = 10,
                 cof: float = math.inf, thrust: Union[float, Policy] = 0.0,
                 max_thrust: float | None = None) -> Iterator[Stride]:
    """Yield up to ``strides`` strides from a non-dimensional apex; stops after a failed one.

    Each stride starts at the apex where the one before ended; positions in each Stride
    are measured from its own start apex.  Only the previous stride is kept, so the
    memory used does not grow with the number of strides.  thrust: a constant or a
    callable like a policy; max_thrust: the actuator limit it is checked against (default
    the stride maps' limit).
    """
    if not (isinstance(strides, numbers.Integral) and 1 <= strides <= MAX_STRIDES):
        raise ValueError(f"strides must be an integer from 1 to {MAX_STRIDES}, got {strides!r}")
    choose = make_policy(policy, first_angle)

    def check(u):
        if max_thrust is None:
            check_thrust(u)
        else:
            check_thrust(u, max_thrust, "thrust", "the actuator limit max_thrust =")
        return float(u)
    if callable(thrust):
        push = lambda *args: check(thrust(*args))   # noqa: E731
    else:
        constant = check(thrust)
        push = lambda *args: constant               # noqa: E731
    previous = None
    for index in range(strides):
        angle = choose(index, speed, height, previous)
        s = stride(speed, height, angle, R, cof, push(index, speed, height, previous))
        yield s
        if s.outcome is not Outcome.OK:
            return
        speed, height, previous = s.apex_speed, s.apex_height, s


def simulate(speed: float, height: float, first_angle: float, R: float,
             policy: Union[str, Policy] = "fixed", strides: int = 10,
             cof: float = math.inf, thrust: Union[float, Policy] = 0.0,
             max_thrust: float | None = None) -> list[Stride]:
    """iter_strides() as a list (each Stride holds its dense stance solution)."""
    return list(iter_strides(speed, height, first_angle, R, policy, strides, cof, thrust, max_thrust))


def simulate_si(robot: Robot, speed: float, height: float, first_angle_deg: float,
                policy: Union[str, Policy] = "fixed", strides: int = 10,
                thrust: Union[float, Policy] = 0.0) -> list[dict]:
    """Strides in SI units: speed (m/s), height (m), angle (deg), thrust (fraction of l0,
    within the robot's max_thrust; constant or a policy-like callable of the
    non-dimensional apex); returns stride_record()s (the dense stance solutions are not
    kept)."""
    robot.check_apex(speed, height)
    if not callable(thrust):
        robot.check_thrust(thrust)
    v, l0 = robot.velocity_scale, robot.leg_length
    records, x0, t0 = [], 0.0, 0.0
    for i, s in enumerate(iter_strides(speed / v, height / l0, math.radians(first_angle_deg), robot.R,
                                       policy, strides, robot.cof, thrust, robot.max_thrust)):
        records.append(stride_record(s, robot, index=i, x_offset=x0, t_offset=t0))
        if s.ok:
            x0 += s.apex_x * l0
            t0 += s.duration * robot.time_scale
    return records


def stride_record(s: Stride, robot: Robot, index: int = 0, x_offset: float = 0.0,
                  t_offset: float = 0.0) -> dict:
    """One stride in SI units (m, m/s, s, deg, N); NaN fields become None.

    apex_* describe the apex the stride ends in; start_* the apex it starts from;
    x positions are offset by x_offset (m), times by t_offset (s); thrust is the
    rest-length change (fraction of l0) and energy_change the energy it adds (J).
    """
    l0, ts, vs, fs = robot.leg_length, robot.time_scale, robot.velocity_scale, robot.force_scale

    def fin(value, scale=1.0, offset=0.0):
        return None if not math.isfinite(value) else value * scale + offset

    return {
        "stride": index,
        "start_time": t_offset,
        "start_speed": s.start_speed * vs,
        "start_height": s.start_height * l0,
        "touchdown_angle": math.degrees(s.touchdown_angle),
        "liftoff_angle": fin(math.degrees(s.liftoff_angle)) if math.isfinite(s.liftoff_angle) else None,
        "touchdown_time": fin(s.t_touchdown, ts, t_offset),
        "touchdown_height": fin(s.touchdown[1], l0),
        "foot_x": fin(s.foot_x, l0, x_offset),
        "stance_time": fin(s.stance_time, ts),
        "flight_time": fin(s.flight_time, ts),
        "apex_speed": fin(s.apex_speed, vs),
        "apex_height": fin(s.apex_height, l0),
        "apex_x": fin(s.apex_x, l0, x_offset),
        "friction_ratio": fin(s.friction_ratio),
        "max_compression": fin(s.max_compression),
        "min_normal_force": fin(s.min_normal_force, fs),
        "thrust": s.thrust,
        "energy_change": fin(s.energy_change, fs * l0),
        "outcome": s.outcome.label,
        "fail_phase": s.fail_phase,
        "fail_time": fin(s.fail_time, ts, t_offset),
        "fail_x": fin(s.fail_state[0], l0, x_offset),
        "fail_y": fin(s.fail_state[1], l0),
    }
