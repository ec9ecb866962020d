"""The planner's lookup table: plans checked on the scalar stride map, refusals with their
reasons, the file format's validation, and the shipped table."""

import json
import math

import numpy as np
import pytest

from slip_ros.model.batch import stride_batch
from slip_ros.model.robot import PAPER_ROBOT, Robot
from slip_ros.model.stride import stride
from slip_ros.planning.fixed_points import fixed_point_angles
from slip_ros.planning.table import FORMAT, VERSION, LookupTable, PlanError, build_table
from slip_ros.resources import DEFAULT_TABLE, config_file

VS = PAPER_ROBOT.velocity_scale
L0 = PAPER_ROBOT.leg_length
ANGLE_LIMIT = 25.0  # deg: the small table's angle range is +-25 deg

GRID = {
    "speeds": np.round(np.arange(-2.0, 2.0 + 1e-9, 0.25), 10),
    "heights": np.round(np.arange(1.05, 1.5 + 1e-9, 0.05), 10),
    "angles": np.radians(np.arange(-ANGLE_LIMIT, ANGLE_LIMIT + 1e-9, 1.25)),
}


@pytest.fixture(scope="module")
def table():
    return build_table(PAPER_ROBOT, grid=GRID)


def next_apex(speed, height, angle, robot=PAPER_ROBOT):
    """Scalar stride map in SI: (next speed m/s, next height m, toe clearance m)."""
    s = stride(speed / robot.velocity_scale, height / robot.leg_length, angle, robot.R)
    assert s.ok, s.outcome
    return (
        s.apex_speed * robot.velocity_scale,
        s.apex_height * robot.leg_length,
        (s.apex_height - math.cos(s.liftoff_angle)) * robot.leg_length,
    )


@pytest.mark.parametrize(
    "behavior,speed,height,kw,target",
    [
        ("run", 1.0, 0.35, {}, 1.0),
        ("run", -0.8, 0.33, {}, -0.8),
        # exact roots just outside the bracket of the interpolated map (refused before the fix)
        ("run", 1.72, 0.3217, {}, 1.72),
        ("jump", 0.853, 0.3057, {}, 0.0),
        ("reverse", 0.7147, 0.3617, {}, -0.7147),
        ("jump", 1.0, 0.35, {}, 0.0),
        ("reverse", 0.5, 0.35, {}, -0.5),
        ("shuttle", -0.5, 0.32, {}, 0.5),
        ("target", 1.0, 0.35, {"target_speed": 1.3}, 1.3),
        ("target", 1.0, 0.35, {"target_speed": -0.2}, -0.2),
    ],
)
def test_plan_hits_its_target_on_the_scalar_map(table, behavior, speed, height, kw, target):
    plan = table.plan(behavior, speed, height, **kw)
    v1, y1, _ = next_apex(speed, height, plan.angle)
    assert abs(v1 - target) <= 1e-3, f"{behavior}: next apex {v1} m/s, wanted {target}"
    assert plan.next_speed == pytest.approx(v1, abs=1e-3)
    assert plan.next_height == pytest.approx(y1, abs=1e-3)
    assert plan.target_error < 1e-3
    assert abs(math.degrees(plan.angle)) <= ANGLE_LIMIT


def test_run_agrees_with_fixed_points_over_the_table(table):
    """Every in-table apex with a fixed point inside the angle range gets it planned."""
    rng = np.random.default_rng(11)
    for speed, height in zip(
        rng.uniform(-1.9, 1.9, 15) * VS, rng.uniform(1.06, 1.49, 15) * L0, strict=True
    ):
        angles = [
            a
            for a in fixed_point_angles(speed / VS, height / L0, PAPER_ROBOT.R)
            if abs(math.degrees(a)) < ANGLE_LIMIT - 1.0
        ]
        if not angles:
            continue
        plan = table.plan("run", speed, height)
        assert plan.angle == pytest.approx(min(angles, key=abs), abs=1e-5)
        assert abs(next_apex(speed, height, plan.angle)[0] - speed) <= 1e-3


def test_random_apexes_plan_or_refuse_for_a_reason(table):
    """run/jump/reverse from random in-table apexes: each plan hits its target on the
    scalar map; a refusal is because no angle within +-25 deg does it (checked by a
    brute-force scan), never a lost root."""
    rng = np.random.default_rng(5)
    planned, refused = 0, []
    for speed, height in zip(
        rng.uniform(-1.95, 1.95, 30) * VS, rng.uniform(1.051, 1.499, 30) * L0, strict=True
    ):
        for behavior, target in (("run", speed), ("jump", 0.0), ("reverse", -speed)):
            try:
                plan = table.plan(behavior, speed, height)
            except PlanError as e:
                assert e.reason in ("no_angle", "beyond_energy"), str(e)
                assert "on the exact stride map" not in str(e)  # a root lost near its bracket
                refused.append((behavior, speed, height, target, str(e)))
                continue
            planned += 1
            assert abs(next_apex(speed, height, plan.angle)[0] - target) <= 1e-3
    assert planned > 30 and refused
    # brute force for the refusals (batch map, 0.5 deg, just inside the table's range)
    scan = np.radians(np.arange(-ANGLE_LIMIT + 0.5, ANGLE_LIMIT - 0.49, 0.5))
    v = np.array([r[1] for r in refused])[:, None] / VS
    b = stride_batch(v, np.array([r[2] for r in refused])[:, None] / L0, scan, PAPER_ROBOT.R)
    f = np.where(b.ok, b.apex_speed * VS - np.array([r[3] for r in refused])[:, None], np.nan)
    crossing = np.isfinite(f[:, :-1]) & np.isfinite(f[:, 1:]) & (f[:, :-1] * f[:, 1:] < 0)
    for r, c in zip(refused, crossing, strict=True):
        assert not c.any(), (
            f"{r[0]} from ({r[1]:.3f} m/s, {r[2]:.3f} m) refused but a root exists: {r[4]}"
        )


def test_clear_obstacle_clears_at_the_highest_speed(table):
    speed, height, h = 1.0, 0.35, 0.05
    plan = table.plan("clear_obstacle", speed, height, obstacle_height=h)
    v1, _, clearance = next_apex(speed, height, plan.angle)
    assert clearance == pytest.approx(h, abs=1e-4)
    assert v1 > 0 and plan.next_speed == pytest.approx(v1, abs=1e-3)
    # brute force over the table's angles: nothing clears h going faster forwards
    best = -math.inf
    for a in np.radians(np.arange(-ANGLE_LIMIT, ANGLE_LIMIT + 1e-9, 0.5)):
        s = stride(speed / VS, height / L0, a, PAPER_ROBOT.R)
        if s.ok and s.apex_speed > 0 and (s.apex_height - math.cos(s.liftoff_angle)) * L0 >= h:
            best = max(best, s.apex_speed * VS)
    assert best <= v1 + 1e-3
    assert best > v1 - 0.05  # the scan comes close to it


def test_refusals_name_their_reason(table):
    with pytest.raises(PlanError, match="outside the table") as e:
        table.plan("run", 4.0, 0.35)
    assert e.value.reason == "outside_table"
    with pytest.raises(PlanError, match="outside the table") as e:
        table.plan("run", 1.0, 0.5)
    assert e.value.reason == "outside_table"
    with pytest.raises(PlanError, match="more energy") as e:
        table.plan("target", 1.0, 0.35, target_speed=4.0)
    assert e.value.reason == "beyond_energy"
    # reversing from 1 m/s needs about 29.8 deg: outside this table's +-25 deg
    with pytest.raises(PlanError, match=r"-1\.000 m/s") as e:
        table.plan("reverse", 1.0, 0.35)
    assert e.value.reason == "no_angle"
    for kw, behavior in (
        ({}, "target"),
        ({"obstacle_height": -0.1}, "clear_obstacle"),
        ({}, "moonwalk"),
    ):
        with pytest.raises(PlanError) as e:
            table.plan(behavior, 1.0, 0.35, **kw)
        assert e.value.reason == "invalid_request"
    with pytest.raises(PlanError) as e:
        table.plan("run", math.nan, 0.35)
    assert e.value.reason == "invalid_request"


# --- file format ---------------------------------------------------------------------


def _arrays(path):
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def _rewrite(path, arrays, tmp_path, name):
    out = tmp_path / name
    with open(out, "wb") as fh:
        np.savez_compressed(fh, **arrays)
    return out


def _meta(arrays):
    return json.loads(str(arrays["metadata"]))


def test_round_trip(table, tmp_path):
    path = table.save(tmp_path / "t.npz")
    back = LookupTable.load(path)
    assert back.meta == table.meta
    assert back.meta["format"] == FORMAT and back.meta["version"] == VERSION
    for k in ("speeds", "heights", "angles"):
        np.testing.assert_array_equal(getattr(back, k), getattr(table, k))
    for k, m in table.maps.items():
        np.testing.assert_allclose(back.maps[k], m, rtol=1e-6, equal_nan=True)  # stored as float32
    for b, e in table.entries.items():
        np.testing.assert_array_equal(back.entries[b]["angle"], e["angle"])
        np.testing.assert_array_equal(back.entries[b]["friction_ok"], e["friction_ok"])
    assert back.robot.same_as(PAPER_ROBOT)
    p1, p2 = table.plan("run", 1.0, 0.35), back.plan("run", 1.0, 0.35)
    assert p2.angle == pytest.approx(p1.angle, abs=1e-9)


@pytest.mark.parametrize(
    "change,message",
    [
        ("version", "version 99 not supported"),
        ("format", "format 'something.else' is not"),
        ("missing", "missing field 'liftoff_angle'"),
        ("missing_meta", "metadata lacks field 'robot'"),
        ("nan_grid", "grid 'heights' must be finite"),
        ("nan_map", "'friction_ratio' has NaN where the stride succeeded"),
        ("shape", "'next_speed' has shape"),
        ("stiffness", "relative_stiffness"),
    ],
)
def test_load_refuses_bad_files(table, tmp_path, change, message):
    arrays = _arrays(table.save(tmp_path / "good.npz"))
    meta = _meta(arrays)
    if change == "version":
        meta["version"] = 99
    elif change == "format":
        meta["format"] = "something.else"
    elif change == "missing":
        del arrays["liftoff_angle"]
    elif change == "missing_meta":
        del meta["robot"]
    elif change == "nan_grid":
        arrays["heights"] = arrays["heights"].copy()
        arrays["heights"][3] = np.nan
    elif change == "nan_map":
        fr = arrays["friction_ratio"].copy()
        fr[np.unravel_index(np.flatnonzero(np.isfinite(fr))[0], fr.shape)] = np.nan
        arrays["friction_ratio"] = fr
    elif change == "shape":
        arrays["next_speed"] = arrays["next_speed"][:-1]
    elif change == "stiffness":
        meta["relative_stiffness"] = 50.0
    arrays["metadata"] = np.array(json.dumps(meta))
    bad = _rewrite(tmp_path / "x", arrays, tmp_path, f"{change}.npz")
    with pytest.raises(ValueError, match=message.replace("(", r"\(")):
        LookupTable.load(bad)


def test_load_refuses_non_tables(tmp_path):
    junk = tmp_path / "junk.npz"
    for content in (b"not a zip file", np.random.default_rng(1).bytes(4096), b""):
        junk.write_bytes(content)
        with pytest.raises(ValueError, match="is not a lookup table: not an .npz file") as err:
            LookupTable.load(junk)
        assert "pickle" not in str(err.value)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        LookupTable.load(tmp_path / "absent.npz")
    with pytest.raises(ValueError, match="is a directory"):
        LookupTable.load(tmp_path)


def test_check_robot_refuses_another_robot(table):
    table.check_robot(Robot())  # the same robot: accepted
    for other in (Robot(mass=5.0), Robot(stiffness=10000.0), Robot(cof=0.9)):
        with pytest.raises(ValueError, match="lookup table is for .* not for"):
            table.check_robot(other)


def test_shipped_table_is_the_paper_robots():
    table = LookupTable.load(config_file(DEFAULT_TABLE))
    table.check_robot(PAPER_ROBOT)
    assert table.robot.same_as(PAPER_ROBOT)
    assert table.meta["relative_stiffness"] == pytest.approx(PAPER_ROBOT.R, rel=1e-12)
    assert table.meta["cof"] == PAPER_ROBOT.cof
    for behavior, kw, target in (
        ("run", {}, 1.0),
        ("jump", {}, 0.0),
        ("reverse", {}, -1.0),
        ("target", {"target_speed": 1.2}, 1.2),
    ):
        plan = table.plan(behavior, 1.0, 0.35, **kw)
        assert abs(next_apex(1.0, 0.35, plan.angle)[0] - target) <= 1e-3
    run = table.plan("run", 1.0, 0.35)
    assert math.degrees(run.angle) == pytest.approx(6.123, abs=1e-3) and run.feasible
