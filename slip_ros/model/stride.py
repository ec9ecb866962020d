"""The scalar stride map: one apex-to-apex stride with a dense stance trajectory.

Flight is ballistic (closed form); stance is integrated with scipy's DOP853 at tight
tolerance, with liftoff (eq. 23), ground contact of the body and the extrema of the leg
angle located as solver events.  All quantities non-dimensional (see dynamics.py);
angles in rad from the vertical.  Horizontal positions are measured from the start apex.

Thrust: a stride may take a rest-length change u (fraction of l0).  At maximum leg
compression (dl/dt crossing 0 upwards, a terminal solver event) the rest length becomes
1 + u and the stance is continued from the located state; the foot leaves the ground
when the leg reaches its new rest length, or at once if it is already longer.  In flight
the leg returns to l0, so every touchdown is at rest length 1.  u = 0 is the
conservative stride, integrated in one piece exactly as without thrust.

Ground: a stride may land on ground at height ``ground`` (l0, the datum of the apex
height).  The SLIP is invariant under vertical translation, so that stride is the flat
stride from the apex height height - ground with every height shifted back by ground;
the stance solution stays relative to the foot, which stands at (foot_x, ground).  An
apex at or below that ground is a stumble.

scipy.integrate (0.5-0.8 s of CPU to import) is imported by the first stride, or ahead of
it in a thread of its own by :func:`preload_integrator`, which the executables integrating
strides (the sim, the bringup, the demo) call first thing.
"""

from __future__ import annotations

import importlib
import math
import threading
from dataclasses import dataclass, field, replace

import numpy as np

from .dynamics import (
    apex_after_liftoff,
    ground_force,
    leg_angle,
    stance_rhs_point,
    thrust_energy_change,
    touchdown_state,
)
from .outcome import Outcome, UnresolvedStride
from .robot import (
    check_apex,
    check_apex_bounds,
    check_relative_stiffness,
    check_thrust,
    check_touchdown_angle,
)

__all__ = [
    "Stride",
    "stride",
    "stumble_at_apex",
    "stumble_in_flight",
    "STANCE_TIME_LIMIT",
    "RTOL",
    "ATOL",
    "preload_integrator",
]

#: Stance longer than this (non-dimensional time) counts as NO_LIFTOFF.
STANCE_TIME_LIMIT = 20.0
RTOL = 1e-12
ATOL = 1e-13

_preloading: list[threading.Thread] = []
_preload_lock = threading.Lock()


def preload_integrator() -> threading.Thread:
    """Import scipy.integrate in a daemon thread, started by the first call of the process
    (returned, for a caller that wants to join it).  A stride that comes first waits for
    that import (Python's module lock) rather than importing it again."""
    with _preload_lock:
        if not _preloading:
            thread = threading.Thread(
                target=importlib.import_module,
                args=("scipy.integrate",),
                name="scipy-integrate-import",
                daemon=True,  # a process ending meanwhile need not wait for it
            )
            thread.start()
            _preloading.append(thread)
        return _preloading[0]


_NAN4 = (math.nan,) * 4


@dataclass(frozen=True)
class Stride:
    """One stride from an apex to the next (non-dimensional; angles in rad).

    States are (x, y, vx, vy) of the body with x measured from the start apex.
    On a failed stride the fields past the failure are NaN and fail_phase,
    fail_time (since the start apex) and fail_state say where it failed.
    """

    R: float
    cof: float
    start_speed: float
    start_height: float
    touchdown_angle: float
    outcome: Outcome
    t_touchdown: float = math.nan  # apex -> touchdown
    stance_time: float = math.nan
    t_rise: float = math.nan  # liftoff -> next apex
    foot_x: float = math.nan
    touchdown: tuple = _NAN4
    liftoff: tuple = _NAN4
    liftoff_angle: float = math.nan
    apex_speed: float = math.nan
    apex_height: float = math.nan
    apex_x: float = math.nan
    friction_ratio: float = math.nan  # largest |F_G|/N_G in stance: the CoF the stride needs
    min_normal_force: float = math.nan  # smallest N_G inside stance, units of m*g
    max_compression: float = math.nan  # largest 1 - l
    thrust: float = 0.0  # rest-length change u at maximum compression (l0)
    ground: float = 0.0  # height of the ground the foot lands on (l0)
    push: tuple | None = None  # (t, dvx, dvz) model.simulate applied in this stride
    switch_time: float = math.nan  # touchdown -> maximum compression (rest length changed)
    switch_length: float = math.nan  # leg length l_min there
    energy_change: float = math.nan  # next apex energy - start apex energy (m*g*l0)
    fail_phase: str | None = None
    fail_time: float = math.nan
    fail_state: tuple = _NAN4
    stance_solution: object = field(default=None, repr=False, compare=False)

    @property
    def ok(self) -> bool:
        return self.outcome is Outcome.OK

    @property
    def flight_time(self) -> float:
        return self.t_touchdown + self.t_rise

    @property
    def duration(self) -> float:
        return self.t_touchdown + self.stance_time + self.t_rise

    def rest_length(self, t_since_touchdown):
        """The spring's rest length (l0) at times since touchdown: 1, then 1 + thrust from
        the maximum compression on."""
        t = np.asarray(t_since_touchdown, dtype=float)
        if self.thrust == 0.0 or not math.isfinite(self.switch_time):
            return np.ones(t.shape)
        return np.where(t > self.switch_time, 1.0 + self.thrust, 1.0)

    def stance_state(self, t_since_touchdown):
        """Body state (x, y, vx, vy) at times since touchdown, from the dense stance solution."""
        rel = np.asarray(self.stance_solution(t_since_touchdown))
        rel[0] = rel[0] + self.foot_x
        return rel


class _StanceSolution:
    """Dense stance solution of a stride with a rest-length switch at ``t_switch``:
    ``first`` before it, ``second`` (integrated on from there) after it."""

    def __init__(self, first, second, t_switch: float):
        self.first, self.second, self.t_switch = first, second, t_switch

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        if t.ndim == 0:
            return (self.first if t <= self.t_switch else self.second)(t)
        out = np.empty((4,) + t.shape)
        before = t <= self.t_switch
        if before.any():
            out[:, before] = self.first(t[before])
        if (~before).any():
            out[:, ~before] = self.second(t[~before])
        return out


def _events(
    R: float, cof: float, rest: float = 1.0, t_start: float = 0.0, turn_terminal: bool = False
):
    if rest == 1.0 and t_start == 0.0:

        def liftoff(t, s):
            # l = 1 at touchdown is a trivial root: keep it out of the first step's bracket
            return math.hypot(s[0], s[1]) - 1.0 if t > 0.0 else -1.0
    else:

        def liftoff(t, s):
            return math.hypot(s[0], s[1]) - rest

    liftoff.terminal, liftoff.direction = True, 1.0

    def ground(t, s):
        return s[1]

    ground.terminal, ground.direction = True, -1.0

    def angle_extremum(t, s):
        return s[0] * s[3] - s[1] * s[2]

    def leg_turn(t, s):
        return s[0] * s[2] + s[1] * s[3]

    leg_turn.direction = 1.0
    leg_turn.terminal = turn_terminal

    def cone(t, s):
        return abs(s[0]) - cof * s[1]

    cone.direction = 1.0
    return [liftoff, ground, angle_extremum, leg_turn] + ([cone] if math.isfinite(cof) else [])


def stride(
    speed: float,
    height: float,
    angle: float,
    R: float,
    cof: float = math.inf,
    thrust: float = 0.0,
    ground: float = 0.0,
) -> Stride:
    """Map an apex (speed, height) and touchdown angle to the next apex.

    speed: horizontal apex velocity (units sqrt(g*l0), signed); height: apex height (l0);
    angle: touchdown angle from the vertical (rad, in (-pi/2, pi/2), positive = foot
    ahead in the direction of +x); R: relative stiffness; cof: friction coefficient
    (inf: no friction check); thrust: rest-length change u at maximum compression
    (fraction of l0, |u| <= MAX_THRUST; a robot's own limit is checked by its
    ``check_thrust``); ground: height of the ground the foot lands on (l0, the datum of
    ``height``; see the module docstring).
    """
    if ground == 0.0:
        return _flat_stride(speed, height, angle, R, cof, thrust)
    if not (isinstance(ground, (int, float)) and math.isfinite(ground)):
        raise ValueError(f"ground height must be a finite number (l0), got {ground!r}")
    ground = float(ground)
    if not height - ground > 0:  # the body at or below the ground ahead
        return stumble_at_apex(speed, height, angle, R, cof, thrust, ground)
    s = _flat_stride(speed, height - ground, angle, R, cof, thrust)

    def up(state):
        return (state[0], state[1] + ground, *state[2:])

    return replace(
        s,
        start_height=float(height),
        ground=ground,
        touchdown=up(s.touchdown),
        liftoff=up(s.liftoff),
        apex_height=s.apex_height + ground,
        fail_state=up(s.fail_state),
    )


def stumble_at_apex(
    speed: float,
    height: float,
    angle: float,
    R: float,
    cof: float = math.inf,
    thrust: float = 0.0,
    ground: float = 0.0,
) -> Stride:
    """The stride of an apex at or below the ground ahead: a stumble at the apex."""
    check_touchdown_angle(angle)
    return stumble_in_flight(speed, height, angle, R, cof, thrust, ground, 0.0)


def stumble_in_flight(
    speed: float,
    height: float,
    angle: float,
    R: float,
    cof: float,
    thrust: float,
    ground: float,
    tau: float,
) -> Stride:
    """The stride that stumbles in its descending flight tau after its apex (0: at the
    apex), the foot meeting the ground or a step's face there."""
    return Stride(
        R=R,
        cof=cof,
        start_speed=float(speed),
        start_height=float(height),
        touchdown_angle=float(angle),
        thrust=float(thrust),
        ground=float(ground),
        outcome=Outcome.STUMBLE,
        fail_phase="flight",
        fail_time=float(tau),
        fail_state=(
            (speed * tau, height - 0.5 * tau * tau, float(speed), -tau)
            if tau
            else (0.0, float(height), float(speed), 0.0)  # at the apex, no signed zeros
        ),
    )


def _flat_stride(
    speed: float, height: float, angle: float, R: float, cof: float = math.inf, thrust: float = 0.0
) -> Stride:
    """stride() on flat ground at height 0."""
    check_apex(speed, height)
    check_apex_bounds(speed, height)
    check_touchdown_angle(angle)
    check_relative_stiffness(R)
    if not cof >= 0:
        raise ValueError(
            f"friction coefficient cof must be non-negative (inf: no check), got {cof!r}"
        )
    check_thrust(thrust)
    thrust = float(thrust)
    base = dict(
        R=R,
        cof=cof,
        start_speed=float(speed),
        start_height=float(height),
        touchdown_angle=float(angle),
        thrust=thrust,
    )

    t_td, x_td, s_td = touchdown_state(speed, height, angle)
    t_td, x_td = float(t_td), float(x_td)
    if not math.isfinite(t_td):
        return Stride(
            **base,
            outcome=Outcome.STUMBLE,
            fail_phase="flight",
            fail_time=0.0,
            fail_state=(0.0, float(height), float(speed), 0.0),
        )
    s_td = s_td.astype(float)
    foot_x = x_td - s_td[0]
    td_abs = (x_td, float(s_td[1]), float(s_td[2]), float(s_td[3]))
    base.update(t_touchdown=t_td, foot_x=foot_x, touchdown=td_abs)

    l_rate = float(s_td[0] * s_td[2] + s_td[1] * s_td[3])
    if l_rate >= 0.0:
        return Stride(
            **base,
            outcome=Outcome.UNLOADED_TOUCHDOWN,
            fail_phase="touchdown",
            fail_time=t_td,
            fail_state=td_abs,
        )

    from scipy.integrate import solve_ivp  # here: 0.5-0.8 s to import, not every user's

    def integrate(state, t0, rest, turn_terminal):
        Rl = R * rest
        sol = solve_ivp(
            lambda t, s: stance_rhs_point(t, s, R, Rl),
            (t0, STANCE_TIME_LIMIT),
            state,
            method="DOP853",
            rtol=RTOL,
            atol=ATOL,
            dense_output=True,
            events=_events(R, cof, rest, t0, turn_terminal),
        )
        if sol.status < 0:  # the solver gave up: no outcome can be read from where it stopped
            raise UnresolvedStride(
                f"stance integration from apex ({speed!r}, {height!r}), "
                f"touchdown {angle!r} rad, thrust {thrust!r}, R = {R!r} failed "
                f"at t = {sol.t[-1]:.6g}: {sol.message}"
            )
        return sol

    # pieces: (solution, rest length); with thrust the first ends at maximum compression
    sol = integrate(s_td, 0.0, 1.0, thrust != 0.0)
    pieces = [(sol, 1.0)]
    t_switch = l_switch = math.nan
    immediate = False
    if thrust != 0.0 and sol.t_events[3].size and not sol.t_events[1].size:
        t_switch = float(sol.t[-1])
        z = sol.y[:, -1]
        l_switch = math.hypot(z[0], z[1])
        rest = 1.0 + thrust
        if l_switch >= rest:  # already longer than the new rest length: leaves at once
            immediate = True
        else:
            pieces.append((integrate(z, t_switch, rest, False), rest))
    last = pieces[-1][0]
    end = last.y[:, -1]
    t_end = float(last.t[-1])
    t_lift = np.array([t_end]) if immediate else last.t_events[0]
    ground_events = [
        (t, y) for p, _ in pieces for t, y in zip(p.t_events[1], p.y_events[1], strict=False)
    ]

    def absolute(s):
        return (float(s[0] + foot_x), float(s[1]), float(s[2]), float(s[3]))

    # Friction: the ground force lies along the leg, so |F_G|/N_G = |tan(gamma)|; its
    # largest value over stance is at touchdown, at the end, or at an extremum of gamma.
    candidates = [s_td, end] + [
        y
        for p, _ in pieces
        for y, t in zip(p.y_events[2], p.t_events[2], strict=False)
        if 0 < t < t_end
    ]
    gammas = np.abs(leg_angle(np.array(candidates).T))
    friction = float(np.tan(gammas.max()))
    min_n = float(min(ground_force(p.y, R, rest)[1].min() for p, rest in pieces))
    turns = [
        y
        for p, _ in pieces
        for y, t in zip(p.y_events[3], p.t_events[3], strict=False)
        if 0 < t < t_end
    ]
    compression = float(
        1.0
        - min(
            [
                *(np.hypot(p.y[0], p.y[1]).min() for p, _ in pieces),
                *(math.hypot(y[0], y[1]) for y in turns),
            ]
        )
    )
    dense = sol.sol if len(pieces) == 1 else _StanceSolution(sol.sol, last.sol, t_switch)
    base.update(
        friction_ratio=friction,
        min_normal_force=min_n,
        max_compression=compression,
        stance_solution=dense,
        switch_time=t_switch,
        switch_length=l_switch,
    )

    if ground_events:
        tg, yg = ground_events[0]
        return Stride(
            **base,
            outcome=Outcome.FALL,
            fail_phase="stance",
            fail_time=t_td + float(tg),
            fail_state=absolute(yg),
        )
    if not t_lift.size:
        return Stride(
            **base,
            outcome=Outcome.NO_LIFTOFF,
            fail_phase="stance",
            fail_time=t_td + t_end,
            fail_state=absolute(end),
        )

    lo_abs = absolute(end)
    energy = 0.0 if thrust == 0.0 else float(thrust_energy_change(thrust, l_switch, R))
    base.update(
        stance_time=t_end, liftoff=lo_abs, liftoff_angle=float(leg_angle(end)), energy_change=energy
    )
    if math.isfinite(cof) and friction > cof:
        cone = [
            (t, y) for p, _ in pieces for t, y in zip(p.t_events[4], p.y_events[4], strict=False)
        ]
        if abs(s_td[0]) > cof * s_td[1]:
            where_t, where_s = t_td, td_abs
        else:
            where_t, where_s = t_td + float(cone[0][0]), absolute(cone[0][1])
        return Stride(
            **base, outcome=Outcome.SLIP, fail_phase="stance", fail_time=where_t, fail_state=where_s
        )
    if end[3] <= 0.0:
        return Stride(
            **base,
            outcome=Outcome.NO_APEX,
            fail_phase="liftoff",
            fail_time=t_td + t_end,
            fail_state=lo_abs,
        )
    t_rise, dx, v_apex, y_apex = apex_after_liftoff(end)
    return Stride(
        **base,
        outcome=Outcome.OK,
        t_rise=float(t_rise),
        apex_speed=float(v_apex),
        apex_height=float(y_apex),
        apex_x=lo_abs[0] + float(dx),
    )
