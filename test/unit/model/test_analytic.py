"""The analytic stance approximation (slip_ros.model.analytic) and the Table II command.

Checked three ways: against a numerical integration of the simplified equations the
approximation solves (must agree to integration accuracy), against its exact structural
properties, and against the full numerical stride map (agrees only to the
approximation's error, with tolerances measured and stated below).  Non-dimensional
units unless stated; angles in rad from the vertical.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from slip_ros.cli import table2
from slip_ros.model.analytic import (
    TABLE_II_COLUMNS,
    TABLE_II_PAPER,
    TABLE_II_ROWS,
    analytic_stride,
    stance_polar,
    table_ii,
)
from slip_ros.model.outcome import Outcome
from slip_ros.model.robot import PAPER_ROBOT, Robot
from slip_ros.model.stride import stride

R_PAPER = PAPER_ROBOT.R
V_SCALE, L0, T_SCALE = PAPER_ROBOT.velocity_scale, PAPER_ROBOT.leg_length, PAPER_ROBOT.time_scale

STRIDES = [  # (speed, height, angle, R) inside the approximation's range
    (1.0 / V_SCALE, 0.35 / L0, math.radians(6.13), R_PAPER),
    (1.5 / V_SCALE, 0.35 / L0, math.radians(6.13), R_PAPER),
    (1.0 / V_SCALE, 0.35 / L0, math.radians(12.0), R_PAPER),
    (0.9, 1.3, 0.2, 40.0),
    (1.3, 1.2, 0.25, 140.0),
    (-0.7, 1.25, -0.1, 60.0),
]


def _touchdown(speed, height, angle):
    """Radial and angular speed about the foot at touchdown (phi from +x)."""
    vy = -math.sqrt(2.0 * (height - math.cos(angle)))
    phi0 = 0.5 * math.pi + angle
    return (
        math.cos(phi0) * speed + math.sin(phi0) * vy,
        -math.sin(phi0) * speed + math.cos(phi0) * vy,
        phi0,
    )


@pytest.mark.parametrize("args", STRIDES + [(2.0, 1.05, 0.05, 84.1)])
def test_formulas_solve_the_simplified_stance_equations(args):
    """r(t), phi(t), their rates and t_s against an integration of the model they solve.

    Geyer et al. linearise about l0 with the angular momentum conserved and gravity along
    the leg: r'' = -(R + 3 w0^2)(r - 1) + w0^2 - 1, phi' = w0 (1 - 2 (r - 1)).  The last
    case has w0^2 > g/l0 (the other branch of t_s).
    """
    speed, height, angle, R = args
    rdot0, w0, phi0 = _touchdown(speed, height, angle)
    w2 = R + 3.0 * w0 * w0

    def rhs(t, z):
        r, rdot, phi = z
        return (rdot, -w2 * (r - 1.0) + w0 * w0 - 1.0, w0 * (1.0 - 2.0 * (r - 1.0)))

    def back(t, z):
        return z[0] - 1.0

    back.terminal, back.direction = True, 1.0
    sol = solve_ivp(
        rhs,
        (0.0, 10.0),
        (1.0, rdot0, phi0),
        method="DOP853",
        rtol=1e-12,
        atol=1e-14,
        events=back,
        dense_output=True,
        first_step=1e-6,
    )
    a = analytic_stride(*args).item()
    assert a.stance_time == pytest.approx(float(sol.t_events[0][0]), abs=1e-9)
    t = np.linspace(0.0, a.stance_time, 41)
    r, rdot, phi = sol.sol(t)
    dr, dphi, rd, pd = stance_polar(t, rdot0, w0, R)
    np.testing.assert_allclose(1.0 + dr, r, atol=1e-9)
    np.testing.assert_allclose(phi0 + dphi, phi, atol=1e-9)
    np.testing.assert_allclose(rd, rdot, atol=1e-9)
    np.testing.assert_allclose(pd, w0 * (1.0 - 2.0 * (r - 1.0)), atol=1e-9)
    assert a.liftoff_angle == pytest.approx(phi[-1] - 0.5 * math.pi, abs=1e-9)
    assert a.max_compression == pytest.approx(
        1.0 - sol.sol(np.linspace(0, a.stance_time, 20001))[0].min(), abs=1e-9
    )


@pytest.mark.parametrize("args", STRIDES)
def test_touchdown_and_structure(args):
    """Touchdown is exact (ballistic); liftoff mirrors touchdown in r, rdot and dphi/dt."""
    speed, height, angle, R = args
    a = analytic_stride(*args).item()
    s = stride(*args)
    assert a.outcome == Outcome.OK
    assert a.t_touchdown == pytest.approx(s.t_touchdown, abs=1e-12)
    assert a.touchdown_height == pytest.approx(s.touchdown[1], abs=1e-12)
    assert a.foot_x == pytest.approx(s.foot_x, abs=1e-12)
    rdot0, w0, _ = _touchdown(speed, height, angle)
    assert a.phi_rate_td == pytest.approx(w0, abs=1e-12) and a.rdot_td == pytest.approx(
        rdot0, abs=1e-12
    )
    px, py = a.lo_x - a.foot_x, a.lo_y
    assert math.hypot(px, py) == pytest.approx(1.0, abs=1e-12)  # r = l0
    assert (px * a.lo_vx + py * a.lo_vy) == pytest.approx(-rdot0, abs=1e-12)  # rdot mirrored
    assert (px * a.lo_vy - py * a.lo_vx) == pytest.approx(w0, abs=1e-12)  # same dphi/dt
    # so |v| is kept, and the apex energy changes by cos(gamma_lo) - cos(gamma_td)
    e0 = height + 0.5 * speed**2
    assert a.apex_height + 0.5 * a.apex_speed**2 == pytest.approx(
        e0 + math.cos(a.liftoff_angle) - math.cos(angle), abs=1e-12
    )
    assert a.t_rise == pytest.approx(a.lo_vy, abs=0) and a.in_range


@pytest.mark.parametrize("args", STRIDES)
def test_mirror_rule_reverses_the_approximation_exactly(args):
    speed, height, angle, R = args
    a1 = analytic_stride(*args).item()
    a2 = analytic_stride(a1.apex_speed, a1.apex_height, -a1.liftoff_angle, R).item()
    assert a2.apex_speed == pytest.approx(speed, abs=1e-12)
    assert a2.apex_height == pytest.approx(height, abs=1e-12)
    assert -a2.liftoff_angle == pytest.approx(angle, abs=1e-12)


def test_energy_consistent_variant():
    speed, height, angle, R = STRIDES[2]
    plain = analytic_stride(speed, height, angle, R).item()
    fixed = analytic_stride(speed, height, angle, R, energy_consistent=True).item()
    assert fixed.apex_height == plain.apex_height and fixed.liftoff_angle == plain.liftoff_angle
    assert fixed.apex_height + 0.5 * fixed.apex_speed**2 == pytest.approx(
        height + 0.5 * speed**2, abs=1e-12
    )
    # a bounce back lifting off higher (0.18 rad) than it touched down (0.2 rad): the energy
    # does not cover the formulas' vertical liftoff speed, no horizontal speed is left
    back = analytic_stride(0.18, 1.2, 0.2, R_PAPER).item()
    assert back.ok and back.apex_speed < 0 and 0 < back.liftoff_angle < 0.2
    none = analytic_stride(0.18, 1.2, 0.2, R_PAPER, energy_consistent=True).item()
    assert none.outcome == Outcome.NO_APEX and math.isnan(none.apex_speed)
    spare = 2 * (1.2 + 0.5 * 0.18**2 - back.lo_y) - back.lo_vy**2
    assert spare < 0


def test_vectorised_and_failures():
    v = np.array([[0.6], [0.9]])
    g = np.array([0.05, 0.1, 0.15])
    a = analytic_stride(v, 1.27, g, R_PAPER)
    assert a.apex_speed.shape == (2, 3) and a.outcome.shape == (2, 3)
    assert a.apex_speed[1, 2] == pytest.approx(
        analytic_stride(0.9, 1.27, 0.15, R_PAPER).item().apex_speed, abs=0
    )
    cases = analytic_stride([1.0, 3.0], [0.9, 1.0], [0.1, -0.5], R_PAPER)
    assert list(cases.outcome) == [Outcome.STUMBLE, Outcome.UNLOADED_TOUCHDOWN]
    assert np.isnan(cases.apex_speed).all() and np.isnan(cases.stance_time).all()
    for bad, word in (
        ((1.0, 1.3, 2.0, R_PAPER), "touchdown angle"),
        ((math.nan, 1.3, 0.1, R_PAPER), "speed"),
        ((1.0, 0.0, 0.1, R_PAPER), "height"),
        ((1.0, 1.3, 0.1, -1.0), "stiffness"),
    ):
        with pytest.raises(ValueError, match=word):
            analytic_stride(*bad)


# --- against the numerical stride map ---------------------------------------------------


def _fixed_point(speed, height, R):
    """The smallest 1st-order fixed-point angle: first sign change on a 0.5 deg grid, then
    brentq."""

    def f(g):
        return stride(speed, height, g, R).apex_speed - speed

    grid = np.radians(np.arange(0.5, 35.0, 0.5))
    values = [f(g) for g in grid]
    for i in range(grid.size - 1):
        if values[i] * values[i + 1] < 0:  # NaN (failed strides) never brackets
            return brentq(f, grid[i], grid[i + 1], xtol=1e-13)
    raise AssertionError(f"no fixed point for speed {speed}, R {R}")


@pytest.mark.parametrize("R", [40.0, 84.1, 140.0])
@pytest.mark.parametrize("speed", [0.3, 0.7, 1.1])
def test_close_to_the_numeric_map_inside_its_range(R, speed):
    """Within its range the approximation is close near symmetric strides.

    Measured at the 1st-order fixed points of y0 = 1.273 (R 40-140, speeds 0.3-1.3): stance
    time within 0.7 %, liftoff angle within 0.42 deg, apex speed and height within 0.75 %.
    Off the fixed point by +-3 deg the stance is asymmetric and the neglected gravity
    torque changes the angular momentum about the foot: liftoff angle within 0.66 deg,
    stance time and apex height within 1.1 %; the apex speed then carries the energy error
    cos(gamma_lo) - cos(gamma_td) (tested exactly above), so it is compared only as energy.
    """
    height = 1.2727
    g_star = _fixed_point(speed, height, R)
    for dg, t_tol, a_tol, h_tol in (
        (0.0, 0.01, 0.5, 0.01),
        (math.radians(3), 0.015, 0.7, 0.015),
        (-math.radians(3), 0.015, 0.7, 0.015),
    ):
        g = g_star + dg
        a = analytic_stride(speed, height, g, R).item()
        s = stride(speed, height, g, R)
        assert a.in_range and s.ok
        assert a.max_compression == pytest.approx(s.max_compression, abs=0.01)  # 1 % of l0
        assert a.stance_time == pytest.approx(s.stance_time, rel=t_tol)
        assert math.degrees(a.liftoff_angle) == pytest.approx(
            math.degrees(s.liftoff_angle), abs=a_tol
        )
        assert a.apex_height == pytest.approx(s.apex_height, rel=h_tol)
        if dg == 0.0:
            assert a.apex_speed == pytest.approx(s.apex_speed, rel=0.005)


# --- Table II ---------------------------------------------------------------------------


def test_table_ii_layout_and_numeric_return():
    table = table_ii(PAPER_ROBOT)
    assert list(table) == list(TABLE_II_COLUMNS)
    assert len(TABLE_II_ROWS) == 19 and all(len(v) == 19 for v in TABLE_II_PAPER.values())
    for name, col in table.items():
        for key in ("paper", "analytic", "analytic_energy", "numeric"):
            assert len(col[key]) == 19 and all(math.isfinite(x) for x in col[key]), (name, key)
        start = col["start"]
        num, ana = col["numeric"], col["analytic"]
        # Apex1 rows are the start; Apex3 returns to it (exactly for the numeric map and the
        # plain approximation, both time-reversible)
        assert num[:3] == pytest.approx(list(start), abs=1e-12)
        assert num[14:17] == pytest.approx(list(start), abs=1e-9)
        assert ana[14:17] == pytest.approx(list(start), abs=1e-9)
        assert num[3] == pytest.approx(
            math.sqrt(2 * (start[1] - L0 * math.cos(math.radians(start[2]))) / 9.81), abs=1e-12
        )


def test_energy_consistent_approximation_reproduces_the_paper_to_apex2():
    """The paper's Apex1 and Apex2 rows to its printed precision (+-1.5 last digits).

    Apex3 is left out: for Point 2 the paper's Apex3 has 1.6 % more energy than the start,
    which neither the stride maps (conservative) nor this variant (energy-consistent)
    produce; the plain approximation returns exactly to the start there.
    """
    table = table_ii(PAPER_ROBOT)
    for name, col in table.items():
        for (apex, var, unit), paper, ours in zip(
            TABLE_II_ROWS, col["paper"], col["analytic_energy"], strict=True
        ):
            if apex == "Apex3":
                continue
            tol = 0.015 if unit == "deg" else 0.0015
            assert ours == pytest.approx(paper, abs=tol), (name, apex, var)


def test_table2_command(capsys):
    assert table2.main([]) == 0
    text = capsys.readouterr().out
    assert "Point 2" in text and "analytic+E" in text and "phidot_td (rad/s)" in text
    assert table2.main(["--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data["columns"]) == set(TABLE_II_COLUMNS) and len(data["rows"]) == 19
    col = data["columns"]["Point 1"]
    assert col["paper"][7] == 1.652 and abs(col["numeric"][7] - 1.652) < 0.03
    assert table2.main(["--mass", "-1"]) == 2
    assert "mass" in capsys.readouterr().err
    assert table2.main(["--json", "--stiffness", "8000"]) == 0
    other = json.loads(capsys.readouterr().out)
    assert other["columns"]["Fixed Point"]["paper"] is None
    assert other["relative_stiffness"] == pytest.approx(Robot(stiffness=8000).R)
