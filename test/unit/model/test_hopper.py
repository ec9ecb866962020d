"""slip_ros.model.hopper against independent physics: energy, Newton's law on the samples,
closed-form flight, continuity at the events, the mirror rule's two-stride return."""

import math

import numpy as np
import pytest
from support.reference import world_stride
from support.robot import ROBOT, fixed_point

from slip_ros.model.hopper import FLIGHT, STANCE, Hopper, StrideTimeline, fixed_point_angle
from slip_ros.model.outcome import Outcome
from slip_ros.model.robot import Robot
from slip_ros.model.terrain import Terrain

M, K, L0, G = ROBOT.mass, ROBOT.stiffness, ROBOT.leg_length, ROBOT.gravity


def energy(s):
    """Total mechanical energy (J) of samples: gravity + kinetic + spring."""
    return M * G * s.z + 0.5 * M * (s.vx**2 + s.vz**2) + 0.5 * K * (L0 - s.leg_length) ** 2


def state_of(s, i=0):
    return np.array([s.x[i], s.z[i], s.vx[i], s.vz[i], s.leg_angle[i]])


def event_vector(e):
    return np.array([e.x, e.z, e.vx, e.vz, e.leg_angle])


@pytest.fixture(scope="module")
def fixed_angle():
    """Fixed point at 1 m/s, 0.35 m, found directly on the non-dimensional stride map."""
    return fixed_point(1.0, 0.35)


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
    e0 = M * G * 0.35 + 0.5 * M * 1.0**2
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
        assert math.hypot(b.ground_force_x[0], b.ground_force_z[0]) == pytest.approx(
            b.spring_force[0], rel=1e-9
        )
        assert b.ground_force_x[0] / b.ground_force_z[0] == pytest.approx(
            -math.tan(b.leg_angle[0]), rel=1e-9
        )
        # rates are derivatives of the leg length and angle
        assert b.leg_rate[0] == pytest.approx(
            (a.leg_length[1] - a.leg_length[0]) / (2 * dt), rel=1e-5, abs=1e-8
        )
        assert b.leg_angle_rate[0] == pytest.approx(
            (a.leg_angle[1] - a.leg_angle[0]) / (2 * dt), rel=1e-5, abs=1e-8
        )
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
    assert np.allclose(s.z, 0.33 - 0.5 * G * t**2, atol=1e-12)
    assert np.allclose(s.x, 1.2 * t, atol=1e-12) and np.all(s.leg_angle == angle)
    # after liftoff: ballistic up to an apex with vz = 0, leg holding the liftoff angle
    lo, ap = tl.liftoff, tl.apex
    assert ap.time - lo.time == pytest.approx(lo.vz / G, rel=1e-10)
    assert ap.z == pytest.approx(lo.z + lo.vz**2 / (2 * G), rel=1e-10)
    assert ap.vx == pytest.approx(lo.vx, rel=1e-12) and ap.vz == 0.0
    # the event records are the samples at the event times
    for e in (tl.start, tl.touchdown, tl.liftoff, tl.apex):
        assert np.allclose(state_of(tl.sample([e.time])), event_vector(e), rtol=0, atol=1e-9), (
            e.kind
        )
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
    assert a.apex.vx != pytest.approx(1.0, abs=1e-3)  # ... but not after one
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
    t = np.linspace(d.t_start, d.touchdown_time, 30)[:-1]  # at touchdown itself: stance
    a, b = d.sample(t), tl.sample(t)
    for field in a._fields:
        assert np.allclose(getattr(a, field), getattr(b, field), rtol=0, atol=1e-12), field
    low = Hopper(ROBOT, 1.0, 0.25, 0.1).descent(0.1)
    assert low.stumbles and low.touchdown_time == low.t_start
    assert low.t_end - low.t_start == pytest.approx(math.sqrt(2 * 0.25 / G))
    assert low.sample([low.t_end]).z[0] == pytest.approx(0.0, abs=1e-12)


# --- terrain and pushes ------------------------------------------------------------------


def test_terrain_strides_and_pushes_as_model_simulate():
    """Steps up and down and three pushes (descending flight, stance -> at liftoff, rising
    flight): the hopper's apexes, grounds and positions are model.simulate's, stride by
    stride, under the mirror rule."""
    import math as _m

    from slip_ros.model.simulate import simulate_si

    g0 = fixed_point_angle(ROBOT, 1.0, 0.35)
    terrain = Terrain.steps([[0.6, 0.02], [1.2, -0.01], [2.0, 0.015]])
    pushes = [(1.0, 0.1, 0.0), (1.75, -0.05, 0.3), (2.35, 0.0, -0.2)]
    from slip_ros.planning.policies import mirror_policy

    mirror = mirror_policy(_m.radians(_m.degrees(g0)))
    rows = simulate_si(ROBOT, 1.0, 0.35, _m.degrees(g0), mirror, 12, terrain=terrain, pushes=pushes)
    h = Hopper(ROBOT, 1.0, 0.35, g0, terrain=terrain)
    pending, wheres = list(pushes), []
    for row in rows:
        tl = h.step(h.mirror_angle())
        while pending and pending[0][0] < tl.t_end:
            t, dvx, dvz = pending.pop(0)
            p = h.push(dvx, dvz, t)
            wheres.append(p.where)
            tl = p.timeline
        assert tl.ok and row["outcome"] == "ok"
        assert tl.ground == pytest.approx(row["ground_height"], abs=1e-15)
        assert (tl.apex.vx, tl.apex.z, tl.apex.x, tl.apex.time) == pytest.approx(
            (
                row["apex_speed"],
                row["apex_height"],
                row["apex_x"],
                row["start_time"] + row["flight_time"] + row["stance_time"],
            ),
            abs=1e-10,
        )
    assert wheres == ["flight", "flight", "at liftoff"] and not pending
    assert {round(r["ground_height"], 12) for r in rows} == {0.0, 0.02, -0.01, 0.015}


@pytest.mark.parametrize("ground", [0.03, -0.04])
def test_stance_on_a_step_against_a_world_frame_integration(ground):
    """A step at x = 0.1 m: the stance (foot pinned at (foot x, ground)) against solve_ivp
    in the world frame from the closed-form touchdown; the foot is on the ground in
    stance; energy m g z + m v^2/2 + k (l0 - l)^2/2 (datum z = 0) constant."""
    angle = 0.12
    h = Hopper(ROBOT, 1.0, 0.35, angle, terrain=Terrain.steps([[0.1, ground]]))
    tl = h.step(angle)
    assert tl.ok and tl.ground == ground
    t_td = math.sqrt(2 * (0.35 - L0 * math.cos(angle) - ground) / G)
    assert tl.touchdown.time == pytest.approx(t_td, rel=1e-12)
    assert tl.touchdown.z == pytest.approx(ground + L0 * math.cos(angle), abs=1e-12)
    foot_x = t_td * 1.0 + L0 * math.sin(angle)
    assert foot_x > 0.1  # on the step
    ref = world_stride(1.0, 0.35, angle, ground, k_over_m=K / M, leg_length=L0, gravity=G)
    ts = np.linspace(tl.touchdown.time, tl.liftoff.time, 40)
    assert ref.t_liftoff == pytest.approx(tl.liftoff.time, abs=1e-9)
    s = tl.sample(ts)
    ref = ref.state(ts)
    assert np.allclose(s.x, ref[0], atol=1e-9) and np.allclose(s.z, ref[1], atol=1e-9)
    assert np.allclose(s.vx, ref[2], atol=1e-8) and np.allclose(s.vz, ref[3], atol=1e-8)
    foot_z = s.z - s.leg_length * np.cos(s.leg_angle)
    assert np.allclose(foot_z, ground, atol=1e-12)
    e0 = M * G * 0.35 + 0.5 * M
    samples = tl.sample(np.linspace(tl.t_start, tl.t_end, 500))
    assert np.max(np.abs(energy(samples) - e0)) < 1e-8 * e0
    assert M * G * tl.apex.z + 0.5 * M * tl.apex.vx**2 == pytest.approx(e0, rel=1e-10)


def test_a_step_face_is_a_stumble_where_the_foot_meets_it():
    """A 0.2 m wall the descending foot reaches: a stumble at the instant a brute-force scan
    of the foot path finds the foot at the wall's x below its top; the failure names the
    step's x and height."""
    angle, wall = 0.12, 0.09
    h = Hopper(ROBOT, 1.0, 0.35, angle, terrain=Terrain.steps([[wall, 0.2]]))
    tl = h.step(angle)
    f = tl.failure
    assert tl.outcome is Outcome.STUMBLE and tl.touchdown is None and f.phase == "flight"
    assert (f.details["step_x"], f.details["step_height"], f.details["ground_height"]) == (
        wall,
        0.2,
        0.0,
    )
    t = np.linspace(0, 0.2, 2_000_001)
    foot_x, foot_z = 1.0 * t + L0 * math.sin(angle), 0.35 - 0.5 * G * t**2 - L0 * math.cos(angle)
    hit = t[np.argmax(foot_x >= wall)]
    assert foot_z[np.argmax(foot_x >= wall)] < 0.2 and foot_z[np.argmax(foot_x >= wall)] > 0
    assert f.time == pytest.approx(hit, abs=2e-7) and tl.t_end == f.time
    assert (f.x, f.z) == pytest.approx((hit, 0.35 - 0.5 * G * hit**2), abs=1e-6)
    assert "step_x=0.09" in f.describe()
    assert h.descent(angle).stumbles and h.failure is f
    # the foot beyond the wall already at the apex: a stumble at the apex, with the ground
    low = Hopper(ROBOT, 1.0, 0.35, angle, terrain=Terrain.steps([[0.0, 0.2]])).step(angle)
    assert low.failure.time == 0.0 and low.failure.details["ground_height"] == 0.2
    assert "step_x" not in low.failure.details


def _energy(m, vx, vz, z):
    return M * G * z + 0.5 * M * (vx * vx + vz * vz)


@pytest.mark.parametrize("phase", ["descent", "stance", "rise"])
def test_a_push_changes_the_energy_by_half_m_dv(phase):
    """Pushes (dvx, dvz) = (0.15, 0.2) m/s in each phase of a fixed-point stride: the next
    apex's energy minus the start's is m/2 (|v + dv|^2 - |v|^2), v the velocity at the
    push computed here in closed form (ballistic from the apex, or from the liftoff);
    the state is continuous in position and jumps by dv in velocity."""
    g0 = fixed_point_angle(ROBOT, 1.0, 0.35)
    h = Hopper(ROBOT, 1.0, 0.35, g0)
    tl = h.step(g0)
    td, lo = tl.touchdown, tl.liftoff
    t = {"descent": 0.01, "stance": 0.5 * (td.time + lo.time), "rise": lo.time + 0.03}[phase]
    p = h.push(0.15, 0.2, t)
    if phase == "descent":
        t_act, vx, vz = t, 1.0, -G * t
    else:
        t_act = lo.time if phase == "stance" else t
        vx, vz = lo.vx, lo.vz - G * (t_act - lo.time)
    assert p.time == pytest.approx(t_act, abs=1e-12) and p.requested == t
    assert p.where == ("at liftoff" if phase == "stance" else "flight")
    expected = 0.5 * M * ((vx + 0.15) ** 2 + (vz + 0.2) ** 2 - vx**2 - vz**2)
    assert p.energy_change == pytest.approx(expected, abs=1e-9)
    new = p.timeline
    a = new.apex
    e0 = _energy(M, 1.0, 0.0, 0.35)
    assert _energy(M, a.vx, 0.0, a.z) - e0 == pytest.approx(expected, abs=1e-8)
    assert (h.time, h.speed, h.height) == (a.time, a.vx, a.z) and new.pushes[-1].time == p.time
    before, after = tl.sample([t_act - 1e-9]), new.sample([t_act + 1e-9])
    assert (after.x[0], after.z[0]) == pytest.approx((before.x[0], before.z[0]), abs=1e-7)
    assert (after.vx[0] - before.vx[0], after.vz[0] - before.vz[0]) == pytest.approx(
        (0.15, 0.2), abs=1e-6
    )
    if phase == "descent":
        # pushed up: the apex ahead
        assert new.live_from == t and new.angle == g0 and new.t_start > t
        with pytest.raises(ValueError, match="sample times"):
            new.sample([t - 0.01])
    # the stride after runs from the new apex
    assert h.step(h.mirror_angle()).ok


def test_a_push_that_leaves_the_body_falling_after_liftoff():
    """dvz = -2 m/s just after liftoff: the next apex is the new arc's, in the past; the
    next stride is live from the push, its descent passes through the pushed state."""
    g0 = fixed_point_angle(ROBOT, 1.0, 0.35)
    h = Hopper(ROBOT, 1.0, 0.35, g0)
    lo = h.step(g0).liftoff
    t = lo.time + 0.001
    p = h.push(0.0, -2.0, t)
    assert p.timeline.apex.time < t and h.live_from == t
    vz = lo.vz - G * 0.001 - 2.0
    assert h.height == pytest.approx(p.z + vz * vz / (2 * G), abs=1e-12)
    nxt = h.preview(-0.3)
    assert nxt.live_from == t and nxt.t_start < t
    s = nxt.sample([t])
    assert (s.x[0], s.z[0], s.vz[0]) == pytest.approx((p.x, p.z, vz), abs=1e-9)
    # a vertical leg would be below the ground at the push (the body 1 mm above the liftoff): a
    # stumble there
    assert p.z - L0 < 0 < p.z - L0 * math.cos(0.3)
    stuck = h.preview(0.0)
    assert stuck.outcome is Outcome.STUMBLE and stuck.failure.time == t
    assert "push" in stuck.failure.details["reason"]


def test_push_refusals_and_a_push_before_a_fault():
    g0 = fixed_point_angle(ROBOT, 1.0, 0.35)
    h = Hopper(ROBOT, 1.0, 0.35, g0)
    for bad in (math.nan, math.inf):
        with pytest.raises(ValueError, match="dvx must be a finite"):
            h.push(bad, 0.0)
    tl = h.step(g0)
    with pytest.raises(ValueError, match="before the hopper's state"):
        h.push(0.1, 0.0, -1.0)
    with pytest.raises(ValueError, match="after the touchdown"):
        h.push(0.1, 0.0, tl.t_end + 0.2, angle=g0)
    assert h.time == tl.t_end and h.current is tl  # nothing changed
    # a push at the apex the hopper is at moves it: the next stride carries the push
    p = h.push(0.0, 0.3)
    assert p.timeline is None and h.height == pytest.approx(0.35 + 0.3**2 / (2 * G), abs=1e-12)
    nxt = h.step(g0)
    assert nxt.pushes == (p,) and nxt.live_from == tl.t_end < nxt.t_start
    slip = Hopper(ROBOT, 1.0, 0.35, 0.6)
    s = slip.step(0.6)
    with pytest.raises(ValueError, match="fails in stance"):
        slip.push(0.1, 0.0, 0.5 * (s.touchdown.time + s.t_end))
    # a push in the descending flight before a wall's face: the stride now lands on top of it
    wall = Hopper(ROBOT, 1.0, 0.35, 0.12, terrain=Terrain.steps([[0.09, 0.07]]))
    fail = wall.step(0.12)
    assert fail.outcome is Outcome.STUMBLE and fail.failure.details["step_height"] == 0.07
    p = wall.push(0.0, 1.0, 0.01)
    assert p.timeline.ok and p.timeline.ground == 0.07 and wall.failure is None
    assert wall.time == p.timeline.apex.time


def test_an_actuated_angle_beyond_the_horizontal_is_a_stumble():
    h = Hopper(ROBOT, 1.0, 0.35, 0.1)
    with pytest.raises(ValueError, match="touchdown angle"):
        h.preview(1.6)
    tl = h.preview(1.6, actuated=True)
    assert tl.outcome is Outcome.STUMBLE and tl.failure.time == 0.0
    assert "horizontal" in tl.failure.details["reason"]
    assert h.descent(-1.6, actuated=True).stumbles
    assert h.step(1.6, tl).failure is tl.failure


def test_descent_on_terrain_matches_the_stride_and_flat_is_unchanged():
    terrain = Terrain.steps([[0.1, 0.03]])
    h = Hopper(ROBOT, 1.0, 0.35, 0.12, terrain=terrain)
    d, tl = h.descent(0.12), h.preview(0.12)
    assert d.ground == 0.03 and d.touchdown_time == pytest.approx(tl.touchdown.time, rel=1e-12)
    t = np.linspace(d.t_start, d.touchdown_time, 20)[:-1]
    assert np.allclose(d.sample(t).z, tl.sample(t).z, atol=1e-12)
    wall = Hopper(ROBOT, 1.0, 0.35, 0.12, terrain=Terrain.steps([[0.09, 0.2]]))
    dw, tw = wall.descent(0.12), wall.preview(0.12)
    assert dw.stumbles and dw.t_end == dw.deadline == pytest.approx(tw.failure.time, rel=1e-12)
    # a flat Terrain gives the flat strides bit for bit
    flat = Hopper(ROBOT, 1.0, 0.35, 0.12, terrain=Terrain.flat()).step(0.12)
    plain = Hopper(ROBOT, 1.0, 0.35, 0.12).step(0.12)
    assert (flat.apex.vx, flat.apex.z, flat.liftoff.time) == (
        plain.apex.vx,
        plain.apex.z,
        plain.liftoff.time,
    )
