"""The deadbeat policy's schedule (planning.policies.deadbeat) checked against an
independent world-frame solve_ivp stride with thrust (support.reference): every design
level's scheduled stride returns to the nominal apex above the new ground; the schedule's
first contact with each level is the designed one; the thrust limit and the friction cone
hold at every design point and the design range ends where the thrust limit binds; the
SI schedule, model.simulate's in-flight hook (steps up and down, a push) and the CLI."""

import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq, fsolve
from support.reference import world_stride
from support.robot import ROBOT

from slip_ros.cli import main as cli_main
from slip_ros.model.outcome import Outcome
from slip_ros.model.push import push_arc
from slip_ros.model.simulate import iter_placed_strides
from slip_ros.model.stride import stride
from slip_ros.model.terrain import Terrain
from slip_ros.planning.policies import (
    DEADBEAT_HEIGHT,
    DEADBEAT_SPEED,
    Reference,
    batch_policy,
    scalar_policy,
    schedule_touchdown,
    touchdown_si,
)

R, COF, U_MAX = ROBOT.R, ROBOT.cof, ROBOT.max_thrust


def _reference(**kw):
    base = dict(
        angle=0.0,
        deadbeat_speed=DEADBEAT_SPEED,
        deadbeat_height=DEADBEAT_HEIGHT,
        R=R,
        cof=COF,
        max_thrust=U_MAX,
    )
    base.update(kw)
    return Reference(**base)


@pytest.fixture(scope="module")
def policy():
    return batch_policy("deadbeat", _reference())


@pytest.fixture(scope="module")
def nominal(policy):
    """(design, the design levels, (t, angle, thrust) of the nominal schedule's knots there)."""
    d = policy.design
    levels = d.design_levels()
    s = policy.schedule([d.speed])
    # the knots are in time order, the highest level first
    t, a, u = s.time[0][::-1], s.angle[0][::-1], s.thrust[0][::-1]
    sel = np.isin(d.levels, levels)
    return d, levels, (t[sel], a[sel], u[sel])


def _flat(levels):
    return lambda i, fx: np.asarray(levels)[i]


def test_each_design_level_returns_to_the_nominal_apex_on_the_reference(policy, nominal):
    """The scheduled stride of every design level, the leg at the schedule's angle where its
    foot meets that level and the thrust the schedule gives there, re-run on the
    world-frame solve_ivp stride: the next apex is (v*, y*) above the new ground to 1e-6."""
    d, levels, _ = nominal
    n = levels.size
    s = policy.schedule(np.full(n, d.speed))
    td = schedule_touchdown(s, _flat(levels), levels, np.zeros(n), d.height, d.speed)
    assert np.all(td.outcome == 0)
    assert levels.min() < -0.6 and levels.max() > 0.6  # the +-30 % l0 changes, and more
    worst = 0.0
    for i, level in enumerate(levels):
        ref = world_stride(
            d.speed, d.height, float(td.angle[i]), float(level), k_over_m=R, thrust=td.thrust[i]
        )
        worst = max(worst, abs(ref.apex_speed - d.speed), abs(ref.apex_height - level - d.height))
    assert worst < 1e-6, worst


def test_the_first_contact_at_each_level_is_the_designed_one(policy, nominal):
    """The nominal foot height y* - t^2/2 - cos(gamma(t)), gamma the schedule linear between
    its knots (np.interp here), falls strictly from the apex to past the last knot: each
    level is met once, at its knot's time, and the contact search finds that time."""
    d, levels, (tk, ak, uk) = nominal
    s = policy.schedule([d.speed])
    T, A = s.time[0], s.angle[0]
    t = np.linspace(0.0, T[-1] + 0.5, 400_001)
    foot = d.height - 0.5 * t * t - np.cos(np.interp(t, T, A))
    assert np.all(np.diff(foot) < 0)
    np.testing.assert_allclose(d.height - 0.5 * tk**2 - np.cos(ak), levels, atol=1e-12)
    for j in range(0, levels.size, 7):
        first = t[np.argmax(foot <= levels[j])]
        assert abs(first - tk[j]) < 2 * (t[1] - t[0])
    td = schedule_touchdown(
        policy.schedule(np.full(levels.size, d.speed)),
        _flat(levels),
        levels,
        np.zeros(levels.size),
        d.height,
        d.speed,
    )
    np.testing.assert_allclose(td.time, tk, atol=1e-9)
    np.testing.assert_allclose(td.angle, ak, atol=1e-9)
    np.testing.assert_allclose(td.thrust, uk, atol=1e-9)
    assert policy.design.nominal_schedule().falling(d.height)[0]


def _free_thrust(v, y, level, angle):
    """The deadbeat (angle, thrust) of a level change on the scalar map, no thrust limit
    (fsolve on both targets, started from ``angle``)."""

    def miss(x):
        s = stride(v, y - level, x[0], R, math.inf, x[1])
        return [s.apex_speed - v, s.apex_height - y]

    x = fsolve(miss, [angle, 0.0], xtol=1e-13)
    assert max(abs(e) for e in miss(x)) < 1e-9
    return x


def test_thrust_limit_and_friction_hold_and_the_range_ends_at_the_thrust(nominal):
    d, levels, (_, ak, uk) = nominal
    assert np.all(np.abs(uk) <= U_MAX + 1e-12)
    for i in range(0, levels.size, 5):
        s = stride(d.speed, d.height - levels[i], float(ak[i]), R, COF, float(uk[i]))
        assert s.outcome is Outcome.OK and s.friction_ratio <= COF
    # both ends are the actuator's: the free deadbeat thrust just inside is within the limit,
    # just outside beyond it (the scalar map, its own root finder)
    assert d.reason(d.low) == "thrust" and d.reason(d.high) == "thrust"
    for end, sign in ((d.low[0], -1.0), (d.high[0], 1.0)):
        _, u_in = _free_thrust(d.speed, d.height, end - sign * 0.01, d.angle0)
        _, u_out = _free_thrust(d.speed, d.height, end + sign * 0.01, d.angle0)
        assert abs(u_in) < U_MAX < abs(u_out)
        assert abs(uk[levels == end][0]) == pytest.approx(U_MAX, abs=1e-6)


def test_a_faster_apex_is_slowed_back_and_a_higher_one_is_a_lower_ground(policy):
    """The speed rows: from an apex 0.1 sqrt(g l0) fast the stride returns to v* (thrust held
    within the limit); from an apex 0.2 l0 higher the stride is the nominal's over a
    ground 0.2 l0 lower (the schedule needs no height)."""
    d = policy.design
    for dv, dy, ground in ((0.1, 0.0, 0.0), (0.0, 0.2, 0.0), (-0.05, 0.1, 0.3)):
        v, y = d.speed + dv, d.height + dy
        td = schedule_touchdown(policy.schedule([v]), _flat([ground]), [ground], [0.0], y, v)
        assert td.outcome[0] == 0 and abs(td.thrust[0]) <= U_MAX
        ref = world_stride(v, y, float(td.angle[0]), ground, k_over_m=R, thrust=td.thrust[0])
        assert abs(ref.apex_speed - d.speed) < 1e-3, dv
        assert abs(ref.apex_height - ground - d.height) < 1e-3, dy


def test_the_si_schedule_is_the_same_schedule(policy):
    d = policy.design
    robot = ROBOT
    sched = policy.schedule_si(robot, d.speed * robot.velocity_scale)
    assert sched.time[0] == 0.0 and np.all(np.diff(sched.time) > 0)
    assert sched.time.shape == sched.angle.shape == sched.rest_length.shape
    s = policy.schedule([d.speed])
    j = 10
    a, rest = sched.sample(s.time[0, j] * robot.time_scale)
    assert a == pytest.approx(s.angle[0, j], abs=1e-12)
    assert rest == pytest.approx(robot.leg_length * (1 + s.thrust[0, j]), abs=1e-12)
    # where it meets a step 0.05 m down, in SI, against the non-dimensional contact
    step = Terrain(np.array([0.1]), np.array([-0.05]))
    vx = d.speed * robot.velocity_scale
    t, angle, rest, ground = touchdown_si(robot, sched, 0.0, d.height * robot.leg_length, vx, step)
    assert ground == -0.05
    l0 = robot.leg_length
    assert abs(d.height * l0 - 0.5 * robot.gravity * t * t - l0 * math.cos(angle) - ground) < 1e-9
    assert rest == pytest.approx(l0 * (1 + np.interp(t / robot.time_scale, s.time[0], s.thrust[0])))
    with pytest.raises(ValueError, match="outside the design's speeds"):
        policy.schedule_si(robot, 20.0)


def _step_terrain(edges, heights):
    return Terrain(np.asarray(edges, float), np.asarray(heights, float))


def test_simulate_on_steps_up_and_down_returns_to_the_nominal_apex(policy):
    """model.simulate with the scalar form over steps placed between footfalls, each a level
    change on the design grid (+0.3, -0.5, +0.7, -0.45 l0): every stride lands on its new
    level and its next apex is the nominal above it, to 1e-9 on the scalar map."""
    d = policy.design
    scalar = scalar_policy("deadbeat", _reference())
    levels = [0.3, -0.2, 0.5, 0.05]
    edges, heights, out = [], [], None
    for k in range(len(levels) + 1):  # each step 0.3 l0 ahead of the apex before it
        terrain = _step_terrain(edges, heights) if edges else None
        out = list(
            iter_placed_strides(d.speed, d.height, 0.0, R, scalar, k + 1, COF, 0.0, U_MAX, terrain)
        )
        if k < len(levels):
            x_apex = out[-1][1] + out[-1][0].apex_x
            edges.append(x_apex + 0.3)
            heights.append(levels[k])
    grounds = [0.0, *levels]
    for (s, _, _), g in zip(out, grounds, strict=True):
        assert s.ok and s.ground == g
        assert abs(s.apex_speed - d.speed) < 1e-9
        assert abs(s.apex_height - g - d.height) < 1e-9
    assert any(s.thrust > 0.02 for s, _, _ in out) and any(s.thrust < -0.02 for s, _, _ in out)


def test_a_push_keeps_the_schedule_on_the_clock_of_its_apex(policy):
    """A push in the descending flight (up and forward): the leg goes on with the schedule of
    the apex it answers, so the touchdown is where the pushed body's foot, with the angle
    of that schedule at that time (np.interp), meets the ground."""
    d = policy.design
    scalar = scalar_policy("deadbeat", _reference())
    tp, dvx, dvz = 0.3, 0.1, 0.4  # sqrt(l0/g), sqrt(g l0)
    strides = list(
        iter_placed_strides(
            d.speed, d.height, 0.0, R, scalar, 1, COF, 0.0, U_MAX, None, [(tp, dvx, dvz)]
        )
    )
    s = strides[0][0]
    assert s.ok and s.push is not None
    sched = policy.schedule([d.speed])
    T, A = sched.time[0], sched.angle[0]
    zp, vz = d.height - 0.5 * tp * tp, -tp + dvz

    def foot(t):  # the pushed body's foot height at schedule time t
        return zp + vz * (t - tp) - 0.5 * (t - tp) ** 2 - math.cos(np.interp(t, T, A))

    t_c = brentq(foot, tp + 1e-6, 5.0, xtol=1e-14)
    assert abs(s.touchdown_angle - np.interp(t_c, T, A)) < 1e-9
    assert abs(s.thrust - np.interp(t_c, T, sched.thrust[0])) < 1e-9
    _, ya, va, _ = push_arc(d.speed * tp, zp, d.speed, -tp, dvx, dvz)
    assert s.start_speed == pytest.approx(va) and s.start_height == pytest.approx(ya)


def test_deadbeat_refuses_an_own_thrust_and_a_reference_without_a_robot():
    scalar = scalar_policy("deadbeat", _reference())
    with pytest.raises(ValueError, match="chooses its own thrust"):
        list(iter_placed_strides(1.2, 2.5, 0.0, R, scalar, 2, COF, 0.01, U_MAX))
    with pytest.raises(ValueError, match="needs a finite R"):
        batch_policy("deadbeat", Reference(angle=0.0, deadbeat_speed=1.2, deadbeat_height=2.5))


def test_simulate_cli_runs_to_the_nominal_apex(capsys):
    """`slip-ros simulate --policy deadbeat` from the paper's start apex (1 m/s, 0.35 m):
    a few strides with the thrust at its limit, then the nominal apex every stride."""
    code = cli_main(["simulate", "--policy", "deadbeat", "--strides", "8", "--json"])
    out = capsys.readouterr()
    assert code == 0, out.err
    rows = json.loads(out.out)["strides"]
    vs, l0 = ROBOT.velocity_scale, ROBOT.leg_length
    assert all(r["outcome"] == "ok" and abs(r["thrust"]) <= U_MAX for r in rows)
    assert abs(rows[0]["thrust"]) == pytest.approx(U_MAX)
    for r in rows[-3:]:
        assert abs(r["apex_speed"] - DEADBEAT_SPEED * vs) < 1e-6
        assert abs(r["apex_height"] - DEADBEAT_HEIGHT * l0) < 1e-6


@pytest.mark.parametrize(
    "args, words",
    [
        (["--thrust", "0.01"], "--thrust 0.01: policy deadbeat chooses its own thrust"),
        (["--angle", "10"], "--angle 10: policy deadbeat chooses its own touchdown angle"),
        (["--speed", "9"], "outside the design's speeds"),
    ],
)
def test_simulate_cli_refuses_what_deadbeat_decides(capsys, args, words):
    code = cli_main(["simulate", "--policy", "deadbeat", *args])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and words in err, err


def test_a_schedule_from_outside_is_checked_with_the_value_and_the_reason(policy):
    """ScheduleSI.check (what a receiver of a schedule calls before using it)."""
    from slip_ros.planning.policies import Deadbeat, ScheduleSI

    robot = ROBOT
    good = policy.schedule_si(robot, 2.0)
    assert good.check(robot).time.size == good.time.size
    one = ScheduleSI(good.time[1:2], good.angle[1:2], good.rest_length[1:2])
    assert one.check(robot).sample(0.0) == one.sample(2.0)  # one point: held, from t > 0 on
    assert Deadbeat.for_robot(robot).design is policy.design  # one design per robot, cached
    l0 = robot.leg_length
    t, a, r = good.time, good.angle, good.rest_length
    assert t[0] == 0.0
    for bad, words in (
        (ScheduleSI(t[:0], a[:0], r[:0]), "0 points, must be 1"),
        (ScheduleSI(t[::-1], a, r), "increase strictly"),
        (ScheduleSI(t - 0.01, a, r), "times must be >= 0"),
        (ScheduleSI(t, np.where(t > 0.1, np.nan, a), r), "angle nan at point"),
        (ScheduleSI(t, a, np.full(t.size, 1.1 * l0)), "beyond the actuator limit"),
        (ScheduleSI(t, np.full(t.size, 2.0), r), "outside (-90, 90) deg"),
        (ScheduleSI(t, a[:-1], r), "1-D of one length"),
    ):
        with pytest.raises(ValueError, match=words.replace("(", r"\(").replace(")", r"\)")):
            bad.check(robot)
