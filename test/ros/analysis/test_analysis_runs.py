"""A sim restarted during a recording (sim and recorder as separate processes): its time
starts again at 0; the analysis detects the restart, warns once, and analyses each run
apart instead of interleaving their strides."""

import json
import time
from itertools import pairwise

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from support.domains import any_domain
from support.markers import needs_rclpy
from support.processes import ros_args, run_node
from support.recording import Recording, analyze_json

pytestmark = [pytest.mark.ros, needs_rclpy("the recording")]
# strides of the first and of the restarted sim, in real time: the recorder discovers each
# sim process anew (about a second, more on a loaded machine) and misses what comes before
# (strides, start speed m/s): the restarted sim runs at another speed, so that a stride of
# one run stitched to an apex of the other would show
RUNS = ((10, 1.0), (16, 1.2))


def _sim(env, strides, speed):
    proc = run_node(
        "sim",
        *ros_args(real_time_factor=1.0, max_strides=strides, speed=speed, command_timeout=0.05),
        "--log-level",
        "warn",
        env=env,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    domain = any_domain(1, 100)
    tmp = tmp_path_factory.mktemp("runs")
    with Recording(tmp, domain, bag_name="restarted", stop_timeout=60.0) as recording:
        out = recording.bag
        deadline = time.monotonic() + 30
        while not list(out.glob("*.mcap")) and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(1.0)
        for strides, speed in RUNS:
            _sim(recording.env, strides, speed)
        time.sleep(0.5)
    return out


@pytest.fixture(scope="module")
def analysed(bag):
    return analyze_json(bag, bag.parent / "analysis")


def _apexes_per_run(bag):
    """Apex stamps per run, told apart by the speed each sim ran at (mcap + mcap_ros2)."""
    runs = [[] for _ in RUNS]
    with open(next(bag.glob("*.mcap")), "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, _, _, msg in reader.iter_decoded_messages(topics=["/slip/apex"]):
            k = [abs(msg.twist.twist.linear.x - speed) < 1e-6 for _, speed in RUNS].index(True)
            runs[k].append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
    return [sorted(r) for r in runs]


def test_the_recorder_saw_one_restart(bag):
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    report = json.loads(meta["custom_data"]["slip_ros.recording"])
    assert len(report["clock_restarts"]) == 1


def test_restart_detected_and_runs_apart(bag, analysed):
    s, rows = analysed["summary"], analysed["doc"]["table"]
    assert s["runs"] == 2 and len(s["restarts"]) == 1
    r = s["restarts"][0]
    assert r["run"] == 1 and r["to_s"] < r["from_s"]
    assert analysed["doc"]["runs"] == 2 and analysed["doc"]["restarts"] == s["restarts"]
    # no stride of one run is stitched to an apex of the other
    assert "interrupted" not in s["outcomes"], s["outcomes"]
    assert s["outcomes"] == {"ok": len(rows) - 2, "incomplete": 2}
    per_run = _apexes_per_run(bag)
    assert [sum(1 for q in rows if q["run"] == k) for k in (0, 1)] == [len(a) for a in per_run]
    for k, apexes in enumerate(per_run):
        mine = [q for q in rows if q["run"] == k]
        assert [q["t_s"] for q in mine] == pytest.approx(apexes, abs=1e-9)
        assert mine[-1]["outcome"] == "incomplete"  # each sim stopped mid-stride
        assert all(q["outcome"] == "ok" for q in mine[:-1])
        # every stride of a run at its sim's speed (a fixed point), moving on in x
        assert [q["speed_mps"] for q in mine] == pytest.approx([RUNS[k][1]] * len(mine), abs=1e-6)
        assert all(b["x_m"] > a["x_m"] for a, b in pairwise(mine))
    assert [q["stride"] for q in rows] == list(range(len(rows)))  # numbered over the bag
    assert len(per_run[0]) >= 3 and len(per_run[1]) >= 3


def test_one_warning_line_and_plots_per_run(bag, analysed):
    lines = [x for x in analysed["stderr"].splitlines() if x.strip()]
    restart = [x for x in lines if "restarted" in x]
    assert len(restart) == 1 and "warning:" in restart[0] and str(bag) in restart[0], lines
    assert "2 runs analysed apart" in restart[0] and "column run" in restart[0]
    assert any("restarted" in w for w in analysed["summary"]["warnings"])
    out = analysed["out"]
    for name in ("path_run0.png", "path_run1.png", "apexes.png"):
        assert (out / name).read_bytes()[:4] == b"\x89PNG", name
    assert not (out / "path.png").exists()
    header = (out / "strides.csv").read_text().splitlines()[0].split(",")
    assert header[:2] == ["stride", "run"]
