"""Multi-stride simulation with a touchdown policy, and SI records of strides.

A policy chooses the touchdown angle (rad from the vertical) of each stride from the
apex it starts at and the stride before it:

    policy(index, speed, height, previous) -> angle

with index the stride number (0 first), speed and height the non-dimensional apex, and
previous the preceding ``Stride`` (None for the first): a callable; the named policies
(fixed, mirror, ...) are planning.policies' scalar forms.  Without one the first angle
is held every stride.  The thrust of each stride (the rest-length change at maximum
compression, fraction of l0) is a constant or a callable of the same arguments.

A policy that decides in flight (planning.policies' deadbeat) has ``touchdown(index,
speed, height, previous, terrain, x0, clock, start, answered) -> (angle, thrust,
ground)``: its leg moves on a schedule of the time since the apex it answered (of speed
``answered``), and the stride from the arc's apex (speed, height) takes the angle, thrust
and ground (NaN: a stumble) where its foot first meets the terrain (flat ground: None;
x0 the arc's apex's x on it; clock the schedule's time at that apex, start the time from
which the foot moves on that arc: both 0 but after a push).  Its thrust replaces
``thrust``, which must then be 0.

Terrain and pushes (both off by default).  ``terrain`` (model.terrain.Terrain, lengths
in l0, x measured from the first start apex) gives each stride the ground its foot lands
on (a foot that meets a step's face is a stumble); apex heights stay above the world
datum (the flat ground, 0).  ``pushes`` are (t, dvx, dvz): a velocity change at time t
(from the first start apex, sqrt(l0/g); m/s-like speeds in sqrt(g l0)) applied in
flight, or at the liftoff that ends a stance it falls into (the next flight phase).  A
push in a stride's descending flight restarts that stride from the apex of the new
ballistic arc through the pushed state (model.push; in the past when the push points
down), with the same touchdown angle, its foot meeting the whole terrain from that apex
on; one in the rising flight moves the next apex there.
"""

from __future__ import annotations

import functools
import math
import numbers
from dataclasses import replace
from typing import Callable, Iterator, Union

from .outcome import Outcome
from .push import push_arc
from .robot import Robot, check_apex, check_apex_bounds, check_thrust
from .stride import Stride, stride, stumble_at_apex
from .terrain import Terrain, touchdown_ground

__all__ = [
    "Policy",
    "iter_strides",
    "iter_placed_strides",
    "pushed_stride",
    "simulate",
    "simulate_si",
    "stride_record",
    "MAX_STRIDES",
]

#: policy(index, speed, height, previous) -> angle (planning.policies.ScalarPolicy)
Policy = Callable[[int, float, float, Union[Stride, None]], float]

#: Most strides one simulation runs: a stride takes a few ms with solve_ivp, so this is
#: about a minute of work and, as SI records, about 10 MB.
MAX_STRIDES = 10_000


def pushed_stride(
    s: Stride,
    tau: float,
    dvx: float,
    dvz: float,
    R: float,
    cof: float,
    terrain: Terrain | None = None,
    x0: float = 0.0,
    redo=None,
):
    """A push (dvx, dvz) at time tau after the start apex of stride s, in its descending
    flight: (the stride restarted from the new arc's apex (model.push) with s's angle and
    thrust, that apex's (x, time) relative to s's start apex).  Its foot lands on the
    terrain seen from that apex (the whole terrain; x0: where s's start apex lies on it).
    ``redo(speed, height, x, t_apex, t_push)``: the restarted stride instead (an in-flight
    policy's; x its apex on the terrain, t_apex its time from s's start apex, t_push the
    push's from it).  ValueError outside the descending flight or for an apex beyond the
    stride maps' range."""
    if not 0.0 <= tau < s.t_touchdown:
        raise ValueError(
            f"a push at {tau:g} is not in the descending flight (touchdown at {s.t_touchdown:g})"
        )
    xa, ya, vx, ta = push_arc(
        s.start_speed * tau, s.start_height - 0.5 * tau * tau, s.start_speed, -tau, dvx, dvz
    )
    check_apex(vx, ya)
    check_apex_bounds(vx, ya)
    if redo is not None:
        return redo(vx, ya, x0 + xa, tau + ta, -ta), xa, tau + ta
    new = _ground_stride(vx, ya, s.touchdown_angle, R, cof, s.thrust, terrain, x0 + xa)
    return new, xa, tau + ta


def iter_strides(
    speed: float,
    height: float,
    first_angle: float,
    R: float,
    policy: Policy | None = None,
    strides: int = 10,
    cof: float = math.inf,
    thrust: Union[float, Policy] = 0.0,
    max_thrust: float | None = None,
    terrain: Terrain | None = None,
    pushes=(),
) -> Iterator[Stride]:
    """Yield up to ``strides`` strides from a non-dimensional apex; stops after a failed one.
    (See :func:`iter_placed_strides`, which also gives where each stride starts.)"""
    for s, _, _ in iter_placed_strides(
        speed, height, first_angle, R, policy, strides, cof, thrust, max_thrust, terrain, pushes
    ):
        yield s


def iter_placed_strides(
    speed: float,
    height: float,
    first_angle: float,
    R: float,
    policy: Policy | None = None,
    strides: int = 10,
    cof: float = math.inf,
    thrust: Union[float, Policy] = 0.0,
    max_thrust: float | None = None,
    terrain: Terrain | None = None,
    pushes=(),
) -> Iterator[tuple[Stride, float, float]]:
    """Yield up to ``strides`` strides from a non-dimensional apex; stops after a failed one.

    Each stride starts at the apex where the one before ended; positions in each Stride
    are measured from its own start apex.  Only the previous stride is kept, so the
    memory used does not grow with the number of strides.  thrust: a constant or a
    callable like a policy; max_thrust: the actuator limit it is checked against (default
    the stride maps' limit); terrain, pushes: see the module docstring.  Yields (stride,
    x, t): x and t of its start apex from the first one; a pushed stride carries ``push``.
    """
    if not (isinstance(strides, numbers.Integral) and 1 <= strides <= MAX_STRIDES):
        raise ValueError(f"strides must be an integer from 1 to {MAX_STRIDES}, got {strides!r}")
    if policy is not None and not callable(policy):
        raise TypeError(
            f"policy must be a callable (planning.policies' scalar forms) or None, got {policy!r}"
        )
    choose = policy if policy is not None else (lambda index, speed, height, prev: first_angle)
    in_flight = getattr(policy, "touchdown", None)
    if in_flight is not None and (callable(thrust) or thrust != 0.0):
        raise ValueError(
            f"policy {getattr(policy, 'name', policy)!r} chooses its own thrust in flight; "
            f"give no thrust, got {thrust!r}"
        )

    def check(u):
        if max_thrust is None:
            check_thrust(u)
        else:
            check_thrust(u, max_thrust, "thrust", "the actuator limit max_thrust =")
        return float(u)

    if callable(thrust):

        def push(*args):
            return check(thrust(*args))
    else:
        constant = check(thrust)

        def push(*args):
            return constant

    pending = sorted((float(t), float(dx), float(dz)) for t, dx, dz in pushes)
    for t, dx, dz in pending:
        if not (math.isfinite(t) and t >= 0 and math.isfinite(dx) and math.isfinite(dz)):
            raise ValueError(
                f"a push needs a time >= 0 and finite velocity changes, got ({t!r}, {dx!r}, {dz!r})"
            )
    previous = None
    x0 = t0 = 0.0
    for index in range(strides):
        clock = 0.0  # the in-flight schedule's time at this stride's (arc's) apex

        def redo(v, y, x, t_apex, t_push, index=index, previous=previous, base=clock, v0=speed):
            g, u, G = in_flight(
                index, v, y, previous, terrain, x, base + t_apex, max(t_push, 0.0), v0
            )
            return _landed_stride(v, y, g, R, cof, check(u), G)

        if in_flight is not None:
            s = redo(speed, height, x0, 0.0, 0.0)
        else:
            angle = choose(index, speed, height, previous)
            u = push(index, speed, height, previous)
            s = _ground_stride(speed, height, angle, R, cof, u, terrain, x0)
        while pending and pending[0][0] < t0 + _pushable(s):
            t, dvx, dvz = pending.pop(0)
            tau = max(t - t0, 0.0)
            if tau < s.t_touchdown:  # descending flight: a new arc
                again = None
                if in_flight is not None:
                    again = functools.partial(redo, base=clock)
                s, xa, ta = pushed_stride(s, tau, dvx, dvz, R, cof, terrain, x0, again)
                x0, t0, clock = x0 + xa, t0 + ta, clock + ta
            else:  # stance (-> at liftoff) or rising flight
                tau = max(tau, s.t_touchdown + s.stance_time)
                delta = s.duration - tau  # time left to the next apex
                x, y = s.apex_x - s.apex_speed * delta, s.apex_height - 0.5 * delta * delta
                xa, ya, va, ta = push_arc(x, y, s.apex_speed, delta, dvx, dvz)
                s = replace(
                    s, apex_x=xa, apex_height=ya, apex_speed=va, t_rise=s.t_rise - delta + ta
                )  # the next stride judges a low apex
            s = replace(s, push=(t, dvx, dvz))
        yield s, x0, t0
        if s.outcome is not Outcome.OK:
            return
        x0, t0 = x0 + s.apex_x, t0 + s.duration
        speed, height, previous = s.apex_speed, s.apex_height, s


def _pushable(s: Stride) -> float:
    """How long after its start apex a push still acts on stride s: to its next apex, or, for
    a failed stride, only in its descending flight (its stance never reaches a liftoff)."""
    if s.ok:
        return s.duration
    return s.t_touchdown if math.isfinite(s.t_touchdown) else 0.0


def _ground_stride(speed, height, angle, R, cof, u, terrain, x0):
    """The stride with its foot on the terrain (flat ground without one); x0: where its
    start apex lies on the terrain's x axis."""
    if terrain is None:
        if not height > 0:  # a push drove the apex to or below the ground
            return stumble_at_apex(speed, height, angle, R, cof, u)
        return stride(speed, height, angle, R, cof, u)
    ground = touchdown_ground(terrain, x0, height, speed, angle)
    return _landed_stride(speed, height, angle, R, cof, u, ground)


def _landed_stride(speed, height, angle, R, cof, u, ground):
    """The stride landing on ground at ``ground`` (NaN: the foot met a step's face or
    started below the ground: a stumble)."""
    if math.isnan(ground):  # the foot meets a step's face
        ground = height  # stride() reports an apex at the ground as a stumble
    if ground == 0.0 and not height > 0:
        return stumble_at_apex(speed, height, angle, R, cof, u)
    return stride(speed, height, angle, R, cof, u, ground)


def simulate(
    speed: float,
    height: float,
    first_angle: float,
    R: float,
    policy: Policy | None = None,
    strides: int = 10,
    cof: float = math.inf,
    thrust: Union[float, Policy] = 0.0,
    max_thrust: float | None = None,
    terrain: Terrain | None = None,
    pushes=(),
) -> list[Stride]:
    """iter_strides() as a list (each Stride holds its dense stance solution)."""
    return list(
        iter_strides(
            speed, height, first_angle, R, policy, strides, cof, thrust, max_thrust, terrain, pushes
        )
    )


def simulate_si(
    robot: Robot,
    speed: float,
    height: float,
    first_angle_deg: float,
    policy: Policy | None = None,
    strides: int = 10,
    thrust: Union[float, Policy] = 0.0,
    terrain: Terrain | None = None,
    pushes=(),
) -> list[dict]:
    """Strides in SI units: speed (m/s), height (m), angle (deg), thrust (fraction of l0,
    within the robot's max_thrust; constant or a policy-like callable of the
    non-dimensional apex), terrain (lengths in m, x from the start apex), pushes [(t s,
    dvx m/s, dvz m/s), ...]; returns stride_record()s (the dense stance solutions are not
    kept)."""
    robot.check_apex(speed, height)
    if not callable(thrust):
        robot.check_thrust(thrust)
    v, l0, ts = robot.velocity_scale, robot.leg_length, robot.time_scale
    scaled = None if terrain is None else terrain.scaled(1.0 / l0)
    kicks = [(t / ts, dvx / v, dvz / v) for t, dvx, dvz in pushes]
    return [
        stride_record(s, robot, index=i, x_offset=x * l0, t_offset=t * ts)
        for i, (s, x, t) in enumerate(
            iter_placed_strides(
                speed / v,
                height / l0,
                math.radians(first_angle_deg),
                robot.R,
                policy,
                strides,
                robot.cof,
                thrust,
                robot.max_thrust,
                scaled,
                kicks,
            )
        )
    ]


def stride_record(
    s: Stride, robot: Robot, index: int = 0, x_offset: float = 0.0, t_offset: float = 0.0
) -> dict:
    """One stride in SI units (m, m/s, s, deg, N); NaN fields become None.

    apex_* describe the apex the stride ends in; start_* the apex it starts from;
    x positions are offset by x_offset (m), times by t_offset (s); thrust is the
    rest-length change (fraction of l0) and energy_change the energy it adds (J);
    ground_height the ground under the touchdown foot (m) and energy the start apex's
    energy m g z + m v^2/2 (J, datum z = 0); push the push applied in the stride (time
    from the start, s; dvx, dvz m/s), or None.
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
        "liftoff_angle": (
            fin(math.degrees(s.liftoff_angle)) if math.isfinite(s.liftoff_angle) else None
        ),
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
        "ground_height": s.ground * l0,
        "energy": (s.start_height + 0.5 * s.start_speed**2) * fs * l0,
        "push": None
        if s.push is None
        else {"time": s.push[0] * ts, "dvx": s.push[1] * vs, "dvz": s.push[2] * vs},
        "outcome": s.outcome.label,
        "fail_phase": s.fail_phase,
        "fail_time": fin(s.fail_time, ts, t_offset),
        "fail_x": fin(s.fail_state[0], l0, x_offset),
        "fail_y": fin(s.fail_state[1], l0),
    }
