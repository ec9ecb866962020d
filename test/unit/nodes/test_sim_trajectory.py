"""The sim's /slip/leg_trajectory without DDS: each bad trajectory refused with a one-line
reason naming the value (and the fallback applied), a valid one applied in lock-step and
in real time (the leg on its schedule in the descent, the touchdown angle and the rest
length sampled at the touchdown), the first valid command of the window winning across
the three topics, the "sim: stride" report naming the trajectory, and the planner's
message read back as the sim reads it."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("rclpy")
from builtin_interfaces.msg import Duration  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

from slip_ros.model.flight import ScheduleSI  # noqa: E402
from slip_ros.model.hopper import Hopper, fixed_point_angle  # noqa: E402
from slip_ros.model.robot import Robot  # noqa: E402
from slip_ros.nodes.planner.outputs import trajectory_message  # noqa: E402
from slip_ros.nodes.sim.commands import CommandArbiter  # noqa: E402
from slip_ros.nodes.sim.control import Control  # noqa: E402
from slip_ros.nodes.sim.pacing import RealTimePacer  # noqa: E402
from slip_ros.nodes.sim.pushes import Pushes  # noqa: E402
from slip_ros.nodes.sim.realtime import RealTimeDescent  # noqa: E402
from slip_ros.nodes.sim.report import stride_status  # noqa: E402
from slip_ros.nodes.sim.trajectory import check_trajectory, parse_trajectory  # noqa: E402
from slip_ros.nodes.sim.world import World  # noqa: E402

ROBOT = Robot()
L0, LIMIT = ROBOT.leg_length, ROBOT.max_thrust
ANGLE = fixed_point_angle(ROBOT, 1.0, 0.35)
TOPIC = "/slip/leg_trajectory"
TIMES = [0.0, 0.1, 0.2]
POINTS = [[0.3, L0 * 0.98], [0.25, L0], [0.15, L0 * 1.03]]  # leg_angle rad, leg_length m


class Clock:
    """time.monotonic that moves ``step`` s at every call."""

    def __init__(self, t=100.0, step=0.0):
        self.t, self.step = t, step

    def __call__(self):
        t = self.t
        self.t += self.step
        return t


class Diagnostics:
    def __init__(self):
        self.statuses = []

    def __call__(self, name, level, message, values, t):
        self.statuses.append((name, level, message, dict(values), t))

    def messages(self):
        return [s[2] for s in self.statuses]


def trajectory(times=TIMES, points=POINTS, names=("leg_angle", "leg_length")) -> JointTrajectory:
    msg = JointTrajectory(joint_names=list(names))
    for t, pos in zip(times, points, strict=True):
        sec, ns = divmod(int(round(t * 1e9)), 1_000_000_000)
        msg.points.append(
            JointTrajectoryPoint(positions=list(pos), time_from_start=Duration(sec=sec, nanosec=ns))
        )
    return msg


def hopper() -> Hopper:
    return Hopper(ROBOT, 1.0, 0.35, ANGLE)


def arbiter(clock=None):
    control, diagnose = Control(), Diagnostics()
    return CommandArbiter(control, diagnose, clock=clock or Clock()), control, diagnose


def world() -> World:
    w = World(publish_terrain=lambda msg: None)
    w.new_noise(0, 0.0, 0.0, 0.0)
    return w


def _set_time(msg, k, sec, nanosec=0):
    msg.points[k].time_from_start = Duration(sec=sec, nanosec=nanosec)
    return msg


BAD = {
    "unknown joint": (
        trajectory(names=("leg_angle", "knee")),
        "joint_names must be leg_angle and leg_length (each once), got ['leg_angle', 'knee']",
    ),
    "missing joint": (
        trajectory(points=[[0.3]] * 3, names=("leg_angle",)),
        "joint_names must be leg_angle and leg_length",
    ),
    "no points": (trajectory(times=[], points=[]), "no points"),
    "positions mismatch": (
        trajectory(points=[[0.3, L0], [0.25], [0.15, L0]]),
        "point 1: 1 positions for 2 joint names",
    ),
    "nan angle": (
        trajectory(points=[[0.3, L0], [math.nan, L0], [0.15, L0]]),
        "angle nan at point 1 is not finite",
    ),
    "infinite length": (
        trajectory(points=[[0.3, L0], [0.25, math.inf], [0.15, L0]]),
        "rest length inf at point 1 is not finite",
    ),
    "times not increasing": (
        trajectory(times=[0.0, 0.2, 0.2]),
        "time 0.2 s at point 2: times must be >= 0 (s since the apex) and increase strictly",
    ),
    "negative time": (
        _set_time(trajectory(), 0, -1, 900_000_000),
        "time -0.1 s at point 0: times must be >= 0",
    ),
    "angle out of range": (
        trajectory(points=[[0.3, L0], [1.7, L0], [0.15, L0]]),
        "angle 97.4028 deg at point 1 is outside (-90, 90) deg",
    ),
    "thrust beyond the limit": (
        trajectory(points=[[0.3, L0], [0.25, L0 * (1 + 2 * LIMIT)], [0.15, L0]]),
        "rest length 0.3025 m at point 1 is beyond the actuator limit l0 (1 +- 0.05)",
    ),
}


@pytest.mark.parametrize("case", list(BAD))
def test_a_bad_trajectory_is_refused_with_the_reason_and_the_fallback_applies(case):
    msg, words = BAD[case]
    schedule, reason = check_trajectory(*parse_trajectory(msg), ROBOT)
    assert schedule is None and words in reason and "\n" not in reason
    box, _, diagnose = arbiter(Clock(step=0.3))  # every look at the clock: 0.3 s
    hop = hopper()
    box.open_window(True, hop.index, hop.time)
    box.on_leg_trajectory(msg, {})
    choice = box.lockstep(0.5, ROBOT, hop.index, hop.time)
    assert choice.applied is None
    ((name, _, message, values, _),) = diagnose.statuses
    assert name == "sim: command" and message == f"command refused: {reason}"
    assert values["topic"] == TOPIC and "\n" not in message
    angle, thrust, source = box.lockstep_decision(choice, hop, "mirror", 0.5)
    assert (angle, thrust) == (hop.fallback_angle("mirror"), 0.0)
    assert source["values"]["reason"].startswith(reason)


def test_a_trajectory_applies_in_lockstep_sampled_at_its_touchdown():
    box, _, diagnose = arbiter()
    hop, w = hopper(), world()
    box.open_window(True, hop.index, hop.time)
    box.on_leg_trajectory(trajectory(), {})
    box.on_leg_command(JointState(name=["leg_angle", "leg_length"], position=[0.2, L0]), {})
    choice = box.lockstep(0.5, ROBOT, hop.index, hop.time)
    c = choice.applied[2]
    assert c.topic == TOPIC and diagnose.messages() == ["extra command ignored"]  # first wins
    with pytest.raises(ValueError, match="trajectory_source"):  # no angle before its stride
        box.lockstep_decision(choice, hop, "mirror", 0.5)
    from slip_ros.nodes.sim.commands import trajectory_source

    tl = w.preview_schedule(hop, c.schedule)
    source = trajectory_source(tl, c, hop, w.schedule_offset)
    td = tl.touchdown.time
    angle, rest = ScheduleSI(np.array(TIMES), *np.array(POINTS).T).sample(td)
    assert tl.angle == pytest.approx(angle, abs=1e-12)
    assert tl.thrust == pytest.approx(rest / L0 - 1.0, abs=1e-12)
    v = source["values"]
    assert v["topic"] == TOPIC and v["applied_angle"] == tl.angle and v["points"] == 3
    assert v["applied_leg_length"] == pytest.approx(rest, abs=1e-12)
    assert v["touchdown_after_apex_s"] == pytest.approx(td, abs=1e-12)
    level, message, values, _ = stride_status(tl, source)
    assert message.endswith("(trajectory: /slip/leg_trajectory)")
    assert values["command_topic"] == TOPIC and values["angle_source"] == "command"


def test_a_trajectory_in_real_time_moves_the_leg_in_the_descent():
    clock = Clock(0.0)
    box, control, diagnose = arbiter(clock)
    hop, w = hopper(), world()
    descent = RealTimeDescent(box, w, Pushes(control, diagnose), RealTimePacer(clock=clock))
    box.open_window(True, hop.index, hop.time)
    played = []

    def play(d):
        played.append(d)
        if len(played) == 1:
            box.add("a trajectory", arrival=0.01, trajectory=parse_trajectory(trajectory()))
            return False, None
        return True, None

    tl, source = descent.run(hop, "mirror", 1.0, hop.time, play, lambda: hop.time)
    assert played[0].angle == hop.fallback_angle("mirror")
    assert played[1].touchdown_time > 0.12
    shown = played[1].sample([0.0, 0.05, 0.12]).leg_angle
    np.testing.assert_allclose(shown, [0.3, 0.275, 0.23], atol=1e-12)  # the schedule's angles
    assert source["message"] == "command applied" and source["values"]["topic"] == TOPIC
    assert source["values"]["margin_s"] == pytest.approx(played[1].deadline - 0.01)
    assert tl.touchdown.time == pytest.approx(played[1].touchdown_time, abs=1e-12)
    assert not diagnose.statuses


def test_the_planners_message_is_the_schedule_the_sim_reads():
    schedule = ScheduleSI(
        np.array([0.0, 0.1234567891, 0.3]),
        np.array([0.2, 0.1, -0.05]),
        L0 * np.array([1, 1.02, 0.99]),
    )
    got, reason = check_trajectory(*parse_trajectory(trajectory_message(schedule)), ROBOT)
    assert reason is None
    np.testing.assert_allclose(got.time, schedule.time, atol=5e-10)  # ns of time_from_start
    np.testing.assert_array_equal(got.angle, schedule.angle)
    np.testing.assert_array_equal(got.rest_length, schedule.rest_length)
