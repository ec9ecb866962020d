"""Offline bag analysis on a bag recorded by a real scripted demo (sim + planner +
recorder over DDS): behaviours, jump/reverse/shuttle physics, the thrust behaviours
speed and height reaching the requested apex, periodicity, residuals, outputs, and bad
input (missing, not MCAP, truncated, without /slip/apex)."""

import csv
import json
import math
import os
import random
import subprocess
import sys
from itertools import pairwise

import numpy as np
import pytest
from support.domains import any_domain
from support.markers import needs_rclpy
from support.recording import demo_bag

from slip_ros.analysis.events import read_events
from slip_ros.analysis.strides import reconstruct
from slip_ros.bag import BagError, BagReader, BagWriter
from slip_ros.cli import analyze
from slip_ros.model.robot import Robot
from slip_ros.model.stride import stride

os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
pytestmark = [pytest.mark.ros, needs_rclpy("the demo bag")]

SCRIPT = "run:4,jump:3,run:3,reverse:3,run:3,shuttle:4,run:3,speed=2.0:5,height=0.45:5"
EXPECTED = [
    "run",
    "jump",
    "run",
    "reverse",
    "run",
    "shuttle",
    "run",
    "speed",
    "run",
    "height",
    "run",
]
TARGETS = {"speed": (2.0, None), "height": (None, 0.45)}  # m/s, m asked of the planner
ROBOT = Robot()
G = ROBOT.gravity


def _env():
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(any_domain(1, 100))
    env["AMENT_PREFIX_PATH"] = sys.prefix
    return env


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    return demo_bag(tmp_path_factory.mktemp("analysis") / "demo", SCRIPT, _env())


@pytest.fixture(scope="module")
def full(bag):
    """The analysis CLI in a fresh interpreter (plots included); ROS must stay unloaded."""
    out = bag.parent / "analysis_out"
    code = (
        "import sys; from slip_ros.cli import main; rc = main(sys.argv[1:]); "
        "print('rclpy loaded' if 'rclpy' in sys.modules else 'rclpy not loaded', file=sys.stderr); "
        "sys.exit(rc)"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code, "analyze", str(bag), "--json", "--out", str(out)],
        env=_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    return {
        "summary": json.loads(proc.stdout),
        "stderr": proc.stderr,
        "out": out,
        "doc": json.loads((out / "analysis.json").read_text()),
    }


@pytest.fixture(scope="module")
def rows(full):
    return full["doc"]["table"]


def _collapse(labels):
    out = []
    for b in labels:
        if not out or out[-1] != b:
            out.append(b)
    return out


def _ok(rows):
    return [r for r in rows if r["outcome"] == "ok"]


def test_ros_free_and_summary(full, bag):
    assert "rclpy not loaded" in full["stderr"]
    s = full["summary"]
    reader = BagReader(bag)
    assert s["topics"] == dict(sorted(reader.message_counts.items()))
    assert s["strides"] == reader.message_counts["/slip/apex"]
    assert s["recovered"] is False and s["errors"] == [] and s["warnings"] == []
    assert s["outcomes"]["ok"] == s["strides"] - 1 and s["outcomes"]["incomplete"] == 1
    assert s["behaviors"]["jump"] == 2 and s["behaviors"]["reverse"] == 1
    assert s["robot"]["source"].startswith("the paper's robot")
    implied = s["robot"]["implied_by_bag"]
    for name in ("mass", "stiffness", "leg_length", "gravity", "cof"):
        assert implied[name]["value"] == pytest.approx(getattr(ROBOT, name), rel=1e-9)


def test_behaviours_in_order(full, rows):
    labels = [r["behavior"] for r in rows]
    assert _collapse(labels) == EXPECTED
    switches = full["summary"]["switches"]
    assert [(w["from"], w["to"]) for w in switches] == list(pairwise(EXPECTED))
    for w in switches:
        assert rows[w["stride"]]["behavior"] == w["to"] != rows[w["stride"] - 1]["behavior"]
        assert rows[w["stride"]]["t_s"] == w["t_s"]


def test_jump_puts_all_energy_in_height(rows):
    k = next(i for i, r in enumerate(rows) if r["behavior"] == "jump")
    r = rows[k]
    energy_height = r["height_m"] + r["speed_mps"] ** 2 / (2 * G)
    assert abs(r["next_speed_mps"]) < 0.01
    assert r["next_height_m"] == pytest.approx(energy_height, abs=1e-3)
    # the mirror stride after it brings the body back to the apex before the jump
    back = rows[k + 1]
    assert back["behavior"] == "jump" and back["touchdown_deg"] == pytest.approx(
        -r["liftoff_deg"], abs=1e-9
    )
    assert back["next_speed_mps"] == pytest.approx(r["speed_mps"], abs=1e-6)
    assert back["next_height_m"] == pytest.approx(r["height_m"], abs=1e-6)


def test_reverse_then_backwards(rows):
    k = next(i for i, r in enumerate(rows) if r["behavior"] == "reverse")
    r = rows[k]
    assert r["speed_mps"] > 0.5
    assert r["next_speed_mps"] == pytest.approx(-r["speed_mps"], abs=1e-4)
    after = []
    for q in rows[k + 1 :]:
        if q["behavior"] != "run" or q["outcome"] != "ok":
            break
        after.append(q)
    assert len(after) >= 2
    for q in after:
        assert q["speed_mps"] < 0 and q["next_speed_mps"] < 0 and q["touchdown_deg"] < 0
        nxt = rows[q["stride"] + 1]
        assert nxt["x_m"] < q["x_m"]  # moves backwards


def test_periodicity(full, rows):
    stretches = full["summary"]["stretches"]
    shuttle = [s for s in stretches if s["behavior"] == "shuttle"]
    assert shuttle and all(s["periodicity"] == "2nd-order" for s in shuttle)
    runs = [s for s in stretches if s["behavior"] == "run"]
    assert len(runs) == EXPECTED.count("run") and all(s["periodicity"] == "1st-order" for s in runs)
    # independently from the table: shuttle apexes alternate +v, -v and return after two
    sh = [r for r in _ok(rows) if r["behavior"] == "shuttle"]
    for a, b in pairwise(sh):
        assert b["speed_mps"] == pytest.approx(-a["speed_mps"], abs=1e-5)
        assert b["next_speed_mps"] == pytest.approx(a["speed_mps"], abs=1e-6)
        assert b["next_height_m"] == pytest.approx(a["height_m"], abs=1e-6)
    for r in _ok(rows):
        if r["behavior"] == "run":
            assert r["next_speed_mps"] == pytest.approx(r["speed_mps"], abs=1e-6)
            assert r["next_height_m"] == pytest.approx(r["height_m"], abs=1e-6)
            assert r["period"] == 1 and r["area"] == "2/3"


def test_speed_and_height_reach_the_requested_apex(full, rows):
    """speed=2.0 and height=0.45 with the thrust: the analysis finds where each behaviour
    settles (in the run after it), at the speed or height asked of the planner, with the
    other one kept, and that the behaviour's final apex is that apex; the energy each
    gave is m g dz + m d(v^2)/2 of its start and final apexes."""
    segs = [g for g in full["summary"]["behavior_targets"] if g["behavior"] in TARGETS]
    assert [g["behavior"] for g in segs] == ["speed", "height"]
    for g in segs:
        want_v, want_z = TARGETS[g["behavior"]]
        first, last = rows[g["first_stride"]], rows[g["last_stride"]]
        st = g["steady"]
        assert g["reached"] is True and st["period"] == 1 and st["in_next_behavior"]
        assert st["strides_to_settle"] == g["strides"] >= 1 and g["thrust_strides"] >= 1
        apex = st["apexes"][0]
        assert apex["speed_mps"] == pytest.approx(
            want_v if want_v else first["speed_mps"], abs=1e-3
        )
        assert apex["height_m"] == pytest.approx(want_z if want_z else first["height_m"], abs=1e-3)
        e0 = ROBOT.mass * (G * first["height_m"] + 0.5 * first["speed_mps"] ** 2)
        e1 = ROBOT.mass * (G * last["next_height_m"] + 0.5 * last["next_speed_mps"] ** 2)
        assert g["energy_change_J"] == pytest.approx(e1 - e0, rel=1e-9) and e1 - e0 > 1.0
        for r in rows[g["first_stride"] : g["last_stride"] + 1]:
            if r["thrust"]:  # off the conservative Fig. 7 map
                assert r["area"] == "" and r["line"] == ""
            else:
                assert r["area"] != ""
            assert abs(r["residual_speed_mps"]) <= 1e-6 and abs(r["residual_height_m"]) <= 1e-6
    per = full["summary"]["energy"]["per_behavior"]
    assert per["speed"]["energy_change_J"] > 1.0 and per["height"]["energy_change_J"] > 1.0
    assert (
        per["speed"]["thrust_strides"] >= 1 and 0 < per["speed"]["thrust_max"] <= ROBOT.max_thrust
    )


def test_residuals_against_an_independent_stride_map(rows):
    ok = _ok(rows)
    for r in ok:
        assert abs(r["residual_speed_mps"]) <= 1e-6 and abs(r["residual_height_m"]) <= 1e-6
    # the scalar solve_ivp map (another integrator than the analyzer's batch map)
    vs, l0 = ROBOT.velocity_scale, ROBOT.leg_length
    for r in [ok[0]] + [q for q in ok if q["behavior"] in ("jump", "reverse", "shuttle")][:4]:
        s = stride(
            r["speed_mps"] / vs, r["height_m"] / l0, math.radians(r["touchdown_deg"]), ROBOT.R
        )
        assert r["next_speed_mps"] == pytest.approx(s.apex_speed * vs, abs=1e-6)
        assert r["next_height_m"] == pytest.approx(s.apex_height * l0, abs=1e-6)
        assert r["residual_speed_mps"] == pytest.approx(
            r["next_speed_mps"] - s.apex_speed * vs, abs=1e-9
        )
        assert r["friction_model"] == pytest.approx(s.friction_ratio, rel=1e-6)
        assert r["friction_measured"] <= r["friction_model"] + 1e-9
        assert r["stance_time_s"] == pytest.approx(s.stance_time * ROBOT.time_scale, abs=2e-9)


def test_outputs_written(full, rows):
    out = full["out"]
    with open(out / "strides.csv", newline="") as f:
        table = list(csv.DictReader(f))
    assert len(table) == len(rows) == full["summary"]["strides"]
    assert float(table[3]["next_speed_mps"]) == rows[3]["next_speed_mps"]  # full precision
    assert table[-1]["outcome"] == "incomplete" and table[-1]["next_speed_mps"] == ""
    for name in ("path.png", "apexes.png", "behavior_map.png"):
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000, name


def test_robot_mismatch_is_reported(bag, tmp_path, capsys):
    rc = analyze.main([str(bag), "--json", "--no-plots", "--mass", "4.4", "--out", str(tmp_path)])
    s = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert s["largest_residual"]["residual_speed_mps"] > 1e-4
    assert any(w.startswith("large residuals") for w in s["warnings"])
    assert any("robot mismatch" in w and "mass" in w for w in s["warnings"])
    # the robot the motion implies fits it again
    rc = analyze.main(
        [
            str(bag),
            "--json",
            "--no-plots",
            "--mass",
            "4.4",
            "--robot-from-bag",
            "--out",
            str(tmp_path),
        ]
    )
    s = json.loads(capsys.readouterr().out)
    assert rc == 0 and s["robot"]["source"] == "implied by the bag" and s["warnings"] == []
    assert s["robot"]["assumed"]["mass"] == pytest.approx(4.0, rel=1e-9)
    assert s["largest_residual"]["residual_speed_mps"] <= 1e-6


def _one_line_error(err: str, *needles):
    lines = [x for x in err.splitlines() if "error:" in x]
    assert len(lines) == 1, err
    for n in needles:
        assert n in lines[0], lines[0]


def test_missing_and_not_mcap(tmp_path, capsys):
    missing = tmp_path / "nope"
    assert analyze.main([str(missing), "--no-plots"]) == 2
    _one_line_error(capsys.readouterr().err, str(missing), "does not exist")
    junk = tmp_path / "junk.mcap"
    junk.write_text("this is not a bag\n")
    assert analyze.main([str(junk), "--no-plots"]) == 2
    _one_line_error(capsys.readouterr().err, str(junk), "not an MCAP file")
    assert not (tmp_path / "junk_analysis").exists()


def test_truncated_copy_is_recovered(bag, rows, tmp_path, capsys):
    src = next(bag.glob("*.mcap"))
    cut = tmp_path / "cut.mcap"
    data = src.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    rc = analyze.main([str(cut), "--json", "--no-plots"])
    captured = capsys.readouterr()
    s = json.loads(captured.out)
    assert rc == 0
    assert "truncated" in captured.err and "recovered" in captured.err
    assert s["recovered"] is True and "recovered" in s["recovery"]
    assert 0 < s["strides"] < len(rows)
    part = json.loads((tmp_path / "cut_analysis" / "analysis.json").read_text())["table"]
    assert part[-1]["outcome"] == "incomplete"
    for a, b in zip(part[:-1], rows, strict=False):  # what was recovered is the same run
        assert a["outcome"] == b["outcome"] == "ok"
        assert a["next_speed_mps"] == b["next_speed_mps"] and a["behavior"] == b["behavior"]


def test_bag_without_apex(bag, tmp_path, capsys):
    reader = BagReader(bag)
    keep = [n for n in reader.topics if n != "/slip/apex"]
    out = tmp_path / "noapex"
    with BagWriter(out, [reader.topics[n] for n in keep]) as w:
        for m in reader.messages(keep):
            w.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns, m.sequence)
    rc = analyze.main([str(out), "--json"])
    captured = capsys.readouterr()
    _one_line_error(captured.err, str(out), "/slip/apex", "cannot reconstruct strides")
    s = json.loads(captured.out)
    assert rc == 0 and s["strides"] == 0  # the path is still analysed
    assert (tmp_path / "noapex_analysis" / "path.png").is_file()
    assert s["topics"]["/slip/state"] == reader.message_counts["/slip/state"]
    # a bag with nothing to analyse at all
    empty = tmp_path / "markers_only"
    with BagWriter(empty, [reader.topics["/slip/markers"]]) as w:
        for m in reader.messages(["/slip/markers"]):
            w.write(m.topic, m.data, m.log_time_ns)
    assert analyze.main([str(empty), "--no-plots"]) == 1
    _one_line_error(capsys.readouterr().err, "/slip/apex")


def test_reconstruct_api(bag):
    ev = read_events(BagReader(bag))
    table = reconstruct(ev, ROBOT)
    assert len(table) == len(ev.apex)
    ok = table.ok
    v = table.column("speed_mps")
    # the batch prediction equals recorded - residual
    nxt = table.column("next_speed_mps")[ok]
    assert np.allclose(
        table.model_next_speed[ok], nxt - table.column("residual_speed_mps")[ok], atol=1e-15
    )
    assert np.all(np.isfinite(v))


@pytest.mark.parametrize(
    "junk",
    [
        bytes(random.Random(7).randrange(256) for _ in range(4096)),
        b"rosbag2_bagfile_information: [1, 2\n  version: {\n",
        b"rosbag2_bagfile_information:\n  version: 9\n",
    ],
)
def test_unreadable_metadata(bag, rows, tmp_path, capsys, junk):
    copy = tmp_path / "copy"
    copy.mkdir()
    for f in bag.glob("*.mcap"):
        (copy / f.name).write_bytes(f.read_bytes())
    meta = copy / "metadata.yaml"
    meta.write_bytes(junk)
    with pytest.raises(BagError) as e:  # readers that need the metadata: one line
        BagReader(copy)
    assert str(e.value).startswith(f"{meta}: unreadable (") and "\n" not in str(e.value)
    rc = analyze.main([str(copy), "--json", "--no-plots"])
    captured = capsys.readouterr()
    _one_line_error(captured.err, str(meta), "unreadable", "analysing the .mcap file(s) without it")
    s = json.loads(captured.out)
    assert rc == 0 and s["strides"] == len(rows)  # analysed from the .mcap all the same
    assert any(str(meta) in e for e in s["errors"])
    # nothing beside it to read
    for f in copy.glob("*.mcap"):
        f.unlink()
    assert analyze.main([str(copy), "--no-plots"]) == 2
    _one_line_error(capsys.readouterr().err, str(meta), "unreadable", "no .mcap file")


def test_a_run_recorded_again_after_the_first(bag, rows, tmp_path, capsys):
    """The demo's messages written twice in a row, as a sim restarted under a running
    planner would: the second run without the planner's first /slip/behavior (a latched
    message is not sent again), so its first strides keep the behaviour in force."""
    reader = BagReader(bag)
    msgs = list(reader.messages())
    first_apex = min(m.log_time_ns for m in msgs if m.topic == "/slip/apex")
    again = [m for m in msgs if not (m.topic == "/slip/behavior" and m.log_time_ns <= first_apex)]
    out = tmp_path / "twice"
    with BagWriter(out, list(reader.topics.values())) as w:
        for m in msgs + again:
            w.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns, m.sequence)
    rc = analyze.main([str(out), "--json", "--no-plots"])
    captured = capsys.readouterr()
    s = json.loads(captured.out)
    assert rc == 0 and s["runs"] == 2 and len(s["restarts"]) == 1
    assert sum("restarted" in x for x in captured.err.splitlines()) == 1
    table = json.loads((tmp_path / "twice_analysis" / "analysis.json").read_text())["table"]
    one, two = [r for r in table if r["run"] == 0], [r for r in table if r["run"] == 1]
    assert len(one) == len(two) == len(rows)
    assert [r["stride"] for r in table] == list(range(2 * len(rows)))
    keys = ("t_s", "x_m", "speed_mps", "height_m", "touchdown_deg", "outcome", "next_speed_mps")
    for a, b, c in zip(rows, one, two, strict=True):
        assert [a[k] for k in keys] == [b[k] for k in keys] == [c[k] for k in keys]
        assert a["behavior"] == b["behavior"]
    first = rows[0]["behavior"]
    lead = next(i for i, r in enumerate(rows) if r["behavior"] != first)
    assert [r["behavior"] for r in two] == [rows[-1]["behavior"]] * lead + [
        r["behavior"] for r in rows[lead:]
    ]
    once = {}
    for r in rows:
        once[r["outcome"]] = once.get(r["outcome"], 0) + 1
    assert s["outcomes"] == {k: 2 * v for k, v in once.items()}
