"""The deadbeat policy in the robustness study: its strides on raised and lowered levels
are the scalar stride map's with the ground input, at the angle and thrust its schedule
has where the foot meets the level (found here by brentq on the schedule, np.interp
between its knots); they return to the nominal apex above each new level; its runs start
at the nominal apex; pushes keep the schedule's clock; the command's --policies."""

import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from slip_ros.cli import main as cli_main
from slip_ros.model.outcome import Outcome
from slip_ros.model.robot import PAPER_ROBOT
from slip_ros.model.stride import stride
from slip_ros.planning.table import LookupTable
from slip_ros.resources import DEFAULT_TABLE, config_file
from slip_ros.studies import robustness as rb

R, COF = PAPER_ROBOT.R, PAPER_ROBOT.cof


@pytest.fixture(scope="module")
def table():
    return LookupTable.load(str(config_file(DEFAULT_TABLE)))


def _traced(table, **kw):
    base = dict(runs=6, strides=10, amplitudes=(0.3,), pushes=(), noise=(), terrain="levels")
    base.update(kw)
    s = rb.StudySettings(variants=(("deadbeat", False),), **base)
    study = rb.Study(s, table)
    log = []
    rows = study.run(trace=lambda d: log.append({k: np.copy(v) for k, v in d.items()}))
    return study, rows, log


def test_strides_on_raised_and_lowered_levels_are_the_scalar_maps(table):
    study, rows, log = _traced(table)
    db = study.deadbeat
    v0, y0 = db.speed, db.height
    assert rows[0].survival == 1.0
    assert log[0]["v"][0] == v0 and log[0]["Y"][0] == y0  # its runs start at its nominal apex
    last = {}
    ups = downs = 0
    for d in log:
        for i, run in enumerate(d["run"]):
            G, Y, v = float(d["ground"][i]), float(d["Y"][i]), float(d["v"][i])
            g, u = float(d["gamma"][i]), float(d["thrust"][i])
            # the angle and thrust of the schedule where the foot meets this level
            s = db.schedule([v])
            T, A, U = s.time[0], s.angle[0], s.thrust[0]

            def foot(t, Y=Y, G=G, T=T, A=A):
                return Y - 0.5 * t * t - math.cos(np.interp(t, T, A)) - G

            t = brentq(foot, 1e-9, 5.0, xtol=1e-14)
            assert abs(g - np.interp(t, T, A)) < 1e-9 and abs(u - np.interp(t, T, U)) < 1e-9
            ref = stride(v, Y, g, R, COF, u, G)
            assert ref.outcome is Outcome.OK
            assert abs(ref.apex_speed - d["next_v"][i]) < 1e-8
            assert abs(ref.apex_height - d["next_Y"][i]) < 1e-8
            assert abs(ref.apex_x + d["x"][i] - d["next_x"][i]) < 1e-8
            # back at the nominal apex above the new level (the knots are 0.025 l0 apart)
            assert abs(ref.apex_speed - v0) < 1e-3 and abs(ref.apex_height - G - y0) < 1e-3
            change = G - last.get(run, 0.0)
            ups += change > 0.05
            downs += change < -0.05
            last[run] = G
    assert ups >= 10 and downs >= 10


def test_pushed_strides_keep_the_schedule_of_the_apex_before_the_push(table):
    """A push at the apex: the stride from the new arc's apex, ta = dvz after the push (in
    the past for a push down), its leg on the schedule of the apex the policy answered
    (the speed before the push) on that apex's clock."""
    study, _, log = _traced(table, amplitudes=(), pushes=(0.5,), runs=30, strides=12)
    db, s = study.deadbeat, study.settings
    size = 0.5 / PAPER_ROBOT.velocity_scale
    before = {}
    checked = 0
    for d in log:
        rng = np.random.default_rng([s.seed, 11, int(d["stride"])])  # the study's draws
        rng.standard_normal((s.runs, 3))
        w = rng.random((s.runs, 2))
        for i, run in enumerate(d["run"]):
            if d["pushed"][i] and d["code"][i] < 0:
                v_old = before.get(run, db.speed)
                ta = size * math.sin(2 * math.pi * w[run, 1])
                sched = db.schedule([v_old])
                T, A = sched.time[0], sched.angle[0]

                def foot(t, Y=float(d["Y"][i]), T=T, A=A, ta=ta):
                    return Y - 0.5 * t * t - math.cos(np.interp(t + ta, T, A))

                t = brentq(foot, max(-ta, 0.0) + 1e-9, 5.0, xtol=1e-14)
                assert abs(d["gamma"][i] - np.interp(t + ta, T, A)) < 1e-9
                checked += 1
            before[run] = d["next_v"][i]
    assert checked >= 5


def test_the_command_runs_the_policies_it_is_given(capsys):
    code = cli_main(
        [
            "robustness",
            "--no-progress",
            "--policies",
            "deadbeat,raibert",
            "--terrain",
            "levels",
            "--runs",
            "3",
            "--strides",
            "20",
            "--amplitudes",
            "0,0.4",
            "--pushes",
            "",
            "--noise",
            "",
            "--json",
            "--jobs",
            "1",
        ]
    )
    out = capsys.readouterr()
    assert code == 0, out.err
    doc = json.loads(out.out)
    assert {r["policy"] for r in doc["results"]} == {"deadbeat", "raibert"}
    by = {(r["policy"], r["amplitude"]): r for r in doc["results"]}
    assert by[("deadbeat", 0.4)]["survival"] == 1.0 and by[("raibert", 0.4)]["survival"] < 1.0
    assert doc["settings"]["deadbeat_speed"] == rb.DEADBEAT_SPEED


@pytest.mark.parametrize(
    "args, words",
    [
        (["--policies", "deadbeat,foo"], "--policies 'foo': not one of"),
        (["--policies", ""], "--policies is empty"),
        (["--deadbeat-speed", "0.5"], "--deadbeat-speed 0.5: must lie in [1, 5] m/s"),
        (["--deadbeat-height", "0.3"], "--deadbeat-height 0.3: must lie in"),
    ],
)
def test_bad_policy_options_are_one_line_errors(capsys, args, words):
    code = cli_main(["robustness", "--no-progress", *args])
    out = capsys.readouterr()
    assert code == 2 and out.out == ""
    assert out.err.count("\n") == 1 and words in out.err, out.err


def _face_by_scan(hits, i, amp, T, A, v, n=100_001):
    """Whether the foot, its angle np.interp on the schedule's knots (None: held at
    ``A``, a number), meets a face: a dense scan of its path over the run's blocks."""
    t = np.linspace(0.0, float(T[-1]) + 0.3 if T is not None else 3.0, n)
    a = np.interp(t, T, A) if T is not None else np.full(n, A)
    fx, fy = hits.x[i] + v * t + np.sin(a), hits.y[i] - 0.5 * t * t - np.cos(a)
    ground = hits.terrains.height(np.full(n, hits.run[i]), amp, fx)
    k = int(np.argmax(fy <= ground))
    # the ground jumped above the foot at an edge: a face
    return bool(ground[k] != ground[k - 1] and fy[k - 1] - 1e-6 <= ground[k])


def test_face_hits_against_a_scan_of_the_foot_path(table):
    """faces.face_hits per lane against a dense scan of each foot's path (the schedule's
    angle by np.interp on its knots; the fixed angle held), and the rates it measures:
    the schedule meets faces about as often as its fixed angle (it turns the leg back by
    about a degree over the fall), some 0.45 A per stride over 0.5 l0 blocks."""
    db = rb.Study(rb.StudySettings(variants=(("deadbeat", False),)), table).deadbeat
    d = db.design
    amp = 0.2
    hits = rb.face_hits(d, amp, 0.5, 3000, seed=4)
    s = db.schedule([d.speed])
    T, A = s.time[0], s.angle[0]
    for i in list(np.flatnonzero(hits.schedule)[:15]) + list(range(25)):
        assert hits.schedule[i] == _face_by_scan(hits, i, amp, T, A, d.speed)
        assert hits.fixed[i] == _face_by_scan(hits, i, amp, None, hits.angle, d.speed)
    rate_s, rate_f = hits.schedule.mean(), hits.fixed.mean()
    assert 0.05 < rate_s < 0.15 and abs(rate_s - rate_f) < 0.02
