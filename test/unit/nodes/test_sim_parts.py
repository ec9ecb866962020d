"""The sim node's parts alone, without DDS and without each other: the parameters' checks
and Settings, the command arbiter's choice (touchdown angle, leg command, fallback) on a
fake clock, the world's noise and terrain messages, the pushes, the real-time pacer and
descent, the outputs' diagnostics stamps, the stepping thread's control."""

from __future__ import annotations

import math
import threading
from types import SimpleNamespace

import numpy as np
import pytest

# the parts are ROS adapters: they use the message types (no DDS, no rclpy.init)
pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import Vector3Stamped  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from slip_ros.model.hopper import Hopper, fixed_point_angle  # noqa: E402
from slip_ros.model.robot import Robot  # noqa: E402
from slip_ros.model.terrain import Terrain  # noqa: E402
from slip_ros.nodes.sim.commands import CommandArbiter, applied_source, arrival_time  # noqa: E402
from slip_ros.nodes.sim.control import Control, Interrupted  # noqa: E402
from slip_ros.nodes.sim.outputs import STREAM, Outputs, robot_message  # noqa: E402
from slip_ros.nodes.sim.pacing import BEHIND, RealTimePacer  # noqa: E402
from slip_ros.nodes.sim.params import Settings, refusal, usage  # noqa: E402
from slip_ros.nodes.sim.pushes import MAX_PUSH, Pushes  # noqa: E402
from slip_ros.nodes.sim.realtime import RealTimeDescent  # noqa: E402
from slip_ros.nodes.sim.world import World  # noqa: E402

ROBOT = Robot()
ANGLE = fixed_point_angle(ROBOT, 1.0, 0.35)


class FakeClock:
    """time.monotonic that moves only when told to (``step`` s at every call)."""

    def __init__(self, t: float = 100.0, step: float = 0.0):
        self.t, self.step = t, step

    def __call__(self) -> float:
        t = self.t
        self.t += self.step
        return t


class Diagnostics:
    """A diagnostics sink: (name, level, message, values, t) of each status."""

    def __init__(self):
        self.statuses: list[tuple] = []

    def __call__(self, name, level, message, values, t) -> None:
        self.statuses.append((name, level, message, dict(values), t))

    def messages(self, name: str | None = None) -> list[str]:
        return [s[2] for s in self.statuses if name is None or s[0] == name]


def hopper(terrain: Terrain | None = None, t: float = 0.0) -> Hopper:
    return Hopper(ROBOT, 1.0, 0.35, ANGLE, time=t, terrain=terrain)


def leg(angle: float, length: float) -> JointState:
    return JointState(name=["leg_angle", "leg_length"], position=[angle, length])


def push(t: float, dvx: float, dvz: float = 0.0, y: float = 0.0, frame: str = "") -> Vector3Stamped:
    msg = Vector3Stamped()
    msg.header.frame_id = frame
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(round(t * 1e9)), 1_000_000_000)
    msg.vector.x, msg.vector.y, msg.vector.z = float(dvx), float(y), float(dvz)
    return msg


# -- control ----------------------------------------------------------------------------------
def test_control_interrupts_on_a_stop_or_a_reset_request():
    control = Control()
    control.check()
    control.request_stop()
    with pytest.raises(Interrupted):
        control.check()
    control.stop_requested = False
    request = control.request_reset()
    with pytest.raises(Interrupted):
        control.check()
    with control.cv:
        assert control.take_reset() is request and control.take_reset() is None
    control.check()
    assert not request.done.is_set() and (request.ok, request.message) == (False, "")


# -- parameters -------------------------------------------------------------------------------
def test_refusal_checks_values_then_the_world_they_give(tmp_path):
    current = {"terrain": "", "leg_length": 0.275, "height": 0.35}
    assert refusal([("speed", 2.0)], current) is None
    assert "positive finite" in refusal([("height", -1.0)], current)
    assert "fallback must be one of" in refusal([("fallback", "panic")], current)
    assert refusal([("not_a_sim_parameter", -1.0)], current) is None
    ground = tmp_path / "high.yaml"
    ground.write_text("steps: [[-1.0, 0.4]]\n")  # the ground above the start apex
    reason = refusal([("terrain", str(ground))], current)
    assert "inside the ground" in reason and str(ground) in reason
    assert refusal([("terrain", str(ground)), ("height", 0.5)], current) is None
    # while declaring: the world is checked once all of terrain, leg_length, height exist
    assert refusal([("terrain", str(ground))], {"leg_length": 0.275}) is None


def test_settings_read_every_value_of_a_stride():
    values = {
        "real_time_factor": 0,
        "state_rate": 200,
        "marker_rate": 30.0,
        "command_timeout": 1,
        "fallback": "hold",
        "max_strides": 7,
        "on_fault": "reset",
    }
    s = Settings.read(values.__getitem__)
    assert s == Settings(0.0, 200.0, 30.0, 1.0, "hold", 7, "reset")
    assert isinstance(s.real_time_factor, float) and isinstance(s.max_strides, int)
    assert usage("sim").startswith("usage: sim [--ros-args -p NAME:=VALUE ...]")


# -- the command arbiter ----------------------------------------------------------------------
def arbiter(clock=None):
    control, diagnose = Control(), Diagnostics()
    return CommandArbiter(control, diagnose, clock=clock or FakeClock()), control, diagnose


def test_a_touchdown_angle_in_the_window_applies_and_a_second_is_extra():
    box, _, diagnose = arbiter()
    hop = hopper()
    box.open_window(True, hop.index, hop.time)
    box.on_command(Float64(data=0.2), {})
    box.on_command(Float64(data=0.25), {})
    choice = box.lockstep(1.0, ROBOT, hop.index, hop.time)
    assert choice.applied[:2] == (0.2, 0.0) and choice.refused is None
    assert diagnose.messages() == ["extra command ignored"]
    angle, thrust, source = box.lockstep_decision(choice, hop, "mirror", 1.0)
    assert (angle, thrust) == (0.2, 0.0)
    assert source == applied_source(0.2, 0.0, "/slip/touchdown_angle", 0, ROBOT.leg_length)
    assert box.window is None  # closed by lockstep


def test_a_leg_command_beyond_max_thrust_is_refused_and_a_later_valid_one_applies():
    box, _, diagnose = arbiter()
    hop = hopper()
    l0, limit = ROBOT.leg_length, ROBOT.max_thrust
    box.open_window(True, hop.index, hop.time)
    box.on_leg_command(leg(0.2, l0 * (1 + 2 * limit)), {})
    box.on_leg_command(leg(0.21, l0 * (1 + 0.5 * limit)), {})
    choice = box.lockstep(1.0, ROBOT, hop.index, hop.time)
    angle, thrust, source = box.lockstep_decision(choice, hop, "mirror", 1.0)
    assert angle == 0.21 and thrust == pytest.approx(0.5 * limit)
    assert source["values"]["topic"] == "/slip/leg_command"
    assert source["values"]["applied_leg_length"] == pytest.approx(l0 * (1 + 0.5 * limit))
    (refused,) = diagnose.statuses
    assert refused[1] == DiagnosticStatus.WARN and "thrust beyond the actuator limit" in refused[2]


def test_no_valid_command_within_the_timeout_gives_the_fallback():
    box, _, diagnose = arbiter(FakeClock(step=0.3))  # every look at the clock: 0.3 s
    hop = hopper()
    box.open_window(True, hop.index, hop.time)
    choice = box.lockstep(0.5, ROBOT, hop.index, hop.time)
    assert choice.applied is None and choice.refused is None
    angle, thrust, source = box.lockstep_decision(choice, hop, "mirror", 0.5)
    assert (angle, thrust) == (hop.fallback_angle("mirror"), 0.0)
    assert source["level"] == DiagnosticStatus.WARN
    assert source["message"] == (
        "fallback mirror applied: missing: no command within command_timeout=0.5 s of the apex"
    )
    # a refused command: the fallback says why, with the value
    box.open_window(True, hop.index, hop.time)
    box.on_command(Float64(data=math.nan), {})
    choice = box.lockstep(0.5, ROBOT, hop.index, hop.time)
    assert choice.refused[0] == "NaN" and math.isnan(choice.refused[1])
    _, _, source = box.lockstep_decision(choice, hop, "mirror", 0.5)
    assert source["values"]["reason"] == "NaN (no valid command within command_timeout=0.5 s)"
    assert math.isnan(source["values"]["value"])
    assert diagnose.messages() == ["command refused: NaN"]


def test_hold_holds_the_last_applied_angle_and_the_start_angle_before_it():
    box, _, _ = arbiter()
    hop = hopper()
    assert box.fallback_angle("hold", hop) == hop.fallback_angle("hold") == ANGLE
    box.held = 0.3
    assert box.fallback_angle("hold", hop) == 0.3
    assert box.fallback_angle("mirror", hop) == hop.mirror_angle()


def test_commands_without_their_window_are_late_at_the_next_apex():
    clock = FakeClock()
    box, _, diagnose = arbiter(clock)
    box.on_command(Float64(data=0.1), {})  # before any apex: no window
    box.open_window(True, 3, 1.5)
    clock.t += 1.0
    box.add(0.2, arrival=clock.t - 2.0)  # received before the apex went out
    box.add(0.3)
    assert [c.window for c in box.commands] == [None, 1]
    assert [c.value for c in box.take()] == [0.3]
    box.open_window(False, 4, 2.0)  # the 0.2 is stale now
    assert box.window is None and not box.commands and not box.waiting()
    late = [s for s in diagnose.statuses if s[2] == "late command ignored"]
    assert [(s[3]["value"], s[3]["stride"], s[4]) for s in late] == [(0.1, 2, 1.5), (0.2, 3, 2.0)]


def test_arrival_is_the_reception_stamp_at_most_a_second_back():
    now, system = 50.0, 1000.0
    clock, wall = (lambda: now), (lambda: system)
    assert arrival_time({}, clock, wall) == now
    assert arrival_time(
        {"received_timestamp": int((system - 0.2) * 1e9)}, clock, wall
    ) == pytest.approx(now - 0.2)
    assert arrival_time(
        {"received_timestamp": int((system - 5.0) * 1e9)}, clock, wall
    ) == pytest.approx(now - 1.0)


def test_a_callback_preempted_between_its_clock_readings_keeps_its_window():
    """The planner answers 1 ms after the window opened; the sim's executor thread reads
    clock() on the callback, then is preempted for 10 ms before it reads the system clock.
    Converting the reception stamp with those two readings puts the arrival 9 ms before
    the apex; the window is decided on the reception stamp's own clock instead."""
    mono, system = FakeClock(10.0), FakeClock(1010.0)  # the same moment on both clocks
    box = CommandArbiter(Control(), Diagnostics(), clock=mono, system=system)
    box.open_window(True, 3, 1.5)
    received = int(1010.001 * 1e9)  # ns, system clock: 1 ms after the window opened
    mono.t, system.t = 10.002, 1010.012  # callback at +2 ms; system read 10 ms later
    assert (
        arrival_time({"received_timestamp": received}, FakeClock(10.002), FakeClock(1010.012))
        < 10.0
    )
    box.on_command(Float64(data=0.2), {"received_timestamp": received})
    assert [c.window for c in box.commands] == [box.window]
    assert box.lockstep(1.0, ROBOT, 3, 1.5).applied[:2] == (0.2, 0.0)
    mono.t, system.t = 11.0, 1011.0
    box.open_window(True, 4, 2.0)
    box.on_command(Float64(data=0.3), {"received_timestamp": int(1010.999 * 1e9)})  # before it
    assert [c.window for c in box.commands] == [None]


def test_a_stop_request_interrupts_the_lockstep_wait():
    box, control, _ = arbiter(FakeClock())  # the deadline never comes
    box.open_window(True, 0, 0.0)
    threading.Timer(0.05, control.request_stop).start()
    with pytest.raises(Interrupted):
        box.lockstep(10.0, ROBOT, 0, 0.0)


# -- the world --------------------------------------------------------------------------------
def test_the_world_without_noise_measures_the_true_apex():
    world = World(publish_terrain=lambda msg: None)
    world.new_noise(0, 0.0, 0.0, 0.0)
    apex = hopper().apex
    assert world.measure(apex) == (None, apex)
    assert world.actuate(0.2) == 0.2 and not world.angle_noisy
    assert world.noise_values({"a": 1}, 0.2) == {"a": 1}


def test_the_world_draws_three_normals_per_apex_from_the_seed():
    world = World(publish_terrain=lambda msg: None)
    world.new_noise(7, 0.1, 0.01, 0.02)
    n = np.random.default_rng(7).standard_normal((2, 3))
    apex = hopper().apex
    true, measured = world.measure(apex)
    assert true == apex
    assert measured.vx == pytest.approx(apex.vx + 0.1 * n[0, 0])
    assert measured.z == pytest.approx(apex.z + 0.01 * n[0, 1])
    assert (measured.x, measured.time) == (apex.x, apex.time)
    assert world.actuate(0.2) == pytest.approx(0.2 + 0.02 * n[0, 2])
    assert world.noise_values({}, 0.2) == {
        "angle_noise": pytest.approx(0.02 * n[0, 2]),
        "actuated_angle": pytest.approx(0.2 + 0.02 * n[0, 2]),
    }
    # an on_fault reset: new deviations, the sequence goes on; angle noise only: no true apex
    world.renew_deviations(7, 0.0, 0.0, 0.05)
    true, measured = world.measure(apex)
    assert true is None and measured == apex
    assert world.actuate(0.2) == pytest.approx(0.2 + 0.05 * n[1, 2])


def test_the_terrain_is_published_once_set_and_then_at_every_reset():
    sent = []
    world = World(publish_terrain=sent.append)
    assert not world.publish_terrain(hopper())  # flat, never a terrain: nothing
    steps = Terrain.from_profile([(0.0, 0.0), (0.4, 0.0), (0.4, 0.02), (5.0, 0.02)])
    assert world.publish_terrain(hopper(steps, t=2.5))
    assert world.publish_terrain(hopper())  # back to flat: its profile
    first, flat = sent
    assert first.header.stamp.sec == 2 and first.header.stamp.nanosec == 500_000_000
    assert [(p.pose.position.x, p.pose.position.z) for p in first.poses][1:3] == [
        (0.4, 0.0),
        (0.4, 0.02),
    ]
    assert [p.pose.position.z for p in flat.poses] == [0.0, 0.0]


def test_preview_and_descent_take_the_actuated_angle():
    world = World(publish_terrain=lambda msg: None)
    world.new_noise(1, 0.0, 0.0, 0.01)
    hop = hopper()
    world.measure(hop.apex)
    actuated = world.actuate(ANGLE)
    assert actuated != ANGLE
    assert world.preview(hop, ANGLE).angle == pytest.approx(actuated)
    assert world.descent(hop, ANGLE).angle == pytest.approx(actuated)


# -- pushes -----------------------------------------------------------------------------------
def pushes():
    diagnose = Diagnostics()
    return Pushes(Control(), diagnose), diagnose


def test_a_stamped_push_is_due_before_the_item_after_its_stamp():
    box, diagnose = pushes()
    box.on_push(push(0.3, 0.5))

    def now():
        return 0.1

    assert not box.due(0.29999, now) and box.due(0.30001, now)
    assert box.pending == [(pytest.approx(0.3), 0.5, 0.0)] and not diagnose.statuses
    box.on_push(push(0.0, -0.2))  # stamp 0: at the next flight
    assert box.due(0.0, now) and box.pending[0] == (None, -0.2, 0.0)


def test_bad_pushes_are_refused_with_the_reason():
    box, diagnose = pushes()
    for msg in (
        push(1.0, math.nan),
        push(1.0, 0.1, y=0.1),
        push(1.0, 2 * MAX_PUSH),
        push(1.0, 0.1, frame="body"),
        push(0.5, 0.1),
    ):
        box.on_push(msg)
    assert not box.due(math.inf, lambda: 0.75)
    reasons = [s[3]["reason"] for s in diagnose.statuses]
    assert reasons[0] == "vector.x (dvx) is NaN"
    assert reasons[1].startswith("vector.y must be 0")
    assert reasons[2] == (
        f"dvx = {2 * MAX_PUSH:.6g} m/s is beyond the bound |dvx| <= {MAX_PUSH:g} m/s"
    )
    assert reasons[3].startswith("header.frame_id must be 'world' or empty")
    assert reasons[4] == "the stamp t=0.5 s is in the past: the sim is at t=0.75 s"
    assert all(s[:2] == ("sim: push", DiagnosticStatus.WARN) for s in diagnose.statuses)


def test_a_push_applied_in_flight_and_the_pending_ones_dropped():
    box, diagnose = pushes()
    hop = hopper()
    box.on_push(push(0.0, 0.3))
    box.on_push(push(5.0, 0.1))
    assert box.apply(hop, 1.0, lambda: hop.time)  # the unstamped one, now
    ((name, level, message, values, t),) = diagnose.statuses
    assert level == DiagnosticStatus.OK and message.startswith("push applied in flight at t=0")
    assert values["vx_after"] == pytest.approx(values["vx_before"] + 0.3)
    assert values["energy_change_J"] == pytest.approx(
        0.5 * ROBOT.mass * (values["vx_after"] ** 2 - values["vx_before"] ** 2)
    )
    box.drop("the sim is done (max_strides reached)", lambda: 2.0)
    assert box.pending == []
    assert diagnose.statuses[-1][3] == {
        "stamp": 5.0,
        "dvx": 0.1,
        "dvz": 0.0,
        "reason": "the sim is done (max_strides reached)",
    }


# -- real-time pacing and descent --------------------------------------------------------------
def test_a_late_apex_moves_the_anchor_an_early_one_does_not():
    pacer = RealTimePacer(clock=FakeClock(10.0))
    pacer.anchor_at_apex(None, 0.0, 1.0)
    assert pacer.anchor == (10.0, 0.0)
    pacer.anchor_at_apex(10.4, 0.5, 1.0)  # due at 10.5: on time
    assert pacer.anchor == (10.0, 0.0)
    pacer.anchor_at_apex(10.8, 0.5, 1.0)  # 0.3 s late: paced from there
    assert pacer.anchor == (10.8, 0.5)
    assert pacer.sim_now(2.0, wall=11.0) == pytest.approx(0.9)
    pacer.restart()
    assert pacer.anchor is None


def test_wait_until_runs_idle_jobs_stops_when_interrupted_and_reanchors_when_behind():
    clock = FakeClock(0.0)
    pacer = RealTimePacer(clock=clock)
    cv = threading.Condition()
    ran = []
    pacer.idle_jobs.append(lambda: ran.append(clock.t))
    assert not pacer.wait_until(1.0, 1.0, 0.0, cv, lambda: True)
    assert pacer.anchor == (0.0, 0.0) and ran == [0.0]  # 1 s ahead: the job ran
    clock.t = 5.0  # 4 s behind t = 1.0
    assert pacer.wait_until(1.0, 1.0, 0.0, cv, lambda: False)
    assert pacer.anchor == (5.0, 1.0)
    clock.t = 5.0 + BEHIND / 2  # a little behind: kept
    assert pacer.wait_until(1.1, 1.0, 0.0, cv, lambda: False)
    assert pacer.anchor == (5.0, 1.0)


def descent_parts(clock):
    control, diagnose = Control(), Diagnostics()
    box = CommandArbiter(control, diagnose, clock=clock)
    world = World(publish_terrain=lambda msg: None)
    world.new_noise(0, 0.0, 0.0, 0.0)
    pacer = RealTimePacer(clock=clock)
    return RealTimeDescent(box, world, Pushes(control, diagnose), pacer), box, diagnose


def test_the_real_time_descent_applies_a_command_before_its_touchdown():
    clock = FakeClock(0.0)
    descent, box, diagnose = descent_parts(clock)
    hop = hopper()
    box.open_window(True, hop.index, hop.time)
    played = []

    def play(d):
        played.append(d.angle)
        if len(played) == 1:
            box.add(0.2, arrival=0.01)  # 10 ms after the apex
            return False, None
        return True, None

    timeline, source = descent.run(hop, "mirror", 1.0, hop.time, play, lambda: hop.time)
    assert played == [hop.fallback_angle("mirror"), 0.2]  # the leg shows the new angle
    assert timeline.angle == 0.2 and source["message"] == "command applied"
    t_touchdown = hop.descent(0.2).deadline
    assert source["values"]["margin_s"] == pytest.approx(t_touchdown - 0.01)
    assert box.window is None and not diagnose.statuses and not descent.pacer.idle_jobs


def test_the_real_time_descent_refuses_a_command_after_its_touchdown():
    clock = FakeClock(0.0)
    descent, box, diagnose = descent_parts(clock)
    hop = hopper()
    box.open_window(True, hop.index, hop.time)
    calls = []

    def play(d):
        calls.append(d)
        if len(calls) == 1:
            box.add(0.2, arrival=5.0)  # long after any touchdown
            return False, None
        return True, None

    timeline, source = descent.run(hop, "mirror", 1.0, hop.time, play, lambda: hop.time)
    assert timeline.angle == hop.fallback_angle("mirror")
    assert source["values"]["fallback"] == "mirror"
    assert source["values"]["reason"].startswith("late: arrived at t=5.000000 s")
    ((_, level, message, values, t),) = diagnose.statuses
    assert message.startswith("command refused: late") and t == pytest.approx(5.0)
    assert values["angle_in_effect"] == hop.fallback_angle("mirror")


# -- outputs ----------------------------------------------------------------------------------
class FakeNode:
    def __init__(self):
        self.created = []

    def create_publisher(self, kind, name, qos):
        pub = SimpleNamespace(topic_name="/" + name, sent=[])
        pub.publish = pub.sent.append
        self.created.append(name)
        return pub


def test_outputs_stamp_diagnostics_not_before_the_last_clock():
    node = FakeNode()
    out = Outputs(node)
    assert set(out.pubs) == set(STREAM) and "slip/robot" in node.created
    assert out.last_clock == -math.inf
    out.diagnose("sim: x", DiagnosticStatus.OK, "m", {"v": 0.5}, 1.25)
    stream = out.new_stream(ROBOT.leg_length, None)
    stream.clock(2.0)
    out.new_stream(ROBOT.leg_length, None)  # a reset: /clock goes on
    assert out.last_clock == 2.0
    out.diagnose("sim: x", DiagnosticStatus.OK, "m", {}, 1.0)
    first, second = out.pubs["/diagnostics"].sent
    assert (first.header.stamp.sec, first.header.stamp.nanosec) == (1, 250_000_000)
    assert first.status[0].values[0].value == "0.5"
    assert (second.header.stamp.sec, second.header.stamp.nanosec) == (2, 0)
    out.publish_robot(ROBOT)
    assert robot_message(ROBOT).startswith('{"mass": 4.0')
