"""Terrain: where a descending foot meets piecewise-constant ground, against a brute-force
scan of the foot's path (independent of the edge-by-edge solution)."""

import math

import numpy as np
import pytest
from support.reference import world_stride

from slip_ros.model.terrain import Terrain, touchdown_ground


def _scan(terrain, x, y, v, gamma, n=400_001):
    """The ground height where the foot first meets it, by sampling the foot's path
    (None: it hits a step face or starts below ground)."""
    fx0, fy0 = x + math.sin(gamma), y - math.cos(gamma)
    if fy0 <= terrain.height(fx0):
        return None
    t_end = math.sqrt(2 * (fy0 - min(terrain.base, *terrain.heights, 0.0) + 1.0))
    t = np.linspace(0.0, t_end, n)
    fx, fy = fx0 + v * t, fy0 - 0.5 * t * t
    below = fy <= terrain.height(fx)
    k = int(np.argmax(below))
    # a face: the ground jumped above the foot between two samples while the foot was above
    # the ground before -- the foot's height at the crossing is above the lower piece only
    h_before, h_at = terrain.height(fx[k - 1]), terrain.height(fx[k])
    if h_at > h_before and fy[k - 1] - 1e-6 <= h_at:
        return None
    return h_at


@pytest.mark.parametrize("seed", range(6))
def test_random_blocks_against_a_scan_of_the_foot_path(seed):
    rng = np.random.default_rng(100 + seed)
    terrain = Terrain.random_blocks(
        amplitude=0.1, block_length=0.3, length=10.0, seed=seed, start=-5.0
    )
    agree = stumbles = 0
    for _ in range(60):
        x, y = rng.uniform(-3, 3), rng.uniform(1.0, 1.6)
        v, g = rng.uniform(-2, 2), rng.uniform(-0.6, 0.6)
        got = touchdown_ground(terrain, x, y, v, g)
        want = _scan(terrain, x, y, v, g)
        if want is None:
            assert math.isnan(got), (x, y, v, g, got)
            stumbles += 1
        else:
            assert got == pytest.approx(want, abs=1e-12), (x, y, v, g)
            agree += 1
    assert agree > 20 and stumbles > 0


def test_flat_and_single_step_closed_forms():
    flat = Terrain.flat()
    assert touchdown_ground(flat, 0.0, 1.2, 1.0, 0.1) == 0.0
    assert math.isnan(touchdown_ground(flat, 0.0, 0.9, 1.0, 0.1))  # foot below ground at the apex
    up = Terrain.steps([[0.5, 0.05]])
    # the foot starts at x = sin(0.1) and reaches the edge at t = (0.5 - sin 0.1)/v; it lands
    # before it when sqrt(2 (y - cos 0.1)) is shorter
    y, v, g = 1.2, 1.0, 0.1
    t_land = math.sqrt(2 * (y - math.cos(g)))
    t_edge = (0.5 - math.sin(g)) / v
    assert t_land > t_edge  # over the step
    assert touchdown_ground(up, 0.0, y, v, g) == 0.05
    assert touchdown_ground(up, 0.0, y, 0.2, g) == 0.0  # slow: lands before it
    # a step too high to clear: the foot meets its face
    wall = Terrain.steps([[0.5, 0.5]])
    assert math.isnan(touchdown_ground(wall, 0.0, y, v, g))
    # backwards: the foot starts over a piece at -0.05 on [-2, 0) and lands on it; with the
    # piece only 0.2 long it passes its far edge (t = 0.1) and lands beyond, at 0
    assert touchdown_ground(Terrain.steps([[-2.0, -0.05], [0.0, 0.0]]), 0.0, y, -1.0, -0.1) == -0.05
    assert touchdown_ground(Terrain.steps([[-0.2, -0.05], [0.0, 0.0]]), 0.0, y, -1.0, -0.1) == 0.0


def test_bad_terrain_is_refused_with_the_value():
    with pytest.raises(ValueError, match="increase"):
        Terrain.steps([[1.0, 0.1], [0.5, 0.2]])
    with pytest.raises(ValueError, match="finite"):
        Terrain.steps([[1.0, float("nan")]])
    with pytest.raises(ValueError, match="pairs"):
        Terrain.steps([[1.0, 0.1, 3.0]])
    with pytest.raises(ValueError, match="block_length"):
        Terrain.random_blocks(0.1, 0.0, 10.0, seed=1)
    with pytest.raises(ValueError, match="at least"):
        Terrain.random_blocks(0.1, 1e-9, 10.0, seed=1)
    with pytest.raises(ValueError, match="at most"):
        Terrain.random_blocks(0.1, 0.01, 1000.0, seed=1)


def test_yaml_file(tmp_path):
    p = tmp_path / "t.yaml"
    p.write_text("steps: [[1.0, 0.05], [2.0, 0.0]]\n")
    t = Terrain.from_yaml(p)
    assert t.height(0.5) == 0.0 and t.height(1.5) == 0.05 and t.height(2.5) == 0.0
    p.write_text("stairs: []\n")
    with pytest.raises(ValueError, match="steps"):
        Terrain.from_yaml(p)
    with pytest.raises(ValueError, match="No such file"):
        Terrain.from_yaml(tmp_path / "missing.yaml")


def _absolute_reference(v, y, gamma, R, ground):
    """Apex -> next apex with the foot on ground at height ``ground``, integrated in world
    coordinates (no shift of the datum): the tests' world-frame reference (reference.py)."""
    ref = world_stride(v, y, gamma, ground, k_over_m=R)
    return ref.apex_speed, ref.apex_height


@pytest.mark.parametrize("ground", [0.08, -0.12])
def test_the_stride_on_raised_or_lowered_ground_against_a_world_frame_integration(ground):
    from slip_ros.model.stride import stride

    R, v, y, g = 84.1, 0.61, 1.27, 0.1
    s = stride(v, y, g, R, ground=ground)
    v_ref, y_ref = _absolute_reference(v, y, g, R, ground)
    assert s.ok and s.ground == ground
    assert s.apex_speed == pytest.approx(v_ref, abs=1e-9)
    assert s.apex_height == pytest.approx(y_ref, abs=1e-9)
    assert s.touchdown[1] == pytest.approx(ground + math.cos(g), abs=1e-12)
    # energy with the world datum is conserved (no thrust)
    assert s.apex_height + s.apex_speed**2 / 2 == pytest.approx(y + v * v / 2, abs=1e-9)
    # a ground above the apex's reach is a stumble, not an error
    assert stride(v, y, g, R, ground=y + 0.1).outcome.label == "stumble"


def test_simulate_over_steps_and_a_push(tmp_path, capsys):
    """`slip-ros simulate --terrain FILE --push T,DVX,DVZ --json`: the ground under each
    touchdown foot is the file's, the energy with the world datum is conserved over the
    steps (the SLIP is conservative on any level), and a horizontal push in flight adds
    exactly m/2 ((v + dvx)^2 - v^2)."""
    import json

    from slip_ros.cli import main
    from slip_ros.model.robot import PAPER_ROBOT as robot

    path = tmp_path / "steps.yaml"
    path.write_text("steps: [[0.6, 0.02], [1.2, -0.01]]\n")
    assert (
        main(
            [
                "simulate",
                "--terrain",
                str(path),
                "--strides",
                "8",
                "--push",
                "1.0,0.1,0.0",
                "--json",
            ]
        )
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    rows = out["strides"]
    terrain = Terrain.from_yaml(path)
    for r in rows:
        assert r["ground_height"] == terrain.height(r["foot_x"])
        assert r["apex_height"] > 0 and r["outcome"] == "ok"
    assert {r["ground_height"] for r in rows} == {0.0, 0.02, -0.01}
    pushed = [i for i, r in enumerate(rows) if r["push"] is not None]
    assert len(pushed) == 1 and rows[pushed[0]]["push"] == {"time": 1.0, "dvx": 0.1, "dvz": 0.0}
    k = pushed[0]
    before = [r["energy"] for r in rows[:k]]
    after = [r["energy"] for r in rows[k:]]
    assert max(before) - min(before) < 1e-9 and max(after) - min(after) < 1e-9
    v = rows[k - 1]["apex_speed"]
    assert after[0] - before[0] == pytest.approx(
        0.5 * robot.mass * ((v + 0.1) ** 2 - v**2), abs=1e-9
    )
    # the pushed stride starts where the push left the body, later than the apex before
    assert rows[k]["start_time"] <= 1.0
    assert rows[k]["start_speed"] == pytest.approx(v + 0.1, abs=1e-12)


@pytest.mark.parametrize(
    "push, words",
    [("1,2", "three numbers"), ("-1,0,0", "time"), ("1,nan,0", "DVX"), ("1,0,1e9", "DVZ")],
)
def test_bad_push_is_one_line(capsys, push, words):
    from slip_ros.cli import main

    assert main(["simulate", f"--push={push}"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err and "Traceback" not in err


def test_bad_terrain_file_is_one_line(tmp_path, capsys):
    from slip_ros.cli import main

    path = tmp_path / "bad.yaml"
    path.write_text("steps: [[1.0, 0.1], [0.5, 0.2]]\n")
    assert main(["simulate", "--terrain", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "increase" in err and str(path) in err


@pytest.mark.parametrize(
    "steps, words",
    [
        ("[[0.8, 1e300]]", "ground height bound"),
        ("[[1e9, 0.1]]", "extent"),
    ],
)
def test_simulate_terrain_beyond_the_bounds_is_one_line(tmp_path, capsys, steps, words):
    """`slip-ros simulate --terrain` takes the sim's terrain bounds (scaled by l0)."""
    from slip_ros.cli import main

    path = tmp_path / "far.yaml"
    path.write_text(f"steps: {steps}\n")
    assert main(["simulate", "--terrain", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err and "Traceback" not in err
    assert "0000000000" not in err


def test_batch_ground_input_equals_the_scalar_map():
    """stride_batch(..., ground=) against stride(..., ground=) (an independent integration)
    over raised and lowered ground, thrust included; an apex at or below its ground is a
    stumble in both."""
    from slip_ros.model.batch import stride_batch
    from slip_ros.model.stride import stride

    rng = np.random.default_rng(7)
    R = 84.1
    v, y = rng.uniform(-1.5, 1.5, 40), rng.uniform(1.1, 1.6, 40)
    g, gamma = rng.uniform(-0.2, 0.2, 40), rng.uniform(-0.4, 0.4, 40)
    u = rng.uniform(-0.05, 0.05, 40)
    b = stride_batch(v, y, gamma, R, 0.7, u, ground=g)
    for k in range(40):
        s = stride(v[k], y[k], gamma[k], R, 0.7, u[k], ground=g[k])
        assert int(b.outcome[k]) == int(s.outcome), k
        if s.ok:
            assert abs(b.apex_height[k] - s.apex_height) < 1e-9
            assert abs(b.apex_speed[k] - s.apex_speed) < 1e-9
            assert abs(b.td_y[k] - s.touchdown[1]) < 1e-12 and abs(b.lo_y[k] - s.liftoff[1]) < 1e-9
    below = stride_batch(0.6, 1.2, 0.1, R, ground=np.array([1.2, 1.5]))
    at_apex = int(stride(0.6, 1.2, 0.1, R, ground=1.2).outcome)
    assert [int(o) for o in below.outcome] == [at_apex] * 2
    with pytest.raises(ValueError, match="finite"):
        stride_batch(0.6, 1.2, 0.1, R, ground=np.nan)


def test_a_push_acts_on_a_failing_stride():
    """A push in the descending flight of a stride that would fail (a touchdown angle that
    slips) restarts it from the new arc and is kept on it."""
    from slip_ros.model.simulate import simulate

    R = 84.1
    # at 40 deg the foot slips (|tan| > cof 0.7); the push at t = 0.05 acts before touchdown
    plain = simulate(0.6, 1.27, 0.70, R, strides=1, cof=0.7)
    assert plain[0].outcome.label == "slip"
    pushed = simulate(0.6, 1.27, 0.70, R, strides=1, cof=0.7, pushes=[(0.05, 0.3, 0.0)])
    assert pushed[0].push == (0.05, 0.3, 0.0) and pushed[0].start_speed == pytest.approx(0.9)
