"""Blind deadbeat over DDS: the planner (``use_terrain:=false``, ``blind_policy:=deadbeat``)
publishes its schedule on /slip/leg_trajectory at every apex, the sim (lock-step, its own
process) follows it over ``random:`` blocks of +-30 % l0 (the anchor's range), 200 strides
with the recorder on: every stride commanded by the trajectory (no fallback, no refused
command, no fault), each on a level of its own, and the bag analysed (slip_ros.analysis)
names /slip/leg_trajectory as the command of all 200 strides.  Also started as a user
starts it, ``ros2 run slip_ros planner --ros-args -p blind_policy:=deadbeat`` beside the sim,
and in real time: /slip/leg shows each schedule's angle in the descent.

The blocks are as long as the nominal stride (apex to apex on flat ground, model.hopper
with the policy's own schedule) and start half a block before its first touchdown, so one
stride lands on each level; the deadbeat stride returns to the nominal apex whatever the
level, so the feet stay near the blocks' middles.  (Blocks not matched to the stride meet
a step's face within tens of strides: with 1.0, 1.25 or 1.5 m blocks, 1 of 10 seeds each
reaches 200 strides, run offline with model.hopper; docs/robustness.md.)

SLOW: measured on this 2-core machine, 13-25 s of wall time for the 200 strides (the
planner's design takes 1 to 5 s at its start), about 30 s for the ros2 run test after the
session's colcon build, 15 s for the real-time one.
"""

import threading
import time

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from support.messages import LATCHED  # noqa: E402
from support.probe import Probe  # noqa: E402
from support.processes import Process, check_exits, ros_args, stop_all  # noqa: E402
from support.recording import Recording  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from slip_ros.analysis.events import read_events  # noqa: E402
from slip_ros.analysis.strides import reconstruct  # noqa: E402
from slip_ros.bag import BagReader  # noqa: E402
from slip_ros.model.hopper import Hopper  # noqa: E402
from slip_ros.model.robot import PAPER_ROBOT  # noqa: E402
from slip_ros.planning.policies import Deadbeat  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]

STRIDES = 200
L0 = PAPER_ROBOT.leg_length
AMPLITUDE = 0.3 * L0  # m: levels uniform in +-30 % l0
SEED = 11
TRAJECTORY = "/slip/leg_trajectory"


def nominal_run():
    """(terrain parameter, start speed m/s, start height m): the policy's nominal apex and
    blocks of its flat stride's length, the first touchdown in the first block's middle."""
    policy = Deadbeat.for_robot(PAPER_ROBOT)
    v, h = policy.speed * PAPER_ROBOT.velocity_scale, policy.height * L0
    tl = Hopper(PAPER_ROBOT, v, h, 0.3).preview_schedule(policy.schedule_si(PAPER_ROBOT, v))
    assert tl.ok
    block = float(tl.apex.x)
    start = float(tl.stride.foot_x * L0 - 0.5 * block)
    length = (STRIDES + 20) * block
    return f"random:{AMPLITUDE!r},{block!r},{SEED},{length!r},{start!r}", v, h


class Reports:
    """The sim's per-stride reports and every WARN/ERROR status on /diagnostics."""

    def __init__(self, node):
        self.lock = threading.Lock()
        self.strides, self.problems, self.commands = [], [], []
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on, 5000)

    def _on(self, msg):
        with self.lock:
            for s in msg.status:
                if s.name == "sim: command":
                    self.commands.append({kv.key: kv.value for kv in s.values})
                if s.name == "sim: stride":
                    self.strides.append(
                        {"message": s.message, **{kv.key: kv.value for kv in s.values}}
                    )
                if ord(s.level) > 0 and s.name != "sim: pacing":
                    self.problems.append((s.name, s.message))


def _sim_args(terrain, v, h):
    return ros_args(
        real_time_factor=0.0,
        state_rate=10.0,
        marker_rate=0.0,
        command_timeout=10.0,
        terrain=terrain,
        speed=v,
        height=h,
        max_strides=STRIDES,
        wait_for_subscribers=3,  # the planner, the recorder and the probe
    )


def _wait_for_sim(sim, reports, planner, timeout=600.0, strides=STRIDES):
    deadline = time.monotonic() + timeout
    while sim.popen.poll() is None:  # on a fault the sim halts: fail at once
        with reports.lock:
            faults = [p for p in reports.problems if p[0] == "sim: stride"]
        assert not faults, (len(reports.strides), faults[:1], planner.output()[-2000:])
        assert time.monotonic() < deadline, f"{strides} strides not done in {timeout} s"
        time.sleep(0.2)
    assert sim.popen.returncode == 0, sim.output()[-3000:]
    assert f"max_strides={strides} reached" in sim.output(), sim.output()[-3000:]


def _check_strides(strides, problems):
    assert len(strides) == STRIDES, (len(strides), strides[-3:])
    bad = [
        s
        for s in strides
        if s["outcome"] != "ok"
        or s["angle_source"] != "command"
        or s.get("command_topic") != TRAJECTORY
        or "(trajectory: /slip/leg_trajectory)" not in s["message"]
    ]
    assert not bad, bad[:3]
    assert not problems, problems[:5]
    grounds = [float(s["ground_height"]) for s in strides]
    assert len(set(grounds)) > 0.9 * STRIDES  # a level a stride
    assert max(grounds) - min(grounds) > 1.6 * AMPLITUDE  # the levels span +-30 % l0
    thrusts = [float(s["thrust"]) for s in strides]
    assert max(thrusts) > 0.01 and min(thrusts) < -0.01  # energy restored and removed
    assert all(abs(u) <= PAPER_ROBOT.max_thrust + 1e-12 for u in thrusts)
    return grounds


def test_blind_deadbeat_200_strides_over_random_levels_recorded(tmp_path, domain):
    terrain, v, h = nominal_run()
    began = time.monotonic()
    with Recording(tmp_path, domain) as rec:
        probe = rec.attach(Probe())
        reports = Reports(probe.node)
        planner = rec.start(
            "planner", *ros_args(use_terrain=False, blind_policy="deadbeat", max_thrust=0.05)
        )
        sim = rec.start("sim", *_sim_args(terrain, v, h))
        _wait_for_sim(sim, reports, planner)
        time.sleep(0.5)  # the last messages reach the recorder
        with reports.lock:
            strides, problems = list(reports.strides), list(reports.problems)
        out = planner.output()
    wall = time.monotonic() - began
    print(f"deadbeat over DDS: {len(strides)} strides, wall {wall:.1f} s")
    _check_strides(strides, problems)
    assert "blind_policy deadbeat: the design of the nominal apex" in out, out[-2000:]
    assert out.count("built in") == 1, out[-2000:]  # once, at start
    assert "no command" not in out, out[-3000:]
    reader = BagReader(rec.bag)
    assert reader.message_counts.get(TRAJECTORY, 0) >= STRIDES, reader.message_counts
    assert reader.message_counts.get("/slip/touchdown_angle", 0) == 0
    assert reader.message_counts.get("/slip/leg_command", 0) == 0
    # other tools read the recorded schedules: rosbags as mcap_ros2, point for point
    store = get_typestore(Stores.ROS2_JAZZY)
    for m in reader.messages([TRAJECTORY]):
        theirs, ours = store.deserialize_cdr(m.data, m.type), reader.decode(m)
        assert list(theirs.joint_names) == list(ours.joint_names) == ["leg_angle", "leg_length"]
        assert [list(p.positions) for p in theirs.points] == [
            list(p.positions) for p in ours.points
        ]
    table = reconstruct(read_events(reader), PAPER_ROBOT)
    topics = list(table.column("command_topic"))[:STRIDES]
    assert topics == [TRAJECTORY] * STRIDES, topics
    assert list(table.data["outcome"])[:STRIDES] == ["ok"] * STRIDES
    sim_deg = [float(s["touchdown_angle_deg"]) for s in strides]
    bag_deg = list(table.column("command_deg"))[:STRIDES]
    assert bag_deg == pytest.approx(sim_deg, abs=1e-5)  # sampled at the recorded touchdowns
    thrust = list(table.column("thrust"))[:STRIDES]
    assert thrust == pytest.approx([float(s["thrust"]) for s in strides], abs=1e-8)


def test_ros2_run_planner_deadbeat_beside_the_sim(ros_cli, tmp_path):
    """As a user starts it: `ros2 run slip_ros planner --ros-args -p blind_policy:=deadbeat
    -p use_terrain:=false` and `ros2 run slip_ros sim` over the blocks, 40 strides."""
    terrain, v, h = nominal_run()
    probe_env = dict(ros_cli.env)
    planner = ros_cli.start(
        "ros2 run slip_ros planner --ros-args -p blind_policy:=deadbeat -p use_terrain:=false",
        "planner",
    )
    args = " ".join(
        _sim_args(terrain, v, h)[1:] + ["-p", "max_strides:=40", "-p", "wait_for_subscribers:=1"]
    )
    sim = ros_cli.start(f"ros2 run slip_ros sim --ros-args {args}", "sim")
    deadline = time.monotonic() + 240
    while sim.alive() and time.monotonic() < deadline:
        assert planner.alive(), planner.output()[-3000:]
        time.sleep(0.2)
    assert not sim.alive(), "40 strides not done in 240 s: " + sim.output()[-3000:]
    out, sim_out = planner.output(), sim.output()
    assert sim.popen.returncode == 0, sim_out[-3000:]
    assert "max_strides=40 reached" in sim_out, sim_out[-3000:]
    assert "blind_policy deadbeat: the design of the nominal apex" in out, out[-3000:]
    assert "fallback" not in sim_out and "failed" not in sim_out, sim_out[-3000:]
    assert probe_env["ROS_DOMAIN_ID"] == str(ros_cli.domain)


def _stamp(header) -> float:
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def test_real_time_the_leg_shows_the_schedule_in_the_descent(tmp_path):
    """Real time (real_time_factor 1) on flat ground, 6 strides: /slip/leg shows each
    apex's trajectory within 0.1 s of its arrival (sim time: its touchdown less the
    report's margin_s), and from then to the touchdown every sample has the schedule's
    angle at its time since the apex, and the angle moves (the schedule retracts the
    leg)."""
    _, v, h = nominal_run()
    probe = Probe()
    reports = Reports(probe.node)
    lock = threading.Lock()
    legs, schedules, apexes, touchdowns = [], {}, [], []

    def on_leg(m):
        with lock:
            legs.append((_stamp(m.header), m.position[list(m.name).index("leg_angle")]))

    def on_trajectory(m):
        with lock:
            t = [p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in m.points]
            a = [p.positions[list(m.joint_names).index("leg_angle")] for p in m.points]
            schedules[round(_stamp(m.header), 9)] = (np.array(t), np.array(a))

    def on_event(box):
        def on(m):
            with lock:
                box.append(_stamp(m.header))

        return on

    node = probe.node
    node.create_subscription(JointState, "/slip/leg", on_leg, 5000)
    node.create_subscription(JointTrajectory, "/slip/leg_trajectory", on_trajectory, 100)
    node.create_subscription(Odometry, "/slip/apex", on_event(apexes), 100)
    node.create_subscription(Odometry, "/slip/touchdown", on_event(touchdowns), 100)
    for kind, topic, qos in (
        (Odometry, "/slip/prediction", 100),
        (String, "/slip/behavior", LATCHED),
    ):
        node.create_subscription(kind, topic, lambda m: None, qos)  # as a recorder would
    # the planner's gate: the sim and this probe have its trajectory (and, as a recorder, its
    # other topics) before it subscribes to /slip/apex: the probe has every stride's schedule
    planner = Process(
        tmp_path,
        "planner",
        *ros_args(use_terrain=False, blind_policy="deadbeat", wait_for_subscribers=2),
    )
    sim = Process(
        tmp_path,
        "sim",
        *ros_args(
            real_time_factor=1.0,
            state_rate=200.0,
            marker_rate=0.0,
            speed=v,
            height=h,
            max_strides=6,
            wait_for_subscribers=3,  # the planner and the probe (two subscriptions)
        ),
    )
    try:
        _wait_for_sim(sim, reports, planner, timeout=120.0, strides=6)
        time.sleep(0.3)
    finally:
        stopped = stop_all([sim, planner])
        probe.close()
    check_exits(stopped, killed_ok=True)
    with reports.lock:
        strides, problems = list(reports.strides), list(reports.problems)
        commands = list(reports.commands)
    assert [s.get("command_topic") for s in strides] == [TRAJECTORY] * 6, (strides[0], problems)
    assert [c["topic"] for c in commands] == [TRAJECTORY] * 6, commands
    assert not problems, problems
    checked = 0
    for t_apex, t_td, c in zip(apexes, touchdowns, commands, strict=False):
        times, angles = schedules[round(t_apex, 9)]
        arrived = t_td - float(c["margin_s"])
        assert float(c["margin_s"]) > 0.1  # it came early in the descent
        # from the first sample that shows the schedule (the sim's callback ran after the
        # reception: within 0.1 s here, a generous guard) to the touchdown, every one does
        shown = [(t, a) for t, a in legs if arrived < t < t_td]
        want = np.interp([t - t_apex for t, _ in shown], times, angles)
        on = [abs(a - w) <= 1e-9 for (_, a), w in zip(shown, want, strict=True)]
        assert True in on, (t_apex, t_td, len(shown))
        first = on.index(True)
        assert shown[first][0] - arrived < 0.1, (t_apex, arrived, shown[first][0])
        shown, want = shown[first:], want[first:]
        assert len(shown) > 20, (t_apex, t_td, len(shown))
        np.testing.assert_allclose([a for _, a in shown], want, atol=1e-9)
        assert max(a for _, a in shown) - min(a for _, a in shown) > 0.01  # it moves
        checked += 1
    assert checked >= 5
