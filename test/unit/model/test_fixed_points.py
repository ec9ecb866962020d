"""1st-order fixed points (paper Sect. III, Figs. 2 and 3) against an independent integration.

The reference here integrates the stance with scipy's RK45 (not the package's DOP853
paths), locates liftoff as a solver event and finds roots with brentq.
"""

import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from slip_ros.model.robot import PAPER_ROBOT, Robot
from slip_ros.planning.fixed_points import (
    DEFAULT_ANGLES,
    fixed_point_angles,
    fixed_point_angles_si,
    fixed_points,
)

Y0 = 1.273  # the paper's non-dimensional apex height


def reference_apex(v0, y0, gamma, R, rtol=1e-11):
    """Next apex (speed, height, stance-state solution) of one stride, or None if it fails.

    Non-dimensional; body relative to the foot during stance; RK45 (tight by default).
    """
    drop = y0 - math.cos(gamma)
    if drop <= 0:
        return None
    t_fall = math.sqrt(2.0 * drop)
    s0 = [-math.sin(gamma), math.cos(gamma), v0, -t_fall]
    if s0[0] * s0[2] + s0[1] * s0[3] >= 0:
        return None

    def rhs(t, s):
        x, y, vx, vy = s
        k = R * (1.0 / math.hypot(x, y) - 1.0)
        return [vx, vy, k * x, k * y - 1.0]

    def lift(t, s):
        return math.hypot(s[0], s[1]) - 1.0

    lift.terminal, lift.direction = True, 1.0

    def ground(t, s):
        return s[1]

    ground.terminal, ground.direction = True, -1.0

    sol = solve_ivp(
        rhs,
        (0.0, 20.0),
        s0,
        method="RK45",
        rtol=rtol,
        atol=rtol * 1e-2,
        events=[lift, ground],
        dense_output=True,
    )
    if sol.t_events[0].size == 0:
        return None
    x, y, vx, vy = sol.y_events[0][0]
    if vy <= 0:
        return None
    return vx, y + 0.5 * vy * vy, sol


def reference_residual(v0, y0, R, rtol=1e-11):
    def f(gamma):
        r = reference_apex(v0, y0, gamma, R, rtol)
        return math.nan if r is None else r[0] - v0

    return f


def reference_roots(v0, y0, R, step_deg=0.25):
    """Every sign change of v_next - v over DEFAULT_ANGLES' range (scanned at a looser
    tolerance: only signs matter there), refined by brentq on the tight map."""
    scan = reference_residual(v0, y0, R, rtol=1e-8)
    f = reference_residual(v0, y0, R)
    grid = np.radians(
        np.arange(
            math.degrees(DEFAULT_ANGLES[0]), math.degrees(DEFAULT_ANGLES[-1]) + 1e-9, step_deg
        )
    )
    values = np.array([scan(g) for g in grid])
    roots = []
    for a, b, fa, fb in zip(grid[:-1], grid[1:], values[:-1], values[1:], strict=True):
        if np.isfinite(fa) and np.isfinite(fb) and fa * fb < 0:
            roots.append(brentq(f, a, b, xtol=1e-13))
    return roots


def test_fixed_point_next_apex_equals_start_by_independent_integration():
    v0 = 1.0 / PAPER_ROBOT.velocity_scale
    y0 = 0.35 / PAPER_ROBOT.leg_length
    angles = fixed_point_angles(v0, y0, PAPER_ROBOT.R)
    assert len(angles) == 1
    v1, y1, _ = reference_apex(v0, y0, angles[0], PAPER_ROBOT.R)
    assert v1 == pytest.approx(v0, abs=1e-8)
    assert y1 == pytest.approx(y0, abs=1e-8)
    # the same root found independently by brentq on the reference map
    independent = brentq(
        reference_residual(v0, y0, PAPER_ROBOT.R), math.radians(3), math.radians(9), xtol=1e-13
    )
    assert angles[0] == pytest.approx(independent, abs=1e-8)
    # the paper's value, 6.13 deg, to its printed precision
    assert math.degrees(angles[0]) == pytest.approx(6.13, abs=0.01)


@pytest.mark.parametrize("v0,R", [(7.0, 40.0), (1.0, 84.1), (3.0, 140.0)])
def test_every_root_reported(v0, R):
    """The list equals a dense brute-force scan (0.25 deg) of the independent map."""
    expected = reference_roots(v0, Y0, R)
    got = fixed_point_angles(v0, Y0, R)
    assert len(got) == len(expected), (np.degrees(got), np.degrees(expected))
    np.testing.assert_allclose(got, expected, atol=1e-8)
    if v0 >= 7.0:
        assert len(got) >= 2  # the cases with two fixed-point angles


def test_two_roots_each_return_to_start():
    fp = fixed_points(7.0, Y0, 40.0)
    assert fp.angle.size == 2
    for a in fp.angle:
        v1, y1, _ = reference_apex(7.0, Y0, a, 40.0)
        # near 76 deg dv/dgamma is large: 1e-6 here is an angle error of ~1e-8 rad
        assert v1 == pytest.approx(7.0, abs=1e-6)
        assert y1 == pytest.approx(Y0, abs=1e-5)
    assert np.all(np.abs(fp.residual) < 1e-9)


def test_vectorised_matches_scalar_calls():
    speeds = np.array([0.5, 1.5, 2.5])
    Rs = np.array([40.0, 140.0])
    fp = fixed_points(speeds[:, None], Y0, Rs[None, :])
    for i, v in enumerate(speeds):
        for j, R in enumerate(Rs):
            np.testing.assert_allclose(fp.at(i, j), fixed_point_angles(v, Y0, R), atol=1e-12)


def test_fig2_trend_angle_grows_with_speed_and_softness():
    """Paper Sect. III: the angle increases as R decreases and/or the speed increases."""
    speeds = np.linspace(0.2, 4.0, 8)
    Rs = np.linspace(40.0, 140.0, 6)
    fp = fixed_points(speeds[:, None], Y0, Rs[None, :], np.radians(np.arange(-2.0, 60.0, 1.0)))
    A = np.full((speeds.size, Rs.size), np.nan)
    for (i, j), a in zip(fp.index, fp.angle, strict=True):
        assert np.isnan(A[i, j]), "one fixed point expected in this range"
        A[i, j] = a
    assert np.all(np.isfinite(A))
    assert np.all(np.diff(A, axis=0) > 0)  # faster -> larger angle
    assert np.all(np.diff(A, axis=1) < 0)  # stiffer -> smaller angle
    # spot check against the independent map
    v1, y1, _ = reference_apex(speeds[-1], Y0, A[-1, 0], Rs[0])
    assert v1 == pytest.approx(speeds[-1], abs=1e-7)


def reference_friction_ratio(v0, y0, gamma, R):
    """Largest |F_G|/N_G over stance: the ground force is along the leg, so |x|/y of the
    body relative to the foot, sampled densely on the reference solution."""
    _, _, sol = reference_apex(v0, y0, gamma, R)
    t = np.linspace(0.0, sol.t_events[0][0], 4001)
    x, y = sol.sol(t)[:2]
    return float(np.max(np.abs(x) / y))


def test_fig3_feasibility_is_friction_ratio_within_cof():
    R, cof = PAPER_ROBOT.R, 0.7
    speeds = np.linspace(0.5, 10.0, 12)
    fp = fixed_points(speeds, Y0, R)
    assert fp.angle.size == speeds.size
    feasible = fp.feasible(cof)
    assert feasible.any() and not feasible.all()  # the line crosses the friction limit
    for k, (i,) in enumerate(fp.index):
        ratio = reference_friction_ratio(speeds[i], Y0, fp.angle[k], R)
        assert fp.friction_ratio[k] == pytest.approx(ratio, rel=1e-5)
        if abs(ratio - cof) > 1e-4:
            assert feasible[k] == (ratio <= cof)


def test_si_wrapper_and_bad_input():
    robot = Robot()
    angles = fixed_point_angles_si(robot, 1.0, 0.35)
    assert angles == pytest.approx([6.123], abs=1e-3)
    for speed, height in ((math.nan, 0.35), (1.0, -0.1), (1.0, math.inf)):
        with pytest.raises(ValueError, match="apex"):
            fixed_point_angles_si(robot, speed, height)
    with pytest.raises(ValueError, match="apex height"):
        fixed_points(1.0, 0.0, 84.1)
    with pytest.raises(ValueError, match="stiffness"):
        fixed_points(1.0, 1.2, -1.0)


def test_apex_beyond_the_limits_is_refused_at_once():
    """1e300 m/s used to spin for ever in the stance integration (overflowing step)."""
    code = (
        "from slip_ros.model.robot import Robot\n"
        "from slip_ros.planning.fixed_points import fixed_point_angles_si\n"
        "try:\n    fixed_point_angles_si(Robot(), 1e300, 0.35)\n"
        "except ValueError as e:\n    print('REFUSED', e)"
    )
    try:
        done = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, timeout=60
        )
    except subprocess.TimeoutExpired:
        pytest.fail("fixed_point_angles_si(Robot(), 1e300, 0.35) still running after 60 s")
    assert "REFUSED" in done.stdout and "164.2 m/s" in done.stdout, done.stdout + done.stderr
    with pytest.raises(ValueError, match="beyond"):
        fixed_points(np.array([1.0, 6e299]), 1.27, PAPER_ROBOT.R)
    with pytest.raises(ValueError, match="beyond"):
        fixed_point_angles_si(Robot(), 0.0, 2000.0)  # 7270 l0: above the energy limit
