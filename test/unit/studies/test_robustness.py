"""The robustness study (slip-ros robustness): its terrain touchdown against
model.terrain.touchdown_ground, its strides on raised ground against the scalar solve_ivp
stride map shifted by the ground height, the flat-ground runs of every policy, pushes,
the JSON schema, the input errors and the seeding."""

import json
import math

import numpy as np
import pytest

from slip_ros.cli import main as cli_main
from slip_ros.model.batch import stride_batch
from slip_ros.model.outcome import Outcome
from slip_ros.model.robot import PAPER_ROBOT
from slip_ros.model.stride import stride
from slip_ros.model.terrain import touchdown_ground
from slip_ros.planning.table import LookupTable
from slip_ros.resources import DEFAULT_TABLE, config_file
from slip_ros.studies import robustness as rb

R, COF = PAPER_ROBOT.R, PAPER_ROBOT.cof
VS, L0 = PAPER_ROBOT.velocity_scale, PAPER_ROBOT.leg_length


@pytest.fixture(scope="module")
def table():
    return LookupTable.load(str(config_file(DEFAULT_TABLE)))


def _settings(**kw):
    base = dict(runs=4, strides=50, amplitudes=(0.0,), pushes=(), noise=())
    base.update(kw)
    return rb.StudySettings(**base)


def _traced(settings, table):
    log = []
    rows = rb.Study(settings, table).run(
        trace=lambda d: log.append({k: np.copy(v) for k, v in d.items()})
    )
    return rows, log


# --- terrain ---------------------------------------------------------------------------


def test_block_touchdown_equals_touchdown_ground():
    terr = rb.BlockTerrains(12, 0.5, seed=5)
    terr.ensure(60.0)
    rng = np.random.default_rng(3)
    n = 30000
    run = rng.integers(0, 12, n)
    amp = rng.choice([0.05, 0.1, 0.3], n)
    x = rng.uniform(-3.0, 55.0, n)
    y = rng.uniform(0.7, 1.8, n)
    v = rng.uniform(-2.5, 2.5, n)
    v[:500] = 0.0  # straight down
    gamma = rng.uniform(-0.8, 0.8, n)
    x[500:1000] = 0.5 * rng.integers(0, 100, 500) - np.sin(gamma[500:1000])  # foot on an edge
    G, xl = rb.touchdown_blocks(terr, run, amp, x, y, v, gamma)
    checked = 0
    for r in range(12):
        for a in (0.05, 0.1, 0.3):
            s = (run == r) & (amp == a)
            ref = touchdown_ground(terr.terrain(r, a), x[s], y[s], v[s], gamma[s])
            np.testing.assert_array_equal(np.isnan(G[s]), np.isnan(ref))
            np.testing.assert_array_equal(G[s][~np.isnan(ref)], ref[~np.isnan(ref)])
            checked += s.sum()
    assert checked == n
    # both outcomes occur, and a landing is on the ground it reports, below the fall's start
    assert 0.05 < np.isnan(G).mean() < 0.8
    ok = np.isfinite(G)
    np.testing.assert_allclose(terr.height(run[ok], amp[ok], xl[ok]), G[ok])
    fall = y[ok] - np.cos(gamma[ok]) - G[ok]
    np.testing.assert_allclose(
        xl[ok], x[ok] + np.sin(gamma[ok]) + v[ok] * np.sqrt(2 * fall), atol=1e-12
    )


def test_terrain_is_seeded_and_independent_of_how_far_it_was_drawn():
    a = rb.BlockTerrains(3, 0.5, seed=9)
    a.ensure(2000.0)
    b = rb.BlockTerrains(3, 0.5, seed=9)
    b.ensure(10.0)
    b.ensure(2000.0)
    np.testing.assert_array_equal(a.U, b.U)
    c = rb.BlockTerrains(3, 0.5, seed=10)
    c.ensure(2000.0)
    assert not np.array_equal(a.U, c.U)
    assert np.all(np.abs(a.U) <= 1.0) and abs(a.U.mean()) < 0.05


# --- strides on raised ground: the scalar solve_ivp map shifted by the ground ----------------


@pytest.mark.parametrize(
    "policy, terrain",
    [("table_thrust", "blocks"), ("mirror", "blocks"), ("table_thrust", "levels")],
)
def test_strides_on_terrain_equal_the_scalar_map_shifted_by_the_ground(table, policy, terrain):
    s = _settings(
        runs=6,
        strides=8,
        amplitudes=(0.1,),
        variants=((policy, policy == "table_thrust"),),
        terrain=terrain,
    )
    _, log = _traced(s, table)
    if terrain == "levels":  # stride k on the level 0.1 U[run, k]
        terr = rb.BlockTerrains(6, 1.0, s.seed)
        terr.ensure(20.0)
        for d in log:
            np.testing.assert_array_equal(d["ground"], 0.1 * terr.U[d["run"], d["stride"]])
    compared = thrusts = 0
    for d in log[:6]:
        for i in range(min(3, d["lane"].size)):
            if d["code"][i] >= 0:
                continue
            G = float(d["ground"][i])
            ref = stride(
                float(d["v"][i]),
                float(d["Y"][i]) - G,
                float(d["gamma"][i]),
                R,
                COF,
                thrust=float(d["thrust"][i]),
            )
            assert ref.outcome is Outcome.OK
            assert abs(ref.apex_speed - d["next_v"][i]) < 1e-8
            assert abs(ref.apex_height + G - d["next_Y"][i]) < 1e-8
            assert abs(ref.apex_x + d["x"][i] - d["next_x"][i]) < 1e-8
            compared += 1
            thrusts += abs(d["thrust"][i]) > 1e-4
    assert compared >= 12
    if policy == "table_thrust":
        assert thrusts >= 3  # the thrust is exercised
    grounds = np.concatenate([d["ground"] for d in log])
    assert np.ptp(grounds[np.isfinite(grounds)]) > 0.05  # on different heights


def test_ground_stride_matches_scalar_on_a_step_up_and_down():
    for G in (-0.2, 0.15):
        b = stride_batch(
            np.array([0.7]),
            np.array([1.4]),
            np.array([0.12]),
            R,
            COF,
            np.array([0.02]),
            ground=np.array([G]),
        )
        ref = stride(0.7, 1.4 - G, 0.12, R, COF, thrust=0.02)
        assert abs(b.apex_height[0] - (ref.apex_height + G)) < 1e-9
        assert abs(b.apex_speed[0] - ref.apex_speed) < 1e-9


# --- flat ground ------------------------------------------------------------------------


def test_flat_ground_without_noise_every_policy_survives(table):
    s = _settings(runs=2, strides=400)
    rows = rb.Study(s, table).run()
    by = {(r.policy, r.terrain_known): r for r in rows}
    for p, k in rb.VARIANTS:
        r = by[(p, k)]
        if p == "fixed":
            continue
        assert r.survival == 1.0 and r.median_strides == 400, (p, k, r.faults)
        assert r.energy_drift < 1e-6 if p != "table_thrust" else r.energy_drift < 0.05
    # the run at the fixed point is periodic: mirror and raibert repeat the start apex exactly
    for p in ("mirror", "raibert"):
        assert by[(p, False)].speed_error < 1e-6
    # the table policies' interpolated angles hold the speed to a few mm/s
    for p in ("table", "table_thrust"):
        assert by[(p, True)].speed_error < 0.005
        assert by[(p, True)].survival == by[(p, False)].survival


def test_fixed_angle_is_periodic_then_diverges_at_its_eigenvalue(table):
    """The held fixed-point angle is an unstable fixed point of the apex map (eigenvalue
    1.38 for the paper's robot at 1 m/s, 0.35 m, by central differences on the scalar
    solve_ivp map): the run repeats its apex to 1e-8 for 10 strides, then the error of the
    start (the map's ~1e-13 residual) grows by the eigenvalue per stride until the run
    falls after some 90 strides."""
    from slip_ros.planning.fixed_points import fixed_point_angles

    v, y = 1.0 / VS, 0.35 / L0
    E = y + 0.5 * v * v
    g = min(fixed_point_angles(v, y, R), key=abs)
    h = 1e-5
    lam = (
        stride(v + h, E - 0.5 * (v + h) ** 2, g, R).apex_speed
        - stride(v - h, E - 0.5 * (v - h) ** 2, g, R).apex_speed
    ) / (2 * h)
    assert 1.3 < lam < 1.45
    s = _settings(runs=1, strides=300, variants=(("fixed", False),))
    rows, log = _traced(s, table)
    dev = np.array([abs(d["next_v"][0] - v) if d["lane"].size else np.nan for d in log])
    assert np.nanmax(dev[:10]) < 1e-8
    assert rows[0].survival == 0.0 and 40 < rows[0].median_strides < 200
    k = np.flatnonzero((dev > 1e-8) & (dev < 1e-3))  # the linear growth range
    growth = np.exp(np.polyfit(k, np.log(dev[k]), 1)[0])
    assert abs(growth - lam) < 0.05


def test_push_changes_the_energy_by_the_closed_form(table):
    """A push dv after an apex (vertical speed 0) changes the energy by 1/2 (|v + dv|^2 - |v|^2);
    the mirror rule's conservative stride from the new arc's apex keeps it to the next apex."""
    s = _settings(runs=40, strides=30, pushes=(0.4,), amplitudes=(), variants=(("mirror", False),))
    _, log = _traced(s, table)
    size = 0.4 / VS
    before = {lane: (1.0 / VS, 0.35 / L0) for lane in range(40)}
    pushed = 0
    for d in log:
        # the study's draws: noise, then pushes
        rng = np.random.default_rng([s.seed, 11, int(d["stride"])])
        rng.standard_normal((s.runs, 3))
        w = rng.random((s.runs, 2))
        for i, lane in enumerate(d["lane"]):
            v0, y0 = before[lane]
            if d["pushed"][i]:
                th = 2 * math.pi * w[d["run"][i], 1]
                dvx, dvz = size * math.cos(th), size * math.sin(th)
                assert w[d["run"][i], 0] < rb.PUSH_RATE
                assert abs(d["v"][i] - (v0 + dvx)) < 1e-12
                assert abs(d["Y"][i] - (y0 + 0.5 * dvz**2)) < 1e-12
                if d["code"][i] < 0:
                    e_next = d["next_Y"][i] + 0.5 * d["next_v"][i] ** 2
                    closed = y0 + 0.5 * v0**2 + 0.5 * ((v0 + dvx) ** 2 + dvz**2 - v0**2)
                    assert abs(e_next - closed) < 1e-9
                    pushed += 1
            else:
                assert d["v"][i] == v0 and d["Y"][i] == y0
            before[lane] = (d["next_v"][i], d["next_Y"][i])
    assert pushed >= 30


def test_table_angles_hit_their_targets_on_the_exact_map(table):
    T = rb.TablePolicies(table, 1.0 / VS, 0.05)
    rng = np.random.default_rng(1)
    v, y = rng.uniform(0.4, 0.9, 400), rng.uniform(1.15, 1.7, 400)
    g = T.angle(v, y)
    b = stride_batch(v, y, g, R)
    assert np.percentile(np.abs(b.apex_speed - 1.0 / VS), 90) < 3e-3
    yt = rng.uniform(1.15, 1.6, 400)
    g, u = T.angle_thrust(v, y, yt)
    ok = np.isfinite(g) & (np.abs(u) < 0.05 - 1e-9)
    assert ok.mean() > 0.7
    b = stride_batch(v[ok], y[ok], g[ok], R, thrust=u[ok])
    assert np.percentile(np.abs(b.apex_speed - 1.0 / VS), 90) < 3e-3
    assert np.percentile(np.abs(b.apex_height - yt[ok]), 90) < 3e-3


# --- the command ------------------------------------------------------------------------


def _cli(capsys, *args):
    try:
        code = cli_main(["robustness", "--no-progress", *args])
    except SystemExit as exc:  # argparse's own errors (one line, see robot_args.Parser)
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


def test_json_schema(capsys):
    code, out, err = _cli(
        capsys,
        "--runs",
        "3",
        "--strides",
        "15",
        "--amplitudes",
        "0,0.1",
        "--pushes",
        "0.2",
        "--noise",
        "",
        "--json",
        "--jobs",
        "1",
    )
    assert code == 0, err
    doc = json.loads(out)
    rows = doc["results"]
    assert len(rows) == 2 * len(rb.VARIANTS) + 7  # a push row per policy, the table ones known
    for r in rows:
        for key, kind in (
            ("policy", str),
            ("terrain_known", bool),
            ("amplitude", float),
            ("survival", float),
            ("median_strides", float),
        ):
            assert isinstance(r[key], kind), (key, r)
        assert r["speed_error"] is None or isinstance(r["speed_error"], float)
        assert 0.0 <= r["survival"] <= 1.0 and 0 <= r["median_strides"] <= 15
    assert {r["policy"] for r in rows} == {
        "fixed",
        "mirror",
        "raibert",
        "table",
        "table_thrust",
        "retraction",
        "deadbeat",
    }
    assert {r["amplitude"] for r in rows if r["sweep"] == "terrain"} == {0.0, 0.1}
    assert {(r["policy"], r["terrain_known"]) for r in rows if r["sweep"] == "terrain"} == set(
        rb.VARIANTS
    )
    assert doc["settings"]["runs"] == 3 and doc["settings"]["seed"] == 0


def test_table_and_outputs(capsys, tmp_path):
    code, out, err = _cli(
        capsys,
        "--runs",
        "3",
        "--strides",
        "10",
        "--amplitudes",
        "0.05",
        "--pushes",
        "",
        "--noise",
        "1",
        "--out",
        str(tmp_path / "o"),
        "--jobs",
        "1",
    )
    assert code == 0, err
    assert "survival" in out and "table_thrust (known)" in out
    for name in ("robustness.png", "robustness.csv", "robustness.json"):
        assert (tmp_path / "o" / name).stat().st_size > 100
    lines = (tmp_path / "o" / "robustness.csv").read_text().splitlines()
    assert lines[0].startswith("sweep,policy,terrain_known,amplitude")
    assert len(lines) == 1 + len(rb.VARIANTS) + 7


@pytest.mark.parametrize(
    "args, words",
    [
        (["--runs", "0"], "--runs 0"),
        (["--strides", "20000"], "--strides 20000"),
        (["--runs", "5000", "--strides", "1000"], "at most 2000000"),
        (["--amplitudes", "0.6"], "--amplitudes 0.6"),
        (["--amplitudes", "0.1,x"], "not a number"),
        (["--amplitudes", ""], "--amplitudes is empty"),
        (["--pushes", "-0.1"], "--pushes -0.1"),
        (["--noise", "0"], "--noise 0"),
        (["--block-length", "0"], "--block-length 0"),
        (["--speed", "-1"], "--speed -1"),
        (["--height", "0.2"], "--height 0.2"),
        (["--seed", "-1"], "--seed -1"),
        (["--raibert-gain", "nan"], "--raibert-gain nan"),
        (["--jobs", "999"], "--jobs 999"),
        (["--table", "/nonexistent.npz"], "--table /nonexistent.npz"),
        (["--runs", "2000", "--strides", "1000"], "at most 1e+08"),
        (["--out", "/nonexistent/dir/out"], "directory /nonexistent/dir does not exist"),
        (["--terrain", "hills"], "--terrain"),
        (["--retraction-rate", "-5"], "--retraction-rate -5"),
        (["--retraction-apex", "60"], "--retraction-apex 60"),
    ],
)
def test_bad_values_are_one_line_errors(capsys, args, words):
    code, out, err = _cli(capsys, *args)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and words in err and "Traceback" not in err, err


def test_seed_determines_the_result(table):
    s = _settings(
        runs=12,
        strides=40,
        amplitudes=(0.05,),
        noise=(1.0,),
        variants=(("raibert", False), ("table_thrust", True)),
    )
    a = rb.run_parallel(s, table, jobs=1)
    b = rb.run_parallel(s, table, jobs=2)  # processes do not change it
    assert [x.json_row() for x in a] == [x.json_row() for x in b]
    c = rb.run_parallel(rb.StudySettings(**{**s.__dict__, "seed": 1}), table, jobs=1)
    assert [x.json_row() for x in a] != [x.json_row() for x in c]


# --- swing-leg retraction ----------------------------------------------------------------


def _retraction_scan(terr, run, amp, x, y, v, ga, omega, n=200_001):
    """(t, ground) of the retracting foot's first contact by sampling its path with the
    time-varying angle (None: at or below the ground at the apex, or a step's face)."""
    t_end = math.sqrt(2 * (y - math.cos(rb.ANGLE_LIMIT) + amp)) + 1e-3
    t = np.linspace(0.0, t_end, n)
    s = 1.0 if v >= 0 else -1.0
    g = np.clip(ga - s * omega * t, -rb.ANGLE_LIMIT, rb.ANGLE_LIMIT)
    fx, fy = x + v * t + np.sin(g), y - 0.5 * t * t - np.cos(g)
    ground = terr.height(np.full(n, run), amp, fx)
    below = fy <= ground
    k = int(np.argmax(below))
    if k == 0:
        return None
    if ground[k] != ground[k - 1] and fy[k - 1] - 1e-6 <= ground[k]:  # the ground jumped above it
        return None
    # the contact on the top: linear between the samples
    f0, f1 = fy[k - 1] - ground[k], fy[k] - ground[k]
    return t[k - 1] + (t[k] - t[k - 1]) * f0 / (f0 - f1), ground[k]


def test_retraction_touchdown_against_a_scan_of_the_foot_path():
    terr = rb.BlockTerrains(4, 0.3, seed=2)
    terr.ensure(30.0)
    rng = np.random.default_rng(8)
    n = 80
    run, amp = rng.integers(0, 4, n), np.full(n, 0.15)
    x, y = rng.uniform(0.0, 20.0, n), rng.uniform(1.0, 1.5, n)
    v, ga = rng.uniform(-1.5, 1.5, n), rng.uniform(-0.5, 0.5, n)
    omega = rng.choice([0.0, 0.15, 0.6, 1.5], n)
    t_max = np.sqrt(2 * (y - math.cos(rb.ANGLE_LIMIT) + amp)) + 1e-3
    t, G, out = rb.retraction_touchdown(
        lambda i, fx: terr.height(run[i], amp[i], fx), x, y, v, ga, omega, t_max
    )
    lands = faces = 0
    for i in range(n):
        want = _retraction_scan(terr, run[i], amp[i], x[i], y[i], v[i], ga[i], omega[i])
        if want is None:
            assert out[i] in (1, 2), (i, out[i], t[i])
            faces += out[i] == 2
            continue
        assert out[i] == 0, (i, out[i], want)
        assert abs(t[i] - want[0]) < 1e-5 and G[i] == want[1]
        # the foot is on the ground at the contact, to the bisection's tolerance
        g = rb.retraction_angle(ga[i], omega[i], v[i], t[i])
        assert abs(y[i] - 0.5 * t[i] ** 2 - math.cos(g) - G[i]) < 1e-10
        foot = np.array([x[i] + v[i] * t[i] + math.sin(g)])
        assert terr.height(np.array([run[i]]), amp[i], foot)[0] == G[i]
        lands += 1
    assert lands > 30 and faces > 3


def test_retraction_step_down_lands_steeper_and_later():
    """On a flat level: a lower ground means a later contact and a leg turned further back."""
    y, v, ga, w = 1.3, 0.6, 0.3, 0.15
    t, G, out = rb.retraction_touchdown(
        lambda i, fx: np.array([-0.2, 0.0, 0.2])[i], np.zeros(3), y, v, ga, w, 2.0
    )
    assert np.all(out == 0) and t[0] > t[1] > t[2]
    g = rb.retraction_angle(ga, w, v, t)
    assert g[0] < g[1] < g[2] < ga
    np.testing.assert_allclose(y - 0.5 * t**2 - np.cos(g), [-0.2, 0.0, 0.2], atol=1e-10)


@pytest.mark.parametrize("terrain", ["levels", "blocks"])
def test_retraction_strides_equal_the_scalar_map_shifted_by_the_ground(table, terrain):
    s = _settings(
        runs=6, strides=6, amplitudes=(0.1,), variants=(("retraction", False),), terrain=terrain
    )
    _, log = _traced(s, table)
    study = rb.Study(s, table)
    ga, w = study.gamma_apex, study.omega
    assert w == rb.RETRACTION_RATE and 0.2 < ga < 0.7
    compared = 0
    for d in log[:5]:
        for i in range(min(3, d["lane"].size)):
            if d["code"][i] >= 0:
                continue
            G, Y, g = float(d["ground"][i]), float(d["Y"][i]), float(d["gamma"][i])
            # the touchdown angle is the retracting leg's at the foot's contact with that ground
            t = (ga - g) / w if d["v"][i] >= 0 else (g + ga) / w  # mirrored running in -x
            assert abs(Y - 0.5 * t * t - math.cos(g) - G) < 1e-9
            ref = stride(float(d["v"][i]), Y - G, g, R, COF)
            assert ref.outcome is Outcome.OK
            assert abs(ref.apex_speed - d["next_v"][i]) < 1e-8
            assert abs(ref.apex_height + G - d["next_Y"][i]) < 1e-8
            assert abs(ref.apex_x + d["x"][i] - d["next_x"][i]) < 1e-8
            compared += 1
    assert compared >= 10
    grounds = np.concatenate([d["ground"] for d in log])
    assert np.ptp(grounds[np.isfinite(grounds)]) > 0.05


def test_retraction_without_rotation_is_the_fixed_policy(table):
    s = _settings(
        runs=2,
        strides=150,
        variants=(("fixed", False), ("retraction", False)),
        retraction_rate=0.0,
        retraction_apex=None,
    )
    rows, log = _traced(s, table)
    for d in log:
        n = d["lane"].size // 2
        for key in ("gamma", "next_v", "next_Y", "next_x"):
            np.testing.assert_allclose(d[key][n:], d[key][:n], rtol=0, atol=1e-12)
    assert rows[0].median_strides == rows[1].median_strides < 150  # and it falls as fixed does


def test_retraction_is_seeded(table):
    s = _settings(
        runs=10,
        strides=60,
        amplitudes=(0.2,),
        noise=(2.0,),
        terrain="blocks",
        variants=(("retraction", False),),
    )
    a = rb.run_parallel(s, table, jobs=1)
    b = rb.run_parallel(s, table, jobs=1)
    assert [x.json_row() for x in a] == [x.json_row() for x in b]
    c = rb.run_parallel(rb.StudySettings(**{**s.__dict__, "seed": 3}), table, jobs=1)
    assert [x.json_row() for x in a] != [x.json_row() for x in c]
