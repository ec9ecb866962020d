"""The planner's parts one by one, without ROS: when a new run begins, the parameters as
a behaviour's state, the sim's robot against the table's, and the stride loop (the
behaviour chosen, requests, resets, a robot that is not the table's) driven apex by apex
with a stand-in for its outputs."""

from __future__ import annotations

import json
import math

import pytest

from slip_ros.model.robot import Robot
from slip_ros.nodes.planner.runs import ROBOT_RESET, STREAM_RESTART, Runs
from slip_ros.nodes.planner.settings import Settings, robot_problem, sim_robot

PAPER = Robot()
#: the planner's parameter defaults (slip.yaml and nodes.planner.params)
DEFAULTS = {
    "obstacle_height": 0.1,
    "target_speed": 1.5,
    "target_height": 0.35,
    "jump_height": 0.0,
    "reverse_speed": 0.0,
    "shuttle_speed": 0.0,
    "max_thrust": 0.05,
    "blind_policy": "table",
    "raibert_gain": 10.4,
    "max_transition_strides": 30,
}
BEHAVIOR_PARAMS = (
    "obstacle_height",
    "target_speed",
    "target_height",
    "jump_height",
    "reverse_speed",
    "shuttle_speed",
    "max_thrust",
)


def robot_json(robot: Robot, **extra) -> str:
    return json.dumps(
        {k: getattr(robot, k) for k in ("mass", "stiffness", "leg_length", "gravity", "cof")}
        | extra
    )


# -- when a new run begins ---------------------------------------------------------------
def test_the_first_robot_is_no_reset_and_every_later_one_is():
    runs = Runs()
    assert runs.robot() is None and not runs.since_reset
    assert runs.apex(0.0) is None and runs.apex(0.4) is None
    assert runs.robot() == ROBOT_RESET and runs.since_reset
    assert runs.apex(0.0) is None and not runs.since_reset  # the run's first apex
    assert runs.robot() == ROBOT_RESET


def test_an_apex_back_at_zero_begins_the_run_and_its_robot_is_the_same_reset():
    runs = Runs()
    runs.robot()
    for x in (0.0, 0.4, 0.8):
        assert runs.apex(x) is None
    assert runs.apex(0.0) == STREAM_RESTART
    assert runs.robot() is None  # the same reset, said once
    assert runs.apex(0.4) is None and runs.robot() == ROBOT_RESET


def test_apexes_at_zero_before_any_other_are_no_restart():
    runs = Runs()
    assert runs.apex(0.0) is None and runs.apex(0.0) is None  # a stand-in at x = 0


# -- the parameters as a behaviour's state -------------------------------------------------
def test_settings_read_the_parameters_as_they_are_now():
    values = dict(DEFAULTS)
    settings = Settings(values.__getitem__, BEHAVIOR_PARAMS)
    state = settings.new_state("target")
    assert (state.behavior, state.target_speed, state.u_max) == ("target", 1.5, 0.05)
    assert state.raibert_gain == 0.0 and state.max_strides == 30
    values["target_speed"] = -0.5
    assert settings.new_state("target").target_speed == -0.5
    settings.sim_max_thrust = 0.02  # the sim's limit is smaller
    assert settings.max_thrust == 0.02 and settings.new_state("run").u_max == 0.02
    settings.sim_max_thrust = 0.2
    assert settings.max_thrust == 0.05


def test_raibert_gain_is_given_in_deg_per_m_s_and_used_in_rad_per_velocity_scale():
    robot = {k: getattr(PAPER, k) for k in ("mass", "stiffness", "leg_length", "gravity", "cof")}
    values = dict(DEFAULTS, blind_policy="raibert", **robot)
    state = Settings(values.__getitem__, BEHAVIOR_PARAMS).new_state("run")
    assert state.raibert_gain == pytest.approx(math.radians(10.4) * PAPER.velocity_scale)


# -- the sim's robot -------------------------------------------------------------------------
def test_the_sims_robot_against_the_tables():
    assert robot_problem(PAPER, robot_json(PAPER)) == (None, None)
    assert robot_problem(PAPER, robot_json(PAPER, max_thrust=0.1)) == (None, 0.1)
    problem, limit = robot_problem(PAPER, robot_json(Robot(mass=8.0), max_thrust=0.1))
    assert "is not the lookup table's" in problem and "m=8 kg" in problem and limit == 0.1
    problem, limit = robot_problem(PAPER, "{not json")
    assert "cannot be read" in problem and limit is None
    with pytest.raises(ValueError, match="outside"):
        sim_robot(robot_json(PAPER, max_thrust=3.0))
    with pytest.raises(ValueError, match="expected a JSON object"):
        sim_robot(json.dumps({"mass": 4.0}))


# -- the stride loop -------------------------------------------------------------------------
class Log:
    def __init__(self):
        self.lines = []

    def __getattr__(self, level):
        return lambda text: self.lines.append((level, text))


class Out:
    """What the sequencer publishes, in order."""

    def __init__(self):
        self.events = []

    def at(self, stamp):
        self.stamp = stamp

    def behavior(self, label):  # said when it changes, as the node's outputs
        if label not in self.behaviors()[-1:]:
            self.events.append(("behavior", label))

    def command(self, command):
        self.events.append(("command", command))

    def prediction(self, apex, angle, dx, speed, height):
        self.events.append(("prediction", (apex.x + dx, speed, height)))

    def diagnose(self, level, name, message, values, behavior):
        self.events.append(("diagnostic", (level, name, message, values, behavior)))

    def behaviors(self):
        return [e[1] for e in self.events if e[0] == "behavior"]

    def commands(self):
        return [e[1] for e in self.events if e[0] == "command"]

    def diagnostics(self, name):
        return [e[1] for e in self.events if e[0] == "diagnostic" and e[1][1] == name]


@pytest.fixture(scope="module")
def table():
    from slip_ros.planning.table import LookupTable
    from slip_ros.resources import DEFAULT_TABLE, config_file

    return LookupTable.load(config_file(DEFAULT_TABLE))


def sequencer(table, start="run", **values):
    from slip_ros.nodes.planner.plans import Plans
    from slip_ros.nodes.planner.sequencer import Sequencer

    params = dict(DEFAULTS, **values)
    followed = []
    out, log = Out(), Log()
    seq = Sequencer(
        Settings(params.__getitem__, BEHAVIOR_PARAMS),
        Plans(table, PAPER),
        Runs(),
        out,
        log,
        follow=followed.append,
        start=start,
    )
    return seq, out, log, followed


def fly(seq, speed=1.0, height=0.35, x=0.0, strides=1):
    """Apexes of the planner's own predictions, ``strides`` of them, from the given one."""
    from slip_ros.nodes.planner.sequencer import Apex

    for _ in range(strides):
        seq.on_apex(Apex(speed, height, x, stamp=("t", x)))
        if seq.next is None:
            return None
        speed, height, _, x, _ = seq.next
    return speed, height, x


def test_run_commands_each_apex_and_plans_the_next_ahead(table):
    seq, out, log, followed = sequencer(table)
    assert seq.request("jump") == (
        False,
        "jump: no apex received from the sim yet, nothing to plan from",
    )
    speed, height, x = fly(seq, strides=3)
    assert out.behaviors() == ["run"] and len(out.commands()) == 3 == seq.commands
    assert all(c.thrust == 0.0 and abs(c.angle) < 0.5 for c in out.commands())
    assert speed == pytest.approx(1.0, abs=1e-6) and x > 0  # run holds the speed
    assert seq.ahead is not None and seq.state.label == "run" and followed == ["run"] * 3
    assert [e[0] for e in out.events] == ["behavior"] + ["command", "prediction"] * 3


def test_a_request_is_planned_for_the_next_stride_and_a_second_one_is_busy(table):
    seq, out, log, followed = sequencer(table)
    fly(seq, strides=2)
    ok, message = seq.request("jump")
    assert ok and "from the next apex (+1.0000 m/s" in message and "world z" in message
    assert followed[-1] == "jump"
    (status,) = out.diagnostics("planner: request")
    level, _, text, values, behavior = status
    assert (level, text, behavior, values["request"]) == ("ok", message, "jump", "jump")
    assert values["height_datum"] == "world z (flat ground at z = 0)"
    ok, message = seq.request("reverse")
    assert not ok and "reverse refused (busy)" in message and message.endswith("still jump")
    ok, message = seq.request("fly")
    assert not ok and message.startswith("unknown behaviour 'fly'; one of run, jump, ")
    fly(seq, *seq.next[:2], seq.next[3], strides=2)  # the jump and its mirror
    assert "jump" in out.behaviors() and seq.state.label == "run"


def test_a_reset_drops_the_plan_and_takes_up_the_start_behaviour(table):
    seq, out, log, followed = sequencer(table, start="reverse")
    seq.on_robot(None, None, robot_json(PAPER))
    assert out.behaviors() == [] and seq.start_request == "reverse"
    fly(seq, strides=1)  # the start behaviour
    assert ("info", next(t for _, t in log.lines if "(set at start)" in t)) in log.lines
    assert out.behaviors() == ["reverse"]
    fly(seq, *seq.next[:2], seq.next[3], strides=2)
    seq.on_robot(None, None, robot_json(PAPER))  # the sim was reset
    assert seq.next is None and seq.ahead is None and seq.start_request == "reverse"
    (reset,) = out.diagnostics("planner: reset")
    assert reset[0] == "ok" and reset[3]["start_behavior"] == "reverse"
    assert f"new run ({ROBOT_RESET})" in reset[2]
    assert followed[-1] == "reverse" and out.behaviors()[-1] == "reverse"
    ok, message = seq.request("run")
    assert not ok and "no apex received from the sim yet since its reset" in message


def test_an_apex_stream_back_at_zero_is_a_reset_once(table):
    seq, out, log, _ = sequencer(table)
    seq.on_robot(None, None, robot_json(PAPER))
    fly(seq, strides=3)
    fly(seq, strides=1)  # back at x = 0
    seq.on_robot(None, None, robot_json(PAPER))  # the reset's robot
    (reset,) = out.diagnostics("planner: reset")
    assert STREAM_RESTART in reset[2]


def test_a_robot_not_the_tables_gets_no_command(table):
    seq, out, log, _ = sequencer(table)
    fly(seq, strides=1)
    problem, limit = robot_problem(PAPER, robot_json(Robot(mass=8.0)))
    seq.on_robot(problem, limit, robot_json(Robot(mass=8.0)))
    assert ("error", problem) in log.lines
    ok, message = seq.request("jump")
    assert not ok and message.startswith("jump refused (robot_mismatch): ")
    commands = len(out.commands())
    fly(seq, strides=1)
    assert len(out.commands()) == commands
    errors = out.diagnostics("planner: robot")
    assert [e[0] for e in errors] == ["error", "error"] and "apex_speed" in errors[-1][3]
    seq.on_robot(None, None, robot_json(PAPER))  # another reset: the table's
    assert (
        "info",
        "the sim's robot matches the lookup table again: commanding from the next apex",
    ) in log.lines
    fly(seq, strides=1)
    assert len(out.commands()) == commands + 1


def test_the_sims_thrust_limit_bounds_the_energy_strides(table):
    """With its own max_thrust (0.05) speed reaches 1.5 m/s in one stride; with the sim's
    0.01 it takes three, none beyond the limit."""
    for limit, strides in ((None, 1), (0.01, 3)):
        seq, out, _, _ = sequencer(table)
        seq.on_robot(None, limit, robot_json(PAPER))
        fly(seq, strides=1)
        ok, message = seq.request("speed")
        assert ok and f"[{strides} energy stride{'s' if strides > 1 else ''}, then run]" in message
        fly(seq, *seq.next[:2], seq.next[3], strides=strides + 1)
        thrusts = [c.thrust for c in out.commands()]
        assert sum(u > 0 for u in thrusts) == strides, thrusts
        assert max(thrusts) <= (limit or 0.05) + 1e-12
        assert seq.next[0] == pytest.approx(1.5, abs=1e-3)


def test_an_apex_the_table_cannot_plan_is_reported_and_the_sim_left_to_its_fallback(table):
    seq, out, log, _ = sequencer(table)
    fly(seq, speed=40.0, height=0.35)
    assert out.commands() == [] and seq.next is None and seq.stance_ground is None
    (warning,) = out.diagnostics("planner: command")
    assert warning[0] == "warn" and warning[2].startswith("no command for this apex (")
    assert ("warning", warning[2]) in log.lines
