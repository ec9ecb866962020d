"""The energy behaviours stride by stride (planning.behaviors), each command run on the scalar
stride map (model.stride, an integration independent of the batch map the plans are refined
on): targets reached, thrust within the limit, the shuttle's turns mirror images with zero
mean speed, busy refusals while a plan is under way, re-planning from an apex off the plan.
"""

import math
from itertools import pairwise

import pytest

from slip_ros.model.stride import stride
from slip_ros.planning.behaviors import SequencerState, busy_reason, step
from slip_ros.planning.table import LookupTable, PlanError
from slip_ros.resources import DEFAULT_TABLE, config_file

U_MAX = 0.05


@pytest.fixture(scope="module")
def table():
    return LookupTable.load(str(config_file(DEFAULT_TABLE)))


def _run(table, state, speed, height, strides):
    """[(label, rule, thrust, busy, next (speed, height, x))] on the scalar map (SI)."""
    r = table.robot
    vs, l0 = r.velocity_scale, r.leg_length
    out, liftoff, x = [], None, 0.0
    for _ in range(strides):
        busy = busy_reason(state)
        command, after = step(table, state, speed, height, liftoff)
        assert abs(command.thrust) <= state.u_max + 1e-12
        s = stride(speed / vs, height / l0, command.angle, r.R, thrust=command.thrust)
        assert s.ok and s.friction_ratio <= r.cof, s
        speed, height, liftoff = s.apex_speed * vs, s.apex_height * l0, s.liftoff_angle
        x += s.apex_x * l0
        out.append((command.behavior, command.rule, command.thrust, busy, (speed, height, x)))
        state = after
    return out, state


def _at(row, speed, height, tol=1e-3):
    v, z, _ = row[4]
    return abs(v - speed) <= tol and abs(z - height) <= tol


@pytest.mark.parametrize(
    "state, target",
    [
        (SequencerState("speed", target_speed=2.0, u_max=U_MAX), (2.0, 0.35)),
        (SequencerState("speed", target_speed=4.0, u_max=U_MAX), (4.0, 0.35)),
        (SequencerState("speed", target_speed=0.5, u_max=U_MAX), (0.5, 0.35)),
        (SequencerState("height", target_height=0.45, u_max=U_MAX), (1.0, 0.45)),
        (SequencerState("reverse", reverse_speed=1.5, u_max=U_MAX), (-1.5, 0.35)),
    ],
)
def test_transition_reaches_its_target_then_runs_there(table, state, target):
    rows, after = _run(table, state, 1.0, 0.35, 12)
    reached = next(i for i, row in enumerate(rows) if _at(row, *target))
    assert all(row[1] == "energy" for row in rows[: reached + 1])
    assert all(
        row[1] == "run" and row[2] == 0.0 and _at(row, *target) for row in rows[reached + 1 :]
    )
    # the energy change needs the thrust: pumping up, dumping down
    e0 = 0.35 + 1.0 / (2 * 9.81)
    e1 = target[1] + target[0] ** 2 / (2 * 9.81)
    thrusts = [row[2] for row in rows[: reached + 1]]
    assert (max(thrusts) > 0) if e1 > e0 else (min(thrusts) < 0)
    # busy while the plan is under way, free once it runs
    assert all(row[3] is not None for row in rows[1 : reached + 1])
    assert rows[reached + 1][3] is None and after.behavior == "run"


def test_four_m_per_s_takes_several_strides_at_full_thrust(table):
    rows, _ = _run(table, SequencerState("speed", target_speed=4.0, u_max=U_MAX), 1.0, 0.35, 10)
    reached = next(i for i, row in enumerate(rows) if _at(row, 4.0, 0.35))
    # the energy gap 1/2 (4^2 - 1^2) m^2/s^2 exceeds what one stride at |u| <= 0.05 gives
    assert reached >= 2
    assert sum(1 for row in rows[:reached] if abs(row[2] - U_MAX) < 1e-9) >= 2


def test_energy_jump_tops_at_its_height_and_comes_back(table):
    rows, _ = _run(table, SequencerState("jump", jump_height=0.50, u_max=U_MAX), 1.0, 0.35, 8)
    top = next(i for i, row in enumerate(rows) if _at(row, 0.0, 0.50))
    back = next(i for i, row in enumerate(rows) if i > top and _at(row, 1.0, 0.35))
    assert all(row[0] == "jump" for row in rows[: back + 1])
    assert all(row[0] == "run" and _at(row, 1.0, 0.35) for row in rows[back + 1 :])
    # 0.50 m is above the energy height of (1.0 m/s, 0.35 m), 0.401 m: pumped on the way up
    assert 0.35 + 1.0 / (2 * 9.81) < 0.50 and max(row[2] for row in rows[: top + 1]) > 0


def test_shuttle_at_an_amplitude_one_reverse_stride_cannot_give(table):
    """1.5 m/s: the paper's one-stride reverse would break the friction cone (CoF 0.7)."""
    assert not table.plan("reverse", 1.5, 0.35).friction_ok
    with pytest.raises(PlanError) as exc:
        step(table, SequencerState("reverse"), 1.5, 0.35, None)
    assert exc.value.reason == "friction_cone"
    rows, _ = _run(table, SequencerState("shuttle", shuttle_speed=1.5, u_max=U_MAX), 1.0, 0.35, 13)
    ends = [
        i
        for i, row in enumerate(rows)
        if abs(abs(row[4][0]) - 1.5) <= 1e-3 and abs(row[4][1] - 0.35) <= 1e-3
    ]
    assert len(ends) >= 4, [(round(r[4][0], 3), round(r[4][1], 3)) for r in rows]
    signs = [math.copysign(1, rows[i][4][0]) for i in ends]
    assert all(a != b for a, b in pairwise(signs))  # turns alternate
    period = ends[2] - ends[0]
    assert all(e2 - e1 == period for e1, e2 in zip(ends, ends[2:], strict=False))
    # zero mean speed: the position repeats after each full period
    x = [rows[i][4][2] for i in ends]
    assert abs(x[2] - x[0]) < 1e-6 and abs(x[3] - x[1]) < 1e-6, x


def test_hold_energy_restores_the_level_after_an_apex_off_it(table):
    state = SequencerState("hold_energy", u_max=U_MAX)
    command, state = step(table, state, 1.0, 0.35, None)
    level = 0.35 + 1.0 / (2 * 9.81)
    assert abs(state.energy_height - level) < 1e-12
    # a push: the apex arrives 10 mm low (energy lost); the next stride restores the level
    r = table.robot
    command, state = step(table, state, 1.0, 0.34, None)
    assert command.thrust > 0
    s = stride(
        1.0 / r.velocity_scale, 0.34 / r.leg_length, command.angle, r.R, thrust=command.thrust
    )
    v, z = s.apex_speed * r.velocity_scale, s.apex_height * r.leg_length
    assert abs(z + v * v / (2 * 9.81) - level) < 1e-4 and abs(v - 1.0) < 1e-3


def test_an_apex_off_the_plan_replans_the_leg(table):
    state = SequencerState("speed", target_speed=4.0, u_max=U_MAX)
    _, state = step(table, state, 1.0, 0.35, None)
    assert state.plan
    planned = state.plan[0]
    # the apex arrives 5 mm lower than planned: the rest is planned again from there
    rows, _ = _run(table, state, planned.start_speed, planned.start_height - 0.005, 10)
    assert any(_at(row, 4.0, 0.35) for row in rows)


def test_refusals_name_the_reason(table):
    with pytest.raises(PlanError) as exc:
        step(table, SequencerState("speed", target_speed=2.0, u_max=0.0), 1.0, 0.35, None)
    assert exc.value.reason == "actuator_limit"
    with pytest.raises(PlanError) as exc:
        step(table, SequencerState("height", target_height=0.9, u_max=U_MAX), 1.0, 0.35, None)
    assert exc.value.reason == "outside_table"
    with pytest.raises(PlanError) as exc:
        step(
            table,
            SequencerState("speed", target_speed=4.0, u_max=U_MAX, max_strides=2),
            1.0,
            0.35,
            None,
        )
    assert exc.value.reason == "actuator_limit" and "within 2 strides" in str(exc.value)
    with pytest.raises(PlanError) as exc:
        step(table, SequencerState("reverse", reverse_speed=1.0, u_max=U_MAX), 0.0, 0.40, None)
    assert exc.value.reason == "invalid_request"


def _walk(table, state, terrain, strides):
    """step_on_terrain commands run on the scalar map with the foot on that ground (SI):
    rows (apex x, ground landed on, thrust, next apex speed, next apex height world z)."""
    from slip_ros.model.terrain import touchdown_ground
    from slip_ros.planning.foothold import TerrainGround
    from slip_ros.planning.on_terrain import step_on_terrain

    r = table.robot
    vs, l0 = r.velocity_scale, r.leg_length
    ground_l0 = TerrainGround(terrain.scaled(1 / l0))
    speed, height, x, liftoff, stance, rows = 1.0, 0.35, 0.0, None, 0.0, []
    for _ in range(strides):
        command, state, ground = step_on_terrain(
            table, state, speed, height, x, liftoff, ground_l0, stance
        )
        landed = (
            touchdown_ground(terrain.scaled(1 / l0), x / l0, height / l0, speed / vs, command.angle)
            * l0
        )
        assert landed == ground
        s = stride(
            speed / vs, height / l0, command.angle, r.R, thrust=command.thrust, ground=ground / l0
        )
        assert s.ok, s.outcome
        # its prediction: heights above the ground landed on
        assert abs(command.plan.next_speed - s.apex_speed * vs) < 1e-6
        assert abs(command.plan.next_height + ground - s.apex_height * l0) < 1e-6
        rows.append((x, ground, command.thrust, s.apex_speed * vs, s.apex_height * l0))
        speed, height, liftoff, stance = (
            s.apex_speed * vs,
            s.apex_height * l0,
            s.liftoff_angle,
            ground,
        )
        x += s.apex_x * l0
    return rows


def test_known_terrain_run_and_hold_energy_over_steps(table):
    """Steps up and down of 2 cm, the robustness study's known-terrain policies: run (table:
    angle only, the next apex speed the reference 1 m/s) keeps the energy, so its apex stays
    at 0.35 m world z over every step; hold_energy (table_thrust) aims its start energy above
    the highest ground within 3 l0 ahead of each apex, pumping before the step up and dumping
    after the steps down, at the reference speed."""
    from slip_ros.model.terrain import Terrain

    steps = [[1.0, 0.02], [2.2, 0.0], [3.4, -0.02]]
    terrain = Terrain.steps(steps)
    l0, g = table.robot.leg_length, 9.81
    e0 = 0.35 + 1.0 / (2 * g)
    rows = _walk(table, SequencerState("run"), terrain, 16)
    assert {ground for _, ground, *_ in rows} == {0.0, 0.02, -0.02}
    for _, _, u, v, z in rows:
        assert u == 0.0 and z + v * v / (2 * g) == pytest.approx(e0, abs=1e-9)  # conservative
        assert abs(v - 1.0) < 2e-3 and abs(z - 0.35) < 2e-4  # the table's deadbeat
    rows = _walk(table, SequencerState("hold_energy", u_max=U_MAX), terrain, 16)
    assert {ground for _, ground, *_ in rows} == {0.0, 0.02, -0.02}
    targets = []
    for x, ground, _, v, z in rows:
        ahead = max([float(terrain.height(x))] + [h for e, h in steps if x < e <= x + 3.0 * l0])
        targets.append(ahead)
        assert z + v * v / (2 * g) == pytest.approx(e0 + ahead, abs=1e-4), (x, ground, v, z)
        assert abs(v - 1.0) < 2e-3
    assert targets[:2] == [0.0, 0.02] and {0.02, 0.0, -0.02} <= set(targets)
    moves = [
        (row[2], t - before) for row, t, before in zip(rows, targets, [0.0] + targets, strict=False)
    ]
    rises, falls = [u for u, d in moves if d > 0], [u for u, d in moves if d < 0]
    assert rises and falls and all(u > 0 for u in rises) and all(u < 0 for u in falls)


def test_blind_raibert_run_returns_to_its_speed_over_uneven_ground(table):
    """Raibert's rule (blind: no apex height used) on the scalar map: on flat ground it is the
    fixed point; after the ground drops and rises by 1-2 cm each stride it keeps running and
    its speed stays near the reference, where holding the fixed-point angle runs away."""
    import math as m

    r = table.robot
    vs, l0 = r.velocity_scale, r.leg_length
    k = m.radians(10.4) * vs  # rad per sqrt(g l0), the gain's unit
    state = SequencerState("run", raibert_gain=k)
    command, after = step(table, state, 1.0, 0.35, None)
    assert command.angle == pytest.approx(table.plan("run", 1.0, 0.35).angle, abs=1e-12)
    assert after.reference_speed == 1.0
    grounds = [0.0, 0.015, -0.01, 0.02, 0.0, -0.015, 0.01, -0.02] * 4
    speeds = {}
    for name, st in (("raibert", after), ("fixed", None)):
        v, y, ok = 1.0, 0.35, 0
        for g in grounds:
            if st is None:
                angle = command.angle  # the fixed-point angle, held
            else:
                c, st = step(
                    table, st, v, y, None
                )  # blind: the apex height above z = 0, as measured
                angle = c.angle
            s = stride(v / vs, y / l0, angle, r.R, r.cof, ground=g / l0)
            if not s.ok:
                break
            ok += 1
            v, y = s.apex_speed * vs, s.apex_height * l0
        speeds[name] = (ok, v)
    assert speeds["raibert"][0] == len(grounds) and abs(speeds["raibert"][1] - 1.0) < 0.2, speeds
    assert speeds["fixed"][0] < len(grounds) or abs(speeds["fixed"][1] - 1.0) > abs(
        speeds["raibert"][1] - 1.0
    )
