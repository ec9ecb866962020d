"""The hopper's scheduled strides (model.scheduled, Hopper.preview_schedule) against an
independent computation: the touchdown where the scheduled foot first meets the ground
(a fine grid of the foot height with np.interp's schedule, refined by brentq), then the
world-frame solve_ivp stride (support.reference) at that touchdown's angle with the rest
length sampled there, onto a raised and a lowered level; the descent and the stride show
the scheduled angle in flight; a step's face is a stumble; a push keeps the schedule."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq
from support.reference import world_stride
from support.robot import ROBOT

from slip_ros.model.flight import ScheduleSI
from slip_ros.model.hopper import Hopper
from slip_ros.model.outcome import Outcome
from slip_ros.model.terrain import Terrain

L0, G = ROBOT.leg_length, ROBOT.gravity
SPEED, HEIGHT = 1.5, 0.5  # m/s, m: the apex the strides start from
#: a retracting leg (rad) that lengthens its rest length after 0.2 s (m)
SCHEDULE = ScheduleSI(
    np.array([0.0, 0.12, 0.25, 0.4]),
    np.array([0.32, 0.30, 0.2, 0.15]),
    L0 * np.array([0.97, 0.97, 1.04, 1.05]),
).check(ROBOT)


def _reference_touchdown(ground: float):
    """(t s, angle rad, rest length m) where the foot y - g t^2/2 - l0 cos(gamma(t)) first
    reaches ``ground``: the first sign change on a 1e-5 s grid, then brentq."""

    def gap(t):
        return (
            HEIGHT
            - 0.5 * G * t * t
            - L0 * math.cos(np.interp(t, SCHEDULE.time, SCHEDULE.angle))
            - ground
        )

    t = np.arange(0.0, 1.0, 1e-5)
    below = np.flatnonzero(np.array([gap(x) for x in t]) <= 0)
    k = int(below[0])
    td = brentq(gap, t[k - 1], t[k], xtol=1e-15)
    return td, *(
        float(np.interp(td, SCHEDULE.time, v)) for v in (SCHEDULE.angle, SCHEDULE.rest_length)
    )


@pytest.mark.parametrize("level", [0.1, -0.08])  # m: raised, lowered (the foot lands past x = 0.3)
def test_a_scheduled_stride_onto_a_level_is_the_reference_stride(level):
    hop = Hopper(ROBOT, SPEED, HEIGHT, 0.2, terrain=Terrain(np.array([0.3]), np.array([level])))
    tl = hop.preview_schedule(SCHEDULE)
    assert tl.ok and tl.ground == level
    td, angle, rest = _reference_touchdown(level)
    thrust = rest / L0 - 1.0
    assert abs(thrust) > 1e-3  # the rest length moved before the touchdown: a real thrust
    assert tl.touchdown.time == pytest.approx(td, abs=1e-9)
    assert tl.angle == pytest.approx(angle, abs=1e-9)
    assert tl.thrust == pytest.approx(thrust, abs=1e-9)
    ref = world_stride(
        SPEED,
        HEIGHT,
        angle,
        level,
        k_over_m=ROBOT.stiffness / ROBOT.mass,
        leg_length=L0,
        gravity=G,
        thrust=thrust,
    )
    assert tl.apex.vx == pytest.approx(ref.apex_speed, abs=1e-7)
    assert tl.apex.z == pytest.approx(ref.apex_height, abs=1e-7)
    assert tl.liftoff.time == pytest.approx(ref.t_liftoff, abs=1e-7)
    # the flight shows the schedule, the stance the stance
    t = np.linspace(0.0, td, 7)
    np.testing.assert_allclose(
        tl.sample(t).leg_angle, np.interp(t, SCHEDULE.time, SCHEDULE.angle), atol=1e-12
    )
    d = hop.schedule_descent(SCHEDULE)
    assert d.touchdown_time == pytest.approx(td, abs=1e-9) and d.ground == level
    np.testing.assert_allclose(
        d.sample(t).leg_angle, np.interp(t, SCHEDULE.time, SCHEDULE.angle), atol=1e-12
    )
    # stepping the preview advances to its apex; the next schedule counts from there
    hop.step(tl.angle, tl, tl.thrust)
    assert hop.index == 1 and hop.time == tl.apex.time == hop.answer_time
    assert hop.last_thrust == tl.thrust


def test_a_foot_meeting_a_steps_face_on_its_schedule_stumbles():
    # a 0.25 m step just ahead of where the foot comes down over flat ground
    flat = Hopper(ROBOT, SPEED, HEIGHT, 0.2).preview_schedule(SCHEDULE)
    foot = flat.stride.foot_x * L0
    hop = Hopper(
        ROBOT, SPEED, HEIGHT, 0.2, terrain=Terrain(np.array([foot - 0.01]), np.array([0.25]))
    )
    tl = hop.preview_schedule(SCHEDULE)
    assert tl.outcome is Outcome.STUMBLE and tl.touchdown is None
    assert tl.failure.details["step_x"] == pytest.approx(foot - 0.01)
    assert tl.failure.details["step_height"] == 0.25 and tl.failure.details["ground_height"] == 0.0
    d = hop.schedule_descent(SCHEDULE)
    assert d.stumbles and d.deadline == pytest.approx(tl.failure.time, abs=1e-9)


def test_a_push_in_the_descent_keeps_the_schedule_of_the_apex_it_answers():
    # a push 0.1 s after the apex of the stride stepped last re-plans it on its schedule
    hop3 = Hopper(ROBOT, SPEED, HEIGHT, 0.2)
    first = hop3.preview_schedule(SCHEDULE)
    hop3.step(first.angle, first, first.thrust)
    p = hop3.push(0.3, 0.0, time=0.1)
    new = p.timeline
    assert new.ok and new.schedule is SCHEDULE and new.answered == 0.0
    # the same touchdown as the reference: the pushed arc from 0.1 s on, the leg at angle(t)
    vx = SPEED + 0.3

    def gap(t):  # t s after the original apex
        z = HEIGHT - 0.5 * G * t * t
        return z - L0 * math.cos(np.interp(t, SCHEDULE.time, SCHEDULE.angle))

    td = brentq(gap, 0.1, 0.4, xtol=1e-15)
    assert new.touchdown.time == pytest.approx(td, abs=1e-9)
    assert new.angle == pytest.approx(np.interp(td, SCHEDULE.time, SCHEDULE.angle), abs=1e-9)
    assert new.touchdown.x == pytest.approx(SPEED * 0.1 + vx * (td - 0.1), abs=1e-9)
