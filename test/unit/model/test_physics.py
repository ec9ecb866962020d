"""Physics checks of the stride maps against independent computations.

The reference (support.polar, without thrust) integrates stance in polar coordinates
(r, phi) about the foot, a formulation independent of the Cartesian one in
slip_ros.model.dynamics, with flight in closed form.  Non-dimensional units throughout
(lengths l0, time sqrt(l0/g), velocities sqrt(g*l0)); angles in rad from the vertical,
positive = foot ahead.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
import scipy.integrate
from scipy.optimize import brentq
from support.batch import FIELDS, assert_batch_is_scalar, assert_same
from support.polar import reference_stride

import slip_ros.model.stride as stride_module
from slip_ros.model.batch import stride_batch
from slip_ros.model.dynamics import ground_force, leg_angle, stance_energy
from slip_ros.model.fixed_step import TABLEAU_A, TABLEAU_B, locate_event
from slip_ros.model.outcome import Outcome, UnresolvedStride
from slip_ros.model.robot import MAX_APEX_ENERGY, MAX_RELATIVE_STIFFNESS, PAPER_ROBOT, Robot
from slip_ros.model.simulate import MAX_STRIDES, simulate
from slip_ros.model.stride import stride
from slip_ros.planning.policies import Reference, scalar_policy

R_PAPER = PAPER_ROBOT.R  # 84.1
V_SCALE = PAPER_ROBOT.velocity_scale  # m/s per unit speed
L0 = PAPER_ROBOT.leg_length
T_SCALE = PAPER_ROBOT.time_scale

TOL = 1e-9

#: OK strides (speed, height, touchdown angle, R): running, fast, slow, steep, backwards,
#: a bounce back (body reverses in stance), soft and stiff legs.
OK_STRIDES = [
    (1.0 / V_SCALE, 0.35 / L0, math.radians(6.13), R_PAPER),
    (1.5 / V_SCALE, 0.35 / L0, math.radians(6.13), R_PAPER),
    (1.0 / V_SCALE, 0.35 / L0, math.radians(12.0), R_PAPER),
    (0.3, 1.2727, 0.35, R_PAPER),
    (-0.8, 1.4, -0.15, 40.0),
    (0.05, 1.1, 0.0, 20.0),
    (1.2, 1.6, 0.25, 140.0),
    (2.0, 1.2, 0.2, 84.1),
    (0.4, 1.5, 0.05, 15.0),
]


# --- independent reference: support.polar (u = 0) ------------------------------------


@pytest.mark.parametrize("args", OK_STRIDES)
def test_stride_matches_polar_reference(args):
    ref = reference_stride(*args)
    s = stride(*args)
    b = stride_batch(*args)
    assert s.outcome is Outcome.OK and int(b.outcome) == Outcome.OK
    for key in (
        "t_touchdown",
        "stance_time",
        "liftoff_angle",
        "apex_speed",
        "apex_height",
        "apex_x",
    ):
        assert getattr(s, key) == pytest.approx(ref[key], abs=TOL, rel=0), key
        assert float(getattr(b, key)) == pytest.approx(ref[key], abs=TOL, rel=0), key
    assert s.t_rise == pytest.approx(ref["lo_vy"], abs=TOL)


def test_dense_stance_matches_reference_and_conserves_energy():
    args = OK_STRIDES[1]
    ref = reference_stride(*args)
    s = stride(*args)
    t = np.linspace(0.0, s.stance_time, 401)
    rel = np.asarray(s.stance_solution(t))
    r, phi = ref["stance"](t)[:2]
    np.testing.assert_allclose(np.hypot(rel[0], rel[1]), r, atol=TOL, rtol=0)
    np.testing.assert_allclose(np.arctan2(rel[1], rel[0]), phi, atol=TOL, rtol=0)
    body = s.stance_state(t)
    np.testing.assert_allclose(body[0] - s.foot_x, rel[0], atol=1e-12)
    for a in OK_STRIDES:
        st = stride(*a)
        tt = np.linspace(0.0, st.stance_time, 301)
        e = stance_energy(np.asarray(st.stance_solution(tt)), a[3])
        e0 = a[1] + 0.5 * a[0] ** 2
        np.testing.assert_allclose(e, e0, rtol=TOL, atol=0)


# --- batch vs scalar ------------------------------------------------------------------

#: One designed stride per failure outcome: (speed, height, angle, R, cof).
FAILURES = {
    Outcome.STUMBLE: (1.0, 0.9, 0.1, R_PAPER, math.inf),  # apex below the leg
    Outcome.UNLOADED_TOUCHDOWN: (3.0, 1.0, -0.5, R_PAPER, math.inf),  # leg behind, fast: extends
    Outcome.FALL: (0.3, 2.0, 0.3, 5.0, math.inf),  # soft leg, high drop
    Outcome.NO_APEX: (3.0, 1.0, 0.05, 20.0, math.inf),  # lifts off still descending
    Outcome.SLIP: (0.6, 1.27, 0.3, R_PAPER, 0.2),  # outside the cone at td
}
#: Point 1 of Table II with CoF 0.15: inside the cone at touchdown (tan 6.13 deg = 0.107),
#: outside at liftoff (tan 12.5 deg = 0.22): the slip starts inside stance.
SLIP_IN_STANCE = (1.5 / V_SCALE, 0.35 / L0, math.radians(6.13), R_PAPER, 0.15)


def _random_strides(n, seed):
    rng = np.random.default_rng(seed)
    v = rng.uniform(-2.5, 2.5, n)
    h = rng.uniform(0.85, 2.5, n)
    g = rng.uniform(-1.0, 1.0, n)
    R = rng.uniform(4.0, 150.0, n)
    mu = rng.choice([math.inf, 0.3, 0.8], n)
    designed = np.array(
        list(FAILURES.values()) + [SLIP_IN_STANCE] + [a + (math.inf,) for a in OK_STRIDES]
    ).T
    return [np.concatenate((x, d)) for x, d in zip((v, h, g, R, mu), designed, strict=True)]


def test_batch_matches_scalar_on_random_strides_with_every_outcome():
    v, h, g, R, mu = _random_strides(300, seed=7)
    b = stride_batch(v, h, g, R, mu)
    scalars = [stride(*args) for args in zip(v, h, g, R, mu, strict=True)]
    outcomes = {s.outcome for s in scalars}
    assert outcomes >= set(Outcome) - {Outcome.NO_LIFTOFF}
    assert_batch_is_scalar(b, scalars, FIELDS, TOL)
    for i, key in enumerate(("td_x", "td_y", "td_vx", "td_vy")):
        assert_same(getattr(b, key), [s.touchdown[i] for s in scalars], key, TOL)
    assert_same(b.fail_x, [s.fail_state[0] for s in scalars], "fail_x", TOL)
    assert_same(b.fail_y, [s.fail_state[1] for s in scalars], "fail_y", TOL)


def test_batch_broadcasts():
    speeds = np.array([0.4, 0.6, 0.8]).reshape(3, 1)
    angles = np.radians([2.0, 5.0, 8.0, 11.0])
    b = stride_batch(speeds, 1.27, angles, R_PAPER)
    assert b.shape == (3, 4) and b.apex_speed.shape == (3, 4) and b.outcome.shape == (3, 4)
    for i in range(3):
        for j in range(4):
            s = stride(float(speeds[i, 0]), 1.27, float(angles[j]), R_PAPER)
            assert b.apex_height[i, j] == pytest.approx(s.apex_height, abs=TOL)
            assert b.apex_speed[i, j] == pytest.approx(s.apex_speed, abs=TOL)
    single = stride_batch(0.6, 1.27, 0.1, R_PAPER)
    assert single.shape == () and single.apex_speed.shape == ()
    assert sum(stride_batch(speeds, 1.27, angles, R_PAPER).counts().values()) == 12


# --- conservation and reversibility ---------------------------------------------------


def _apex_energy(speed, height):
    return height + 0.5 * speed * speed


@pytest.mark.parametrize(
    "policy,start",
    [
        ("mirror", (1.5 / V_SCALE, 0.35 / L0, math.radians(6.13), R_PAPER)),
        ("mirror", (1.0 / V_SCALE, 0.35 / L0, math.radians(12.0), R_PAPER)),
        ("mirror", (0.8, 1.4, 0.2, 40.0)),
        # a fixed angle is self-stable only in some regions (steep legs, fast running)
        ("fixed", (1.77, 1.48, 0.5, 21.7)),
        ("fixed", (2.04, 1.5, 0.258, 78.7)),
    ],
)
def test_energy_is_the_same_at_every_apex(policy, start):
    speed, height, angle, R = start
    named = scalar_policy(policy, Reference(angle=angle))
    strides = simulate(speed, height, angle, R, policy=named, strides=60)
    assert len(strides) == 60 and all(s.ok for s in strides), [s.outcome for s in strides]
    e0 = _apex_energy(speed, height)
    energies = np.array([_apex_energy(s.apex_speed, s.apex_height) for s in strides])
    np.testing.assert_allclose(energies, e0, rtol=TOL, atol=0)


def test_energy_is_conserved_by_the_batch_map():
    v, h, g, R, _ = _random_strides(400, seed=3)
    b = stride_batch(v, h, g, R)
    ok = b.ok
    assert ok.sum() > 50
    np.testing.assert_allclose(
        _apex_energy(b.apex_speed[ok], b.apex_height[ok]),
        _apex_energy(v[ok], h[ok]),
        rtol=TOL,
        atol=0,
    )


@pytest.mark.parametrize("start", [OK_STRIDES[i] for i in (0, 1, 2, 3, 4, 6)])
def test_mirror_rule_returns_to_the_start_apex(start):
    """Time reversal: gamma_td,2 = -gamma_lo,1 brings the body back after two strides."""
    speed, height, angle, R = start
    first = stride(speed, height, angle, R)
    second = stride(first.apex_speed, first.apex_height, -first.liftoff_angle, R)
    assert first.ok and second.ok
    assert second.apex_speed == pytest.approx(speed, abs=TOL)
    assert second.apex_height == pytest.approx(height, abs=TOL)
    assert -second.liftoff_angle == pytest.approx(angle, abs=TOL)  # 3rd touchdown
    assert second.stance_time == pytest.approx(first.stance_time, abs=TOL)
    b = stride_batch(first.apex_speed, first.apex_height, -first.liftoff_angle, R)
    assert float(b.apex_speed) == pytest.approx(speed, abs=TOL)
    assert float(b.apex_height) == pytest.approx(height, abs=TOL)


# --- Table II -------------------------------------------------------------------------


def test_first_order_fixed_point_of_table_ii():
    """For 1.0 m/s and 0.35 m on the paper's robot the fixed-point angle is 6.12-6.13 deg."""
    speed, height = 1.0 / V_SCALE, 0.35 / L0
    assert R_PAPER == pytest.approx(84.1, abs=0.01)
    angle = brentq(
        lambda g: stride(speed, height, g, R_PAPER).apex_speed - speed,
        math.radians(3.0),
        math.radians(9.0),
        xtol=1e-14,
    )
    assert 6.12 <= math.degrees(angle) <= 6.13
    s = stride(speed, height, angle, R_PAPER)
    assert s.apex_height == pytest.approx(height, abs=TOL)  # energy: same apex
    assert s.liftoff_angle == pytest.approx(-angle, abs=1e-9)  # symmetric stance


#: Paper's Table II, Apex2 (xdot m/s, y m, gamma_td deg, t_fl s, y_td m, phidot_td rad/s,
#: t_st s) and Apex3 (xdot, y, gamma_td), transcribed.
PAPER_APEX2 = {
    (1.0, 0.35, 6.13): (0.999, 0.350, 6.11, 0.125, 0.273, -3.138, 0.060),
    (1.5, 0.35, 6.13): (1.652, 0.326, 12.31, 0.108, 0.269, -5.049, 0.058),
    (1.0, 0.35, 12.0): (0.580, 0.384, -1.73, 0.149, 0.275, -2.269, 0.061),
}
PAPER_APEX3 = {
    (1.0, 0.35, 6.13): (0.999, 0.350, 6.11),
    (1.5, 0.35, 6.13): (1.505, 0.349, 6.41),
    (1.0, 0.35, 12.0): (0.993, 0.357, 11.95),
}


@pytest.mark.parametrize("start", list(PAPER_APEX2))
def test_numeric_two_strides_near_table_ii(start):
    """The paper's values come from the analytic stance approximation, not exact integration.

    Tolerances allow the approximation's error at these points plus rounding: its leg
    angle tolerance of 0.6 deg (quoted by the paper) and the resulting liftoff velocity
    error, at most 0.014 m/s, 0.0012 m and 0.09 rad/s here (the approximation keeps the
    angular speed about the foot, the gravity torque changes it by 3-10 %).  Apex3: the
    exact map returns to the start; the paper's Point 2 Apex3 gains 1.6 % energy, so
    only a loose bound applies there.
    """
    v0, y0, g0 = start
    speed, height, angle = v0 / V_SCALE, y0 / L0, math.radians(g0)
    s1 = stride(speed, height, angle, R_PAPER)
    angle2 = -s1.liftoff_angle
    s2 = stride(s1.apex_speed, s1.apex_height, angle2, R_PAPER)
    assert s1.ok and s2.ok
    xdot, y, gamma, t_fl, y_td, phidot, t_st = PAPER_APEX2[start]
    assert s1.apex_speed * V_SCALE == pytest.approx(xdot, abs=0.03)
    assert s1.apex_height * L0 == pytest.approx(y, abs=0.002)
    assert math.degrees(angle2) == pytest.approx(gamma, abs=0.6)
    assert s2.t_touchdown * T_SCALE == pytest.approx(t_fl, abs=0.0015)
    assert s2.touchdown[1] * L0 == pytest.approx(y_td, abs=0.001)
    td = s2.touchdown
    foot = np.array([-math.sin(angle2), math.cos(angle2)])
    phidot_td = (foot[0] * td[3] - foot[1] * td[2]) / T_SCALE  # (p x v)/|p|^2, |p| = l0
    assert phidot_td == pytest.approx(phidot, abs=0.12)
    assert s2.stance_time * T_SCALE == pytest.approx(t_st, abs=0.001)
    assert s1.stance_time * T_SCALE == pytest.approx(t_st, abs=0.0015)
    x3, y3, g3 = PAPER_APEX3[start]
    assert s2.apex_speed * V_SCALE == pytest.approx(v0, abs=TOL)
    assert s2.apex_height * L0 == pytest.approx(y0, abs=TOL)
    assert s2.apex_speed * V_SCALE == pytest.approx(x3, abs=0.01)
    assert s2.apex_height * L0 == pytest.approx(y3, abs=0.008)
    assert math.degrees(-s2.liftoff_angle) == pytest.approx(g3, abs=0.3)


# --- failures -------------------------------------------------------------------------

_NEXT_APEX = ("apex_speed", "apex_height", "apex_x", "t_rise")


def _check_failed_scalar(s, outcome, phase):
    assert s.outcome is outcome and not s.ok
    assert s.fail_phase == phase
    assert math.isfinite(s.fail_time) and s.fail_time >= 0
    assert all(math.isfinite(x) for x in s.fail_state[:2])
    for key in _NEXT_APEX:
        assert math.isnan(getattr(s, key)), key


def _check_failed_batch(b, i, outcome):
    assert b.outcome[i] == outcome and not b.ok[i]
    assert math.isfinite(b.fail_time[i]) and b.fail_time[i] >= 0
    assert math.isfinite(b.fail_x[i]) and math.isfinite(b.fail_y[i])
    for key in _NEXT_APEX:
        assert math.isnan(getattr(b, key)[i]), key


_PHASE = {
    Outcome.STUMBLE: "flight",
    Outcome.UNLOADED_TOUCHDOWN: "touchdown",
    Outcome.FALL: "stance",
    Outcome.NO_APEX: "liftoff",
    Outcome.SLIP: "stance",
    Outcome.NO_LIFTOFF: "stance",
}


def test_every_failure_outcome_scalar_and_batch():
    cases = list(FAILURES.items()) + [(Outcome.SLIP, SLIP_IN_STANCE)]
    b = stride_batch(*np.array([args for _, args in cases]).T)
    for i, (outcome, args) in enumerate(cases):
        s = stride(*args)
        _check_failed_scalar(s, outcome, _PHASE[outcome])
        _check_failed_batch(b, i, outcome)
        assert b.fail_time[i] == pytest.approx(s.fail_time, abs=TOL)
    # where they failed, checked independently of the code's bookkeeping
    stumble = stride(*FAILURES[Outcome.STUMBLE])
    assert stumble.fail_time == 0.0 and math.isnan(stumble.t_touchdown)
    fall = stride(*FAILURES[Outcome.FALL])
    assert fall.fail_state[1] == pytest.approx(0.0, abs=1e-12)
    assert math.isnan(fall.stance_time)
    no_apex = stride(*FAILURES[Outcome.NO_APEX])
    assert no_apex.liftoff[3] < 0
    assert math.hypot(no_apex.liftoff[0] - no_apex.foot_x, no_apex.liftoff[1]) == pytest.approx(
        1.0, abs=1e-12
    )
    v, h, g, R, mu = SLIP_IN_STANCE
    slip = stride(v, h, g, R, mu)
    t_slip = slip.fail_time - slip.t_touchdown
    assert 0 < t_slip < slip.stance_time
    rel = np.asarray(slip.stance_solution(t_slip))
    assert abs(rel[0]) / rel[1] == pytest.approx(mu, abs=1e-9)  # on the cone edge
    assert slip.friction_ratio > mu
    ok_without_friction = stride(v, h, g, R)
    assert ok_without_friction.ok


def test_no_liftoff_by_lowering_the_stance_time_limit(monkeypatch):
    """NO_LIFTOFF is not reached physically within STANCE_TIME_LIMIT = 20.

    A conservative stance always ends, by liftoff or by ground contact: over 40,000
    random strides (R 1-200, speeds +-3, heights to 3 l0, angles +-80 deg) the longest
    stance lasted 2.5 and the latest ground contact came 2.0 after touchdown.  So the
    outcome is tested by cutting the limit below the stance time of a normal stride.
    """
    args = OK_STRIDES[0]
    normal = stride(*args)
    limit = 0.5 * normal.stance_time
    monkeypatch.setattr(stride_module, "STANCE_TIME_LIMIT", limit)
    s = stride(*args)
    _check_failed_scalar(s, Outcome.NO_LIFTOFF, "stance")
    assert s.fail_time == pytest.approx(s.t_touchdown + limit, abs=1e-12)
    b = stride_batch(*(np.array([a, a]) for a in args))
    for i in range(2):
        _check_failed_batch(b, i, Outcome.NO_LIFTOFF)
    np.testing.assert_allclose(b.fail_time, s.fail_time, atol=TOL)
    np.testing.assert_allclose(b.fail_x, s.fail_state[0], atol=TOL)
    np.testing.assert_allclose(b.fail_y, s.fail_state[1], atol=TOL)


# --- friction -------------------------------------------------------------------------


@pytest.mark.parametrize("args", OK_STRIDES + [SLIP_IN_STANCE[:4]])
def test_friction_ratio_is_tan_gamma_and_its_stance_maximum(args):
    s = stride(*args)
    t = np.linspace(0.0, s.stance_time, 20001)
    rel = np.asarray(s.stance_solution(t))
    f_g, n_g = ground_force(rel, args[3])
    inner = slice(1, -1)  # at touchdown and liftoff both forces vanish
    np.testing.assert_allclose(
        np.abs(f_g[inner]) / n_g[inner], np.abs(np.tan(leg_angle(rel[:, inner]))), rtol=1e-9
    )
    # the largest ratio: the sampled maximum, refined on the dense solution around it
    ratio = np.abs(rel[0]) / rel[1]
    k = int(np.argmax(ratio))
    lo, hi = t[max(k - 1, 0)], t[min(k + 1, t.size - 1)]
    grid = np.linspace(lo, hi, 2001)
    fine = np.asarray(s.stance_solution(grid))
    best = max(ratio.max(), float((np.abs(fine[0]) / fine[1]).max()))
    assert s.friction_ratio == pytest.approx(best, abs=1e-9)
    b = stride_batch(*args)
    assert float(b.friction_ratio) == pytest.approx(best, abs=1e-9)


# --- input validation -----------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs,words",
    [
        (dict(mass=0.0), ("mass", "0.0")),
        (dict(mass=-4.0), ("mass", "-4.0")),
        (dict(stiffness=-1.0), ("stiffness", "-1.0")),
        (dict(leg_length=0.0), ("leg_length", "0.0")),
        (dict(gravity=-9.81), ("gravity", "-9.81")),
        (dict(cof=-0.1), ("cof", "-0.1")),
        (dict(mass=math.nan), ("mass", "nan")),
    ],
)
def test_robot_rejects_bad_parameters(kwargs, words):
    with pytest.raises(ValueError) as err:
        Robot(**kwargs)
    for w in words:
        assert w in str(err.value)


@pytest.mark.parametrize(
    "args,words",
    [
        ((1.0, 1.3, math.radians(90.0), R_PAPER), ("touchdown angle", "90")),
        ((1.0, 1.3, math.radians(-95.0), R_PAPER), ("touchdown angle", "-95")),
        ((math.nan, 1.3, 0.1, R_PAPER), ("speed", "nan")),
        ((1.0, math.nan, 0.1, R_PAPER), ("height", "nan")),
        ((1.0, -1.0, 0.1, R_PAPER), ("height", "-1")),
        ((1.0, 1.3, 0.1, 0.0), ("stiffness", "0")),
        ((1.0, 1.3, 0.1, R_PAPER, -0.2), ("cof", "-0.2")),
    ],
)
def test_stride_maps_reject_bad_input(args, words):
    for fn in (stride, stride_batch):
        with pytest.raises(ValueError) as err:
            fn(*args)
        for w in words:
            assert w in str(err.value), (fn.__name__, str(err.value))


# --- input limits and iteration caps --------------------------------------------------


def _ends_within(code: str, seconds: float) -> subprocess.CompletedProcess:
    """Run python code in a child; a child still running after ``seconds`` fails the test."""
    try:
        return subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, timeout=seconds
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"still running after {seconds} s: {code}")


def test_overflowing_apex_is_refused_at_once_not_integrated_for_ever():
    # 1e155 m/s for the paper's robot: L*L overflowed, the step became 0 and the stance never ended
    done = _ends_within(
        "from slip_ros.model.batch import stride_batch\n"
        "try:\n    stride_batch(6.09e154, 1.27, 0.3, 84.1)\n"
        "except ValueError as e:\n    print('REFUSED', e)",
        60,
    )
    assert done.returncode == 0 and "REFUSED" in done.stdout and "5000" in done.stdout, done.stderr


@pytest.mark.parametrize(
    "speed,height", [(1e155, 1.3), (100.0, 1.0), (-100.0, 1.0), (0.0, 5000.5), (70.0, 2600.0)]
)
def test_apex_energy_limit_scalar_and_batch(speed, height):
    assert height + 0.5 * speed * speed > MAX_APEX_ENERGY
    for fn in (stride, stride_batch):
        with pytest.raises(ValueError, match="at most 5000"):
            fn(speed, height, 0.1, R_PAPER)
    with pytest.raises(ValueError, match="beyond"):
        stride_batch(np.array([1.0, speed]), np.array([1.3, height]), 0.1, R_PAPER)


@pytest.mark.parametrize(
    "speed,height,angle_deg",
    [(99.8, 10.0, 5.3709593), (1.0, 4990.0, 0.08729454), (60.0, 3000.0, 5.14636267)],
)
def test_maps_agree_with_an_independent_solve_at_the_limits(speed, height, angle_deg):
    """Just inside the energy limit (R at its limit too) the fixed-step batch map and the
    adaptive solve_ivp map give the same next apex, and the batch conserves energy."""
    R = MAX_RELATIVE_STIFFNESS
    energy = height + 0.5 * speed**2
    assert energy <= MAX_APEX_ENERGY
    s = stride(speed, height, math.radians(angle_deg), R)
    b = stride_batch(speed, height, math.radians(angle_deg), R)
    assert s.ok and b.ok
    assert float(b.apex_speed) == pytest.approx(s.apex_speed, abs=1e-10 * energy)
    assert float(b.apex_height) == pytest.approx(s.apex_height, abs=1e-11 * energy)
    assert float(b.apex_height + 0.5 * b.apex_speed**2) == pytest.approx(energy, abs=1e-11 * energy)


def test_relative_stiffness_limit():
    with pytest.raises(ValueError, match="relative stiffness"):
        Robot(stiffness=1e300)
    with pytest.raises(ValueError, match="relative stiffness"):
        Robot(mass=1e-300)
    for fn in (stride, stride_batch):
        with pytest.raises(ValueError, match="relative stiffness"):
            fn(1.0, 1.3, 0.1, 2 * MAX_RELATIVE_STIFFNESS)
    Robot(stiffness=MAX_RELATIVE_STIFFNESS * 4.0 * 9.81 / 0.275 * 0.999)  # just inside


def test_robot_apex_check_in_si_names_the_robot_limits():
    r = PAPER_ROBOT
    r.check_apex(164.0, 0.01)
    r.check_apex(0.0, 1374.0)
    for speed, height in ((165.0, 0.01), (0.0, 1376.0), (1e300, 0.35)):
        with pytest.raises(ValueError, match=r"164.2 m/s.*1375 m"):
            r.check_apex(speed, height)


def test_stance_loop_cap_is_an_error_not_a_silent_outcome(monkeypatch):
    import slip_ros.model.batch as batch

    monkeypatch.setattr(batch, "MAX_STANCE_STEPS", 3)  # a normal stance takes ~20 steps
    with pytest.raises(UnresolvedStride, match="did not end within 3 steps"):
        stride_batch(1.0, 1.3, 0.2, R_PAPER)


def test_event_location_cap_is_an_error():
    # dx/dt = 1 from x = -0.5: the event x = 0 at t = 0.5, not located in one iteration

    def rhs(s):
        return np.ones_like(s)

    s0 = np.array([[-0.5]])
    tau, _ = locate_event(
        rhs, lambda z: z[0], s0, np.array([1.0]), np.array([-0.5]), np.array([0.5])
    )
    assert tau[0] == pytest.approx(0.5, abs=1e-14)
    with pytest.raises(UnresolvedStride, match="did not converge in 1 iterations"):
        locate_event(
            rhs,
            lambda z: z[0] ** 3 + 0.1 * z[0],
            s0,
            np.array([1.0]),
            np.array([-0.1875]),
            np.array([0.175]),
            max_iter=1,
        )


def test_the_written_out_tableau_is_scipys_dop853():
    """fixed_step's DOP853 coefficients (written out, so that importing it needs no
    scipy.integrate) are scipy's, bit for bit."""
    n = scipy.integrate.DOP853.n_stages
    assert np.array_equal(TABLEAU_A, scipy.integrate.DOP853.A[:n, :n])
    assert np.array_equal(TABLEAU_B, scipy.integrate.DOP853.B)
    assert TABLEAU_A.dtype == TABLEAU_B.dtype == np.float64


def test_scalar_solver_failure_is_an_error_not_no_liftoff(monkeypatch):
    real = scipy.integrate.solve_ivp

    def failing(*args, **kwargs):
        sol = real(*args, **kwargs)
        sol.status, sol.message = -1, "Required step size is less than spacing between numbers."
        return sol

    monkeypatch.setattr(scipy.integrate, "solve_ivp", failing)  # imported at the call
    with pytest.raises(UnresolvedStride, match="spacing between numbers"):
        stride(1.0, 1.3, 0.2, R_PAPER)


def test_stride_count_is_bounded():
    with pytest.raises(ValueError, match=f"1 to {MAX_STRIDES}"):
        simulate(1.0, 1.3, 0.2, R_PAPER, strides=MAX_STRIDES + 1)
    with pytest.raises(ValueError, match=f"1 to {MAX_STRIDES}"):
        simulate(1.0, 1.3, 0.2, R_PAPER, strides=0)
