"""The Fig. 7 behaviour map: lines re-checked point by point on the scalar stride map,
areas against the paper's description, and the two-stride return of the mirror rule."""

import math

import numpy as np
import pytest

from slip_ros.model.outcome import Outcome
from slip_ros.model.robot import PAPER_ROBOT
from slip_ros.model.stride import stride
from slip_ros.planning.behavior_map import LINES, behavior_map

R = PAPER_ROBOT.R
VS = PAPER_ROBOT.velocity_scale
L0 = PAPER_ROBOT.leg_length
Y0 = 0.35 / L0
COF = 0.7
H = 0.1 / L0  # obstacle height 0.1 m
PAPER_POINTS = {8: (1.5, 6.13, 3), 9: (1.0, 12.0, 2), 10: (1.0, 32.0, 1)}  # m/s, deg, area


@pytest.fixture(scope="module")
def bmap():
    speeds = np.union1d(np.linspace(0.1, 3.0, 30), [1.0, 1.5]) / VS
    angles = np.radians(np.union1d(np.linspace(-20.0, 60.0, 41), [6.13, 12.0, 32.0]))
    return behavior_map(R, Y0, speeds, angles, COF, H)


def quantity(name, v0, gamma):
    """The defining quantity of a line, from the scalar stride map (no friction check)."""
    s = stride(v0, Y0, gamma, R)
    if name == "stumble":
        return s.liftoff[3]  # vertical liftoff velocity
    if name == "friction":
        return s.friction_ratio - COF
    assert s.outcome is Outcome.OK, (name, v0, gamma, s.outcome)
    return {
        "first_order": s.apex_speed - v0,
        "point_reach": s.apex_speed,
        "zero_mean": s.apex_speed + v0,
        "obstacle": s.apex_height - math.cos(s.liftoff_angle) - H,
    }[name]


@pytest.mark.parametrize("name", LINES)
def test_line_points_are_roots_on_the_scalar_map(bmap, name):
    pts = bmap.lines[name]
    assert len(pts) >= 10, f"{name}: only {len(pts)} points"
    grid_step = np.min(np.diff(bmap.angles))
    delta = 1e-6  # rad, ~1e-4 of the grid spacing
    assert delta < 1e-3 * grid_step
    for v0, gamma, _ in pts[np.linspace(0, len(pts) - 1, 6).astype(int)]:
        q = quantity(name, v0, gamma)
        assert abs(q) < 1e-8, (
            f"{name} at ({v0 * VS:.3f} m/s, {math.degrees(gamma):.4f} deg): residual {q}"
        )
        if name == "obstacle":
            assert stride(v0, Y0, gamma, R).apex_speed > 0
        lo, hi = quantity(name, v0, gamma - delta), quantity(name, v0, gamma + delta)
        assert lo * hi < 0, (
            f"{name}: no sign change within {delta} rad of {math.degrees(gamma)} deg"
        )


def _row(bmap, speed_mps):
    i = int(np.argmin(np.abs(bmap.speeds * VS - speed_mps)))
    assert bmap.speeds[i] * VS == pytest.approx(speed_mps)
    return i


def _roots(bmap, name, speed_mps):
    i = _row(bmap, speed_mps)
    pts = bmap.lines[name]
    return np.degrees(np.sort(pts[pts[:, 0] == bmap.speeds[i], 1]))


def test_paper_points_fall_in_their_areas(bmap):
    for fig, (speed, angle, area) in PAPER_POINTS.items():
        i = _row(bmap, speed)
        j = int(np.argmin(np.abs(np.degrees(bmap.angles) - angle)))
        assert math.degrees(bmap.angles[j]) == pytest.approx(angle)
        assert bmap.area[i, j] == area, f"Fig. {fig}"
        assert bmap.feasible[i, j], f"Fig. {fig} point should respect CoF {COF} and leave room"
        # independently: the paper's description of the area from the scalar stride map
        s = stride(speed / VS, Y0, math.radians(angle), R, COF)
        assert s.ok
        v0, v1, y1 = speed / VS, s.apex_speed, s.apex_height
        if area == 3:
            assert v1 > v0 and y1 < Y0  # lower and faster
        elif area == 2:
            assert -v0 <= v1 < v0 and y1 > Y0  # higher and slower
        else:
            assert v1 < -v0 and y1 < Y0  # backwards, faster; lower (paper Sect. V)


def test_line_order_matches_the_paper(bmap):
    """Blue below light green below orange; the dark green obstacle line inside Area 2;
    one black line below Area 3's side and one above Area 1's at 1.5 m/s."""
    for v in bmap.speeds:
        per = {n: np.sort(bmap.lines[n][bmap.lines[n][:, 0] == v, 1]) for n in LINES}
        if per["first_order"].size and per["point_reach"].size and per["zero_mean"].size:
            assert per["first_order"].size == per["point_reach"].size == per["zero_mean"].size == 1
            assert per["first_order"][0] < per["point_reach"][0] < per["zero_mean"][0]
            for g in per["obstacle"]:
                assert per["first_order"][0] < g < per["point_reach"][0]
    fo, zm = _roots(bmap, "first_order", 1.5), _roots(bmap, "zero_mean", 1.5)
    st = _roots(bmap, "stumble", 1.5)
    assert len(st) == 2 and st[0] < fo[0] and st[1] > zm[0]
    # the 1st-order fixed point of the paper at 1.0 m/s
    assert _roots(bmap, "first_order", 1.0) == pytest.approx([6.12], abs=0.01)


def test_areas_agree_with_scalar_strides(bmap):
    rng = np.random.default_rng(7)
    cells = np.argwhere(bmap.area > 0)
    for i, j in cells[rng.choice(len(cells), 12, replace=False)]:
        v0, g = bmap.speeds[i], bmap.angles[j]
        s = stride(v0, Y0, g, R)
        assert s.ok
        expected = 3 if s.apex_speed > v0 else (2 if s.apex_speed >= -v0 else 1)
        assert bmap.area[i, j] == expected
        feasible = s.friction_ratio <= COF and s.apex_height - math.cos(s.liftoff_angle) > 0
        assert bmap.feasible[i, j] == feasible
    failed = np.argwhere(bmap.area == 0)
    for i, j in failed[rng.choice(len(failed), 4, replace=False)]:
        assert not stride(bmap.speeds[i], Y0, bmap.angles[j], R).ok


def test_two_mirror_strides_return_to_start(bmap):
    rng = np.random.default_rng(3)
    cells = np.argwhere(bmap.feasible)
    for i, j in cells[rng.choice(len(cells), 8, replace=False)]:
        v0, g = bmap.speeds[i], bmap.angles[j]
        s1 = stride(v0, Y0, g, R, COF)
        s2 = stride(s1.apex_speed, s1.apex_height, -s1.liftoff_angle, R, COF)
        assert s1.ok and s2.ok
        assert s2.apex_speed == pytest.approx(v0, abs=1e-8)
        assert s2.apex_height == pytest.approx(Y0, abs=1e-8)
        assert s2.liftoff_angle == pytest.approx(-g, abs=1e-8)  # and the next touchdown repeats


def test_higher_cof_moves_the_red_line_up():
    speeds = np.array([1.0]) / VS
    angles = np.radians(np.linspace(-20.0, 60.0, 81))
    # the upper red line (foot ahead); a second crossing lies at negative angles
    low = behavior_map(R, Y0, speeds, angles, 0.7, H).lines["friction"][:, 1].max()
    high = behavior_map(R, Y0, speeds, angles, 0.9, H).lines["friction"][:, 1].max()
    assert high > low > 0
    assert stride(speeds[0], Y0, low, R).friction_ratio == pytest.approx(0.7, abs=1e-8)
    assert stride(speeds[0], Y0, high, R).friction_ratio == pytest.approx(0.9, abs=1e-8)
