"""The planner over known terrain decides each stride as the robustness study does: one
implementation (planning.foothold, planning.policies) called by both.

* the study's own code run on the sim's random terrain (the same blocks) survives 1000
  strides with table and table_thrust known, at the settings the DDS tests use;
* fed the study's apexes, the node's step_on_terrain commands the study's angle, thrust and
  ground at every stride (run = table, hold_energy = table_thrust);
* the foot placement vectorised over many lanes equals it lane by lane, and the sim's
  Terrain as the ground equals the study's block terrains;
* the study's speed deadbeat lands its next apex at the reference speed on the exact map
  (an independent check of the policy the planner now runs).
"""

import math

import numpy as np
import pytest

from slip_ros.model.terrain import BlockGround, touchdown_ground
from slip_ros.nodes.sim.world import parse_terrain
from slip_ros.planning.behaviors import SequencerState
from slip_ros.planning.foothold import FOOT_MARGIN, TerrainGround, choose_foothold
from slip_ros.planning.on_terrain import step_on_terrain
from slip_ros.planning.table import LookupTable
from slip_ros.resources import DEFAULT_TABLE, config_file
from slip_ros.studies import robustness as rb

#: the DDS tests' terrains: the study's blocks (0.5 l0, +-10 % l0 for l0 = 0.275 m) and the
#: issue's second setting (0.727 l0, +-10.9 % l0); 400 m: 1000 strides of ~0.31 m
TERRAINS = ("random:0.0275,0.1375,3,400", "random:0.03,0.2,7,400")


@pytest.fixture(scope="module")
def table():
    return LookupTable.load(str(config_file(DEFAULT_TABLE)))


def _study_on(table, spec, policy, strides):
    """The study (one run, policy known) on the sim's terrain ``spec``: its rows and trace.
    The sim's random blocks start at x = 0 with the study's block length, so the study's
    block k is set to the sim's block k."""
    l0 = table.robot.leg_length
    amplitude, length = (float(v) for v in spec.split(":")[1].split(",")[:2])
    terrain = parse_terrain(spec, l0)
    settings = rb.StudySettings(
        runs=1,
        strides=strides,
        amplitudes=(amplitude / l0,),
        pushes=(),
        noise=(),
        block_length=length / l0,
        variants=((policy, True),),
        seed=0,
    )
    study = rb.Study(settings, table)
    study.terrains.U = (terrain.heights[:-1] / amplitude)[None, :]
    assert study.terrains.terrain(0, amplitude / l0).height(np.array([0.01, 7.3])) == pytest.approx(
        terrain.scaled(1 / l0).height(np.array([0.01, 7.3])), abs=1e-15
    )
    trace = []
    rows = study.run(trace=lambda d: trace.append({k: np.array(v) for k, v in d.items()}))
    return rows, trace, terrain


@pytest.mark.slow
@pytest.mark.parametrize("spec", TERRAINS)
@pytest.mark.parametrize("policy", ["table", "table_thrust"])
def test_the_study_survives_the_sims_terrain(table, spec, policy):
    rows, trace, _ = _study_on(table, spec, policy, 1000)
    assert rows[0].survival == 1.0 and len(trace) == 1000, rows[0]


@pytest.mark.parametrize("spec", TERRAINS)
@pytest.mark.parametrize("behavior, policy", [("run", "table"), ("hold_energy", "table_thrust")])
def test_the_node_commands_the_studys_decision_at_every_stride(table, spec, behavior, policy):
    """Fed the study's apexes (x, height, speed), step_on_terrain commands the study's angle
    (1e-12 rad), thrust (to THRUST_EPSILON) and landing ground; the stride the node
    predicts is the study's next apex (the batch map: 1e-9)."""
    r = table.robot
    vs, l0 = r.velocity_scale, r.leg_length
    _, trace, terrain = _study_on(table, spec, policy, 250)
    ground = TerrainGround(terrain.scaled(1 / l0))
    state, stance = SequencerState(behavior, u_max=r.max_thrust), 0.0
    for d in trace:
        x, y, v = float(d["x"][0]), float(d["Y"][0]), float(d["v"][0])
        command, state, landed = step_on_terrain(
            table, state, v * vs, y * l0, x * l0, None, ground, stance * l0
        )
        assert command.angle == pytest.approx(float(d["gamma"][0]), abs=1e-12), d["stride"]
        assert command.thrust == pytest.approx(float(d["thrust"][0]), abs=1e-9), d["stride"]
        assert landed / l0 == pytest.approx(float(d["ground"][0]), abs=1e-15), d["stride"]
        assert command.plan.next_speed / vs == pytest.approx(float(d["next_v"][0]), abs=1e-9)
        next_y = (command.plan.next_height + landed) / l0
        assert next_y == pytest.approx(float(d["next_Y"][0]), abs=1e-9)
        stance = float(d["ground"][0])


def test_foothold_vectorised_equals_lane_by_lane_and_the_sims_terrain_equals_the_studys(table):
    """choose_foothold over 40 runs' block terrains at once = each lane alone; the same run's
    blocks as a model.terrain.Terrain (TerrainGround) give the same decision; a kept
    landing is on the ground and at the margin a direct computation on the terrain gives."""
    T = rb.BlockTerrains(40, 0.5, seed=5)
    T.ensure(30.0)
    runs, amp = np.arange(40), np.full(40, 0.12)
    rng = np.random.default_rng(2)
    x, y, v = rng.uniform(0.0, 20.0, 40), rng.uniform(1.22, 1.36, 40), rng.uniform(0.5, 0.75, 40)
    policies = rb.TablePolicies(table, 1.0 / table.robot.velocity_scale, 0.05)
    target = 1.27 + T.max_ahead(runs, amp, x, 3.0)

    def decide(ground, xs, ys, vs_, ts):  # lanes are positions in xs, ys, vs_, ts
        return choose_foothold(
            ground,
            np.arange(xs.size),
            xs,
            ys,
            vs_,
            ts,
            0.1,
            lambda i, yb, ytb: policies.plan("table_thrust", vs_[i], yb, ytb),
            lambda i, yb, ytb, g: policies.height_thrust(vs_[i], yb, np.clip(ytb, 1.02, 2.02), g),
        )

    together = decide(BlockGround(T, runs, amp), x, y, v, target)
    assert together.found.sum() >= 30 and np.all(together.margin[together.found] > 0)
    assert np.count_nonzero(together.found & (together.offset > 0)) >= 3  # feet moved
    for i in range(40):
        s = slice(i, i + 1)
        terrain = T.terrain(i, 0.12, 60.0)
        for ground in (BlockGround(T, runs[s], amp[s]), TerrainGround(terrain)):
            d = decide(ground, x[s], y[s], v[s], target[s])
            for key in ("angle", "thrust", "found", "ground", "candidate", "offset"):
                assert getattr(d, key)[0] == getattr(together, key)[i], (i, key)
        if together.found[i]:  # the kept landing, checked on the terrain directly
            a = together.angle[i]
            G = touchdown_ground(terrain, x[i], y[i], v[i], a)
            assert G == together.ground[i]
            land = x[i] + math.sin(a) + v[i] * math.sqrt(2 * (y[i] - math.cos(a) - G))
            k = np.searchsorted(terrain.edges, land, side="right") - 1
            margin = min(land - terrain.edges[k], terrain.edges[k + 1] - land)
            assert margin == pytest.approx(together.margin[i], abs=1e-12)
    assert np.all(together.margin[together.found & (together.offset == 0)] >= FOOT_MARGIN)


@pytest.mark.parametrize(
    "behavior, values",
    [("speed", {"target_speed": 1.4}), ("jump", {}), ("clear_obstacle", {"obstacle_height": 0.06})],
)
def test_the_other_behaviours_over_blocks_land_on_tops_as_predicted(table, behavior, values):
    """A behaviour without a study policy plans its own rule above the ground its foot lands
    on, placed by the same foothold decision: over the study's blocks it runs 60 strides
    (then run) with every foot on a block's top, the next apex as predicted on the scalar
    map (1e-6), and the speed behaviour reaching its target (the thrust recomputed where
    the foot was moved)."""
    from slip_ros.model.stride import stride

    r = table.robot
    vs, l0 = r.velocity_scale, r.leg_length
    terrain = parse_terrain(TERRAINS[0], l0)
    scaled = terrain.scaled(1 / l0)
    ground = TerrainGround(scaled)
    state = SequencerState(behavior, u_max=r.max_thrust, **values)
    speed, height, x, liftoff, stance, labels, speeds = 1.0, 0.35, 0.0, None, 0.0, [], []
    for k in range(60):
        command, state, landed = step_on_terrain(
            table, state, speed, height, x, liftoff, ground, stance
        )
        G = touchdown_ground(scaled, x / l0, height / l0, speed / vs, command.angle)
        assert G * l0 == landed, k  # a top, not a face
        s = stride(speed / vs, height / l0, command.angle, r.R, r.cof, command.thrust, G)
        assert s.ok, (k, s.outcome)
        assert command.plan.next_speed == pytest.approx(s.apex_speed * vs, abs=1e-6)
        assert command.plan.next_height + landed == pytest.approx(s.apex_height * l0, abs=1e-6)
        labels.append(command.behavior)
        speed, height, liftoff = s.apex_speed * vs, s.apex_height * l0, s.liftoff_angle
        stance, x = landed, x + s.apex_x * l0
        speeds.append(speed)
    assert labels[0] == behavior and labels[-1] == "run", labels
    if behavior == "speed":  # a moved final stride misses: the leg goes on to it
        reached = labels.index("run") - 1
        assert abs(speeds[reached] - 1.4) < 1e-3, list(zip(labels, speeds, strict=False))
        assert abs(np.median(speeds[reached:]) - 1.4) < 5e-3, list(
            zip(labels, speeds, strict=False)
        )
