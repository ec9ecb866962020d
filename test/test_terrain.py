"""Terrain: where a descending foot meets piecewise-constant ground, against a brute-force
scan of the foot's path (independent of the edge-by-edge solution)."""
import math

import numpy as np
import pytest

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
    terrain = Terrain.random_blocks(amplitude=0.1, block_length=0.3, length=10.0, seed=seed, start=-5.0)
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
    assert math.isnan(touchdown_ground(flat, 0.0, 0.9, 1.0, 0.1))          # the foot below ground at the apex
    up = Terrain.steps([[0.5, 0.05]])
    # the foot starts at x = sin(0.1) and reaches the edge at t = (0.5 - sin 0.1)/v; it lands
    # before it when sqrt(2 (y - cos 0.1)) is shorter
    y, v, g = 1.2, 1.0, 0.1
    t_land = math.sqrt(2 * (y - math.cos(g)))
    t_edge = (0.5 - math.sin(g)) / v
    assert t_land > t_edge                                                 # over the step
    assert touchdown_ground(up, 0.0, y, v, g) == 0.05
    assert touchdown_ground(up, 0.0, y, 0.2, g) == 0.0                     # slow: lands before it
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
    with pytest.raises(ValueError, match="at most"):
        Terrain.random_blocks(0.1, 1e-9, 10.0, seed=1)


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
