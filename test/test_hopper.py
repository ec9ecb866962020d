"""slip_ros.model.hopper against independent physics: energy, Newton's law on the samples,
closed-form flight, continuity at the events, the mirror rule's two-stride return."""
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from slip_ros.model.hopper import (FLIGHT, STANCE, Hopper, StrideTimeline, fixed_point_angle)
from slip_ros.model.outcome import Outcome
from slip_ros.model.robot import Robot
from slip_ros.model.stride import stride

ROBOT = Robot()          # the paper's robot: 4 kg, 12000 N/m, 0.275 m, g 9.81, CoF 0.7
M, K, L0, G = ROBOT.mass, ROBOT.stiffness, ROBOT.leg_length, ROBOT.gravity


def energy(s):
    """Total mechanical energy (J) of samples: gravity + kinetic + spring."""
    return M * G * s.z + 0.5 * M * (s.vx ** 2 + s.vz ** 2) + 0.5 * K * (L0 - s.leg_length) ** 2


def state_of(s, i=0):
    return np.array([s.x[i], s.z[i], s.vx[i], s.vz[i], s.leg_angle[i]])


def event_vector(e):
    return np.array([e.x, e.z, e.vx, e.vz, e.leg_angle])


@pytest.fixture(scope="module")
def fixed_angle():
    """Fixed point at 1 m/s, 0.35 m, found here directly on the non-dimensional stride map."""
    v, h = 1.0 / ROBOT.velocity_scale, 0.35 / L0
    return brentq(lambda a: stride(v, h, a, ROBOT.R).apex_speed - v, 0.05, 0.15, xtol=1e-14)


def test_fixed_point_angle(fixed_angle):
    a = fixed_point_angle(ROBOT, 1.0, 0.35)
    assert math.degrees(a) == pytest.approx(6.123, abs=5e-4)
    assert a == pytest.approx(fixed_angle, abs=1e-10)
    # a 1st-order fixed point of the conservative SLIP has a symmetric stance
    tl = Hopper(ROBOT, 1.0, 0.35, a).step(a)
    assert tl.liftoff.leg_angle == pytest.approx(-a, abs=1e-9)
    assert tl.apex.vx == pytest.approx(1.0, abs=1e-9) and tl.apex.z == pytest.approx(0.35, abs=1e-9)
    # negative speed: the mirror image
    assert fixed_point_angle(ROBOT, -1.0, 0.35) == pytest.approx(-a, abs=1e-10)
    with pytest.raises(ValueError, match="no 1st-order fixed point"):
        fixed_point_angle(Robot(stiffness=300.0), 6.0, 0.3)


@pytest.mark.parametrize("angle", [0.02, 0.15, 0.3, -0.1])
def test_energy_and_newton_along_samples(angle):
    tl = Hopper(ROBOT, 1.0, 0.35, angle).step(angle)
    assert tl.ok
    t = np.linspace(tl.t_start, tl.t_end, 4001)
    s = tl.sample(t)
    e0 = M * G * 0.35 + 0.5 * M * 1.0 ** 2
    assert np.max(np.abs(energy(s) - e0)) < 1e-8 * e0
    # Newton: m*a = ground force + gravity (central differences, inside each phase)
    dt = 1e-6
    for tc in np.linspace(tl.touchdown.time + 1e-4, tl.liftoff.time - 1e-4, 7):
        a, b = tl.sample([tc - dt, tc + dt]), tl.sample([tc])
        ax, az = (a.vx[1] - a.vx[0]) / (2 * dt), (a.vz[1] - a.vz[0]) / (2 * dt)
        assert M * ax == pytest.approx(b.ground_force_x[0], rel=1e-5, abs=1e-6)
        assert M * az == pytest.approx(b.ground_force_z[0] - M * G, rel=1e-5, abs=1e-6)
        # the massless leg: ground force along the leg, magnitude = spring force k (l0 - l)
        assert b.spring_force[0] == pytest.approx(K * (L0 - b.leg_length[0]), rel=1e-9)
        assert math.hypot(b.ground_force_x[0], b.ground_force_z[0]) == pytest.approx(b.spring_force[0], rel=1e-9)
        assert b.ground_force_x[0] / b.ground_force_z[0] == pytest.approx(-math.tan(b.leg_angle[0]), rel=1e-9)
        # rates are derivatives of the leg length and angle
        assert b.leg_rate[0] == pytest.approx((a.leg_length[1] - a.leg_length[0]) / (2 * dt), rel=1e-5, abs=1e-8)
        assert b.leg_angle_rate[0] == pytest.approx((a.leg_angle[1] - a.leg_angle[0]) / (2 * dt), rel=1e-5, abs=1e-8)
    assert np.all(s.phase[s.t < tl.touchdown.time] == FLIGHT)
    assert np.all(s.phase[(s.t > tl.touchdown.time) & (s.t < tl.liftoff.time)] == STANCE)
    flight = s.phase == FLIGHT
    assert np.all(s.leg_length[flight] == L0) and np.all(s.ground_force_z[flight] == 0)
    assert np.all(s.spring_force[~flight] > 0)


def test_flight_closed_form_and_events():
    angle = 0.2
    tl = Hopper(ROBOT, 1.2, 0.33, angle).step(angle)
    t_td = math.sqrt(2 * (0.33 - L0 * math.cos(angle)) / G)
    assert tl.touchdown.time == pytest.approx(t_td, rel=1e-12)
    t = np.linspace(0, t_td, 50)
    s = tl.sample(t)
    assert np.allclose(s.z, 0.33 - 0.5 * G * t ** 2, atol=1e-12)
    assert np.allclose(s.x, 1.2 * t, atol=1e-12) and np.all(s.leg_angle == angle)
    # after liftoff: ballistic up to an apex with vz = 0, leg holding the liftoff angle
    lo, ap = tl.liftoff, tl.apex
    assert ap.time - lo.time == pytest.approx(lo.vz / G, rel=1e-10)
    assert ap.z == pytest.approx(lo.z + lo.vz ** 2 / (2 * G), rel=1e-10)
    assert ap.vx == pytest.approx(lo.vx, rel=1e-12) and ap.vz == 0.0
    # the event records are the samples at the event times
    for e in (tl.start, tl.touchdown, tl.liftoff, tl.apex):
        assert np.allclose(state_of(tl.sample([e.time])), event_vector(e), rtol=0, atol=1e-9), e.kind
    assert tl.touchdown.z == pytest.approx(L0 * math.cos(angle), rel=1e-12)
    assert lo.z == pytest.approx(L0 * math.cos(lo.leg_angle), rel=1e-9)


def test_continuity_at_touchdown_and_liftoff():
    tl = Hopper(ROBOT, 1.0, 0.35, 0.15).step(0.15)
    for e in (tl.touchdown, tl.liftoff):
        eps = 1e-7
        s = tl.sample([e.time - eps, e.time + eps])
        jump = np.abs(state_of(s, 1) - state_of(s, 0))
        assert np.all(jump[:2] < 1e-6) and np.all(jump[2:4] < 1e-4), (e.kind, jump)
        assert abs(s.leg_length[1] - s.leg_length[0]) < 1e-6
        assert np.all(np.abs(s.ground_force_z) < 1e-2) and np.all(np.abs(s.spring_force) < 1e-2)
        assert set(s.phase) == {FLIGHT, STANCE}


def test_steps_chain_and_mirror_returns_in_two_strides():
    h = Hopper(ROBOT, 1.0, 0.35, 0.15, time=2.0)
    assert h.fallback_angle("mirror") == 0.15 and h.fallback_angle("hold") == 0.15
    a = h.step(0.15)
    assert a.t_start == 2.0 and a.x_start == 0.0
    assert h.fallback_angle("mirror") == pytest.approx(-a.liftoff.leg_angle)
    assert h.fallback_angle("hold") == 0.15
    b = h.step(h.fallback_angle("mirror"))
    assert b.t_start == a.t_end and b.x_start == a.apex.x
    assert np.allclose(event_vector(b.start)[:4], event_vector(a.apex)[:4])
    # time reversibility: the mirror rule returns to the start apex after two strides
    assert b.apex.vx == pytest.approx(1.0, abs=1e-8) and b.apex.z == pytest.approx(0.35, abs=1e-8)
    assert a.apex.vx != pytest.approx(1.0, abs=1e-3)        # ... but not after one
    assert (h.index, h.time, h.x) == (2, b.t_end, b.apex.x)
    h.reset()
    assert (h.index, h.time, h.x, h.speed, h.height) == (0, 2.0, 0.0, 1.0, 0.35)
    with pytest.raises(ValueError, match="fallback"):
        h.fallback_angle("fixed")


def test_slip_reports_where():
    h = Hopper(ROBOT, 1.0, 0.35, 0.6)
    tl = h.step(0.6)
    assert tl.outcome is Outcome.SLIP and tl.apex is None and tl.liftoff is None
    f = tl.failure
    assert f.phase == "stance" and f.details["friction_ratio"] > ROBOT.cof == f.details["cof"]
    assert tl.t_end == f.time and tl.touchdown.time < f.time
    s = tl.sample([f.time])
    # at the failure the ground force sits on the friction cone
    assert abs(s.ground_force_x[0]) / s.ground_force_z[0] == pytest.approx(ROBOT.cof, rel=1e-6)
    assert (s.x[0], s.z[0]) == pytest.approx((f.x, f.z), abs=1e-9)
    with pytest.raises(ValueError, match="sample times"):
        tl.sample([f.time + 0.01])
    with pytest.raises(RuntimeError, match="slip"):
        h.step(0.1)
    h.reset()
    assert h.step(0.1).ok


def test_stumble_and_fall():
    tl = Hopper(ROBOT, 1.0, 0.25, 0.1).step(0.1)
    assert tl.outcome is Outcome.STUMBLE and tl.touchdown is None and tl.t_end == tl.t_start
    assert tl.failure.details["apex_height"] == 0.25
    assert tl.failure.details["leg_reach"] == pytest.approx(L0 * math.cos(0.1))
    assert "stumble" in tl.failure.describe()
    fall = Hopper(ROBOT, 1.0, 0.35, 1.3).step(1.3)
    assert fall.outcome is Outcome.FALL and fall.failure.z == pytest.approx(0.0, abs=1e-9)
    assert fall.sample([fall.t_end]).z[0] == pytest.approx(0.0, abs=1e-9)


def test_bad_inputs():
    with pytest.raises(ValueError, match="touchdown angle"):
        Hopper(ROBOT, 1.0, 0.35, 2.0)
    with pytest.raises(ValueError, match="height"):
        Hopper(ROBOT, 1.0, -0.1, 0.1)
    h = Hopper(ROBOT, 1.0, 0.35, 0.1)
    with pytest.raises(ValueError, match="touchdown angle"):
        h.step(float("nan"))
    assert isinstance(h.preview(0.1), StrideTimeline) and h.index == 0


def test_descent_matches_the_stride_before_touchdown():
    h = Hopper(ROBOT, 1.0, 0.35, 0.2)
    h.step(0.2)
    d, tl = h.descent(0.12), h.preview(0.12)
    assert d.touchdown_time == pytest.approx(tl.touchdown.time, rel=1e-12) and not d.stumbles
    t = np.linspace(d.t_start, d.touchdown_time, 30)[:-1]     # at touchdown itself: stance
    a, b = d.sample(t), tl.sample(t)
    for field in a._fields:
        assert np.allclose(getattr(a, field), getattr(b, field), rtol=0, atol=1e-12), field
    low = Hopper(ROBOT, 1.0, 0.25, 0.1).descent(0.1)
    assert low.stumbles and low.touchdown_time == low.t_start
    assert low.t_end - low.t_start == pytest.approx(math.sqrt(2 * 0.25 / G))
    assert low.sample([low.t_end]).z[0] == pytest.approx(0.0, abs=1e-12)
