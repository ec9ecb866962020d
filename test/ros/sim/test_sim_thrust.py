"""The sim node's thrust command over real DDS: /slip/leg_command (sensor_msgs/JointState,
leg_angle rad and leg_length m = l0*(1 + u)) beside /slip/touchdown_angle.

The energy a thrust gives is measured on /slip/apex (m*g*z + m*vx^2/2 of consecutive
apexes) and compared with the closed form 1/2 k [(l0(1+u) - l_min)^2 - (l0 - l_min)^2],
l_min taken from the stance samples of /slip/leg."""

import json
from itertools import pairwise

import pytest

rclpy = pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64, String  # noqa: E402
from support.messages import KEEP_ALL, LATCHED, stamp  # noqa: E402
from support.robot import ROBOT, fixed_point  # noqa: E402
from support.waiting import wait_for  # noqa: E402

pytestmark = pytest.mark.ros

L0, K, M, G = ROBOT.leg_length, ROBOT.stiffness, ROBOT.mass, ROBOT.gravity
OK, WARN = DiagnosticStatus.OK, DiagnosticStatus.WARN


def leg(angle, length, names=("leg_angle", "leg_length")):
    msg = JointState()
    msg.name = list(names)
    msg.position = [float(angle), float(length)][: len(names)]
    return msg


class Sender(Node):
    """Answers the i-th /slip/apex with the messages plan(i) (JointState -> /slip/leg_command,
    Float64 -> /slip/touchdown_angle), in order."""

    def __init__(self, context, plan):
        super().__init__("thrust_sender", context=context)
        self.plan, self.count = plan, 0
        self.leg_pub = self.create_publisher(JointState, "/slip/leg_command", KEEP_ALL)
        self.angle_pub = self.create_publisher(Float64, "/slip/touchdown_angle", KEEP_ALL)
        self.create_subscription(Odometry, "/slip/apex", self._on_apex, KEEP_ALL)

    def _on_apex(self, msg):
        for m in self.plan(self.count):
            (self.leg_pub if isinstance(m, JointState) else self.angle_pub).publish(m)
        self.count += 1


@pytest.fixture
def sending(harness, ctx):
    """make(params, plan) -> a harness whose commander is a Sender of plan."""

    def make(params, plan):
        h = harness(params)
        h.cmd = Sender(ctx, plan)
        h.ex.add_node(h.cmd)
        wait_for(
            lambda: (
                h.sim._leg_command_sub.get_publisher_count() >= 1
                and h.sim._command_sub.get_publisher_count() >= 1
                and h.sim._pubs["/slip/apex"].get_subscription_count() >= 2
            ),
            10.0,
            "sender discovery",
        )
        return h

    return make


def energy(apex):
    return M * (G * apex.pose.pose.position.z + 0.5 * apex.twist.twist.linear.x**2)


def closed_form(u, l_min):
    return 0.5 * K * ((L0 * (1 + u) - l_min) ** 2 - (L0 - l_min) ** 2)


def stance_legs(h, k):
    """/slip/leg samples strictly inside stance k (between its touchdown and liftoff)."""
    r = h.rec
    t_td, t_lo = stamp(r.msgs["/slip/touchdown"][k]), stamp(r.msgs["/slip/liftoff"][k])
    return [j for j in r.msgs["/slip/leg"] if t_td < stamp(j) < t_lo]


def stride_reset_stride(h):
    """A one-stride run (max_strides 1), /sim/reset, the same again: 4 apexes."""
    h.run(timeout=30)
    h.settle("/slip/apex", 2)
    ok, message = h.sim.reset()
    assert ok, message
    wait_for(
        lambda: len(h.rec.msgs["/slip/apex"]) >= 4 and h.sim.done.is_set(), 30, "second stride"
    )


def stride_values(h):
    return [h.rec.values(s) for s in h.rec.statuses("sim: stride", OK)]


# ----------------------------------------------------------------------------------------
def test_thrust_changes_the_apex_energy_by_the_closed_form(sending):
    """u = +0.03 at the fixed point, then u = -0.02: each next apex's energy (from /slip/apex)
    changes by 1/2 k [(l0(1+u) - l_min)^2 - (l0 - l_min)^2], l_min from the /slip/leg stance
    samples at 5 kHz; /diagnostics reports the thrust and the same energy change; the leg
    joint state switches its rest length at maximum compression and lifts off at it."""
    gamma = fixed_point()
    thrusts = [0.03, -0.02]
    h = sending(
        {"max_strides": 2, "command_timeout": 5.0, "state_rate": 5000.0, "marker_rate": 0.0},
        lambda i: [leg(gamma, L0 * (1 + thrusts[i]))] if i < len(thrusts) else [],
    )
    h.run(timeout=60)
    h.settle("/slip/apex", 3)
    h.drain()
    apex = h.rec.msgs["/slip/apex"]
    values = stride_values(h)
    applied = h.rec.statuses("sim: command", OK)
    assert len(values) == 2 and len(applied) == 2
    assert not [s.message for s in h.rec.statuses() if s.level != OK]
    for k, u in enumerate(thrusts):
        measured = energy(apex[k + 1]) - energy(apex[k])
        legs = stance_legs(h, k)
        l_min = min(j.position[1] for j in legs)
        expected = closed_form(u, l_min)
        print(
            f"\nu={u:+.3f}: apex energy {energy(apex[k]):.9f} -> {energy(apex[k + 1]):.9f} J, "
            f"change {measured:.9f} J; closed form at the sampled l_min={l_min:.9f} m: "
            f"{expected:.9f} J; reported {values[k]['energy_change']} J"
        )
        assert abs(measured) > 1.0  # a real change (about 2 J)
        assert measured == pytest.approx(expected, abs=2e-4)
        assert float(values[k]["energy_change"]) == pytest.approx(measured, abs=1e-6)
        assert float(values[k]["thrust"]) == pytest.approx(u, abs=1e-12)
        assert float(values[k]["min_leg_length"]) == pytest.approx(l_min, abs=1e-5)
        a = h.rec.values(applied[k])
        assert a["topic"] == "/slip/leg_command" and float(a["applied_thrust"]) == pytest.approx(
            u, abs=1e-12
        )
        # spring force = k (rest - l): rest length l0 up to maximum compression, l0(1+u) after
        rest = [j.effort[1] / K + j.position[1] for j in legs]
        i_min = min(range(len(legs)), key=lambda i: legs[i].position[1])
        assert all(abs(x - L0) < 1e-9 for x in rest[:i_min])
        assert all(abs(x - L0 * (1 + u)) < 1e-9 for x in rest[i_min + 1 :])
        # the foot leaves the ground at the new rest length (u > 0) and the leg holds it up to
        # the apex
        t_lo, t_apex = stamp(h.rec.msgs["/slip/liftoff"][k]), stamp(apex[k + 1])
        rise = [j for j in h.rec.msgs["/slip/leg"] if t_lo < stamp(j) < t_apex]
        if u > 0:
            assert rise and all(
                abs(j.position[1] - L0 * (1 + u)) < 1e-9 and j.effort[1] == 0.0 for j in rise
            )


def test_refused_leg_commands_are_reported_and_the_fallback_applies(sending):
    """Beyond max_thrust, NaN, infinite, unknown joint names, a missing position, an angle out
    of range: each refused on /diagnostics with the value and the reason; a valid command
    later in the window applies, otherwise the fallback with thrust 0."""
    gamma = fixed_point()
    nan, inf = float("nan"), float("inf")
    plan = {
        0: [leg(gamma, L0 * 1.08)],  # beyond max_thrust 0.05
        1: [
            leg(gamma, nan),
            leg(nan, L0),
            leg(gamma, inf),
            leg(2.0, L0),
            leg(gamma, L0, names=("leg_angle", "knee")),
            leg(gamma, L0 * 1.03),
        ],
        2: [leg(gamma, L0, names=("leg_angle",))],  # one joint only
        3: [leg(gamma, L0 * 0.97)],
    }
    # every command must arrive inside its window (2 s: generous beside a loaded machine)
    h = sending(
        {"max_strides": 4, "command_timeout": 2.0, "fallback": "mirror"}, lambda i: plan.get(i, [])
    )
    h.run(timeout=40)
    h.settle("/slip/apex", 5)
    h.settle("/diagnostics", 4 + 4 + 7)
    r = h.rec
    refused = [
        r.values(s)
        for s in r.statuses("sim: command", WARN)
        if s.message.startswith("command refused")
    ]
    fallbacks = [
        r.values(s) for s in r.statuses("sim: command", WARN) if s.message.startswith("fallback")
    ]
    applied = [r.values(s) for s in r.statuses("sim: command", OK)]
    assert [v["stride"] for v in refused] == ["0", "1", "1", "1", "1", "1", "2"]
    assert all(v["topic"] == "/slip/leg_command" for v in refused)
    reasons = [v["reason"] for v in refused]
    print("\n" + "\n".join(reasons))
    assert (
        reasons[0].startswith("thrust beyond the actuator limit")
        and "max_thrust = 0.05" in reasons[0]
    )
    assert "0.297" in reasons[0] and "0.08" in reasons[0]  # the value, in m and as u
    assert reasons[1] == "leg_length NaN" and reasons[2] == "leg_angle NaN"
    assert reasons[3] == "leg_length infinite (inf)" and reasons[4].startswith(
        "leg_angle out of range"
    )
    assert reasons[5].startswith("joints must be leg_angle and leg_length") and "knee" in reasons[5]
    assert reasons[6].startswith("joints must be") and "['leg_angle']" in reasons[6]
    assert "position=[" in refused[0]["value"] and "0.297" in refused[0]["value"]
    assert [v["stride"] for v in fallbacks] == ["0", "2"]
    assert all(v["fallback"] == "mirror" and float(v["applied_thrust"]) == 0.0 for v in fallbacks)
    assert fallbacks[0]["reason"].startswith("thrust beyond")
    assert [v["stride"] for v in applied] == ["1", "3"]
    assert [float(v["applied_thrust"]) for v in applied] == pytest.approx([0.03, -0.03], abs=1e-12)
    strides = stride_values(h)
    assert [float(v["thrust"]) for v in strides] == pytest.approx(
        [0.0, 0.03, 0.0, -0.03], abs=1e-12
    )
    apex = r.msgs["/slip/apex"]
    e = [energy(a) for a in apex]
    assert e[1] == pytest.approx(e[0], abs=1e-8)  # the fallback stride: no thrust
    assert e[2] - e[1] > 1.0 and e[3] == pytest.approx(e[2], abs=1e-8) and e[4] - e[3] < -1.0
    assert [float(v["energy_change"]) for v in strides] == pytest.approx(
        [b - a for a, b in pairwise(e)], abs=1e-6
    )


def test_zero_thrust_leg_command_is_the_float64_stride(sending):
    """The same stride from the same apex: Float64 angle, then (after /sim/reset) the
    leg_command with leg_length = l0; the events on /slip/touchdown, /slip/liftoff and
    /slip/apex are the same, the stride reports thrust 0 and no energy change."""
    gamma = fixed_point() + 0.03  # off the fixed point: the apex changes
    plan = {0: [Float64(data=gamma)], 2: [leg(gamma, L0)]}
    h = sending({"max_strides": 1, "command_timeout": 5.0}, lambda i: plan.get(i, []))
    stride_reset_stride(h)
    h.drain()
    r = h.rec

    def state(m):
        p, v, q = m.pose.pose.position, m.twist.twist.linear, m.pose.pose.orientation
        return (p.x, p.z, v.x, v.z, q.y, q.w)

    apex, td, lo = r.msgs["/slip/apex"], r.msgs["/slip/touchdown"], r.msgs["/slip/liftoff"]
    assert state(apex[2]) == state(apex[0])  # both from the start apex
    assert state(td[1]) == state(td[0]) and state(lo[1]) == state(lo[0])
    assert state(apex[3]) == state(apex[1])
    assert stamp(apex[3]) - stamp(apex[2]) == pytest.approx(
        stamp(apex[1]) - stamp(apex[0]), abs=1e-9
    )
    assert abs(apex[1].twist.twist.linear.x - 1.0) > 1e-3  # not the fixed point
    applied = [r.values(s) for s in r.statuses("sim: command", OK)]
    assert [v["topic"] for v in applied] == ["/slip/touchdown_angle", "/slip/leg_command"]
    assert all(
        float(v["applied_thrust"]) == 0.0 and float(v["applied_angle"]) == gamma for v in applied
    )
    strides = stride_values(h)
    assert [float(v["thrust"]) for v in strides] == [0.0, 0.0]
    assert [float(v["energy_change"]) for v in strides] == [0.0, 0.0]
    assert strides[0]["energy_J"] == strides[1]["energy_J"]


def test_max_thrust_takes_effect_at_reset_and_is_on_slip_robot(sending):
    """max_thrust 0.02 set while running: u = 0.03 still applies; after /sim/reset it is
    refused, and /slip/robot says max_thrust 0.02."""
    gamma = fixed_point()
    got = []
    h = sending(
        {"max_strides": 1, "command_timeout": 0.5},
        lambda i: [leg(gamma, L0 * 1.03)] if i in (0, 2) else [],
    )
    h.extra_node("robot_listener").create_subscription(
        String, "/slip/robot", lambda m: got.append(json.loads(m.data)), LATCHED
    )
    wait_for(lambda: got, 10.0, "/slip/robot")
    assert got[0]["max_thrust"] == 0.05
    assert h.sim.set_parameters([Parameter("max_thrust", value=0.02)])[0].successful
    bad = h.sim.set_parameters([Parameter("max_thrust", value=0.6)])[0]
    assert not bad.successful
    stride_reset_stride(h)
    wait_for(lambda: len(got) >= 2, 10.0, "/slip/robot after the reset")
    assert got[1] == {**got[0], "max_thrust": 0.02}
    h.settle("/diagnostics", 5)
    strides = stride_values(h)
    assert [float(v["thrust"]) for v in strides] == pytest.approx([0.03, 0.0], abs=1e-12)
    refused = [
        h.rec.values(s)
        for s in h.rec.statuses("sim: command", WARN)
        if s.message.startswith("command refused")
    ]
    assert len(refused) == 1 and "max_thrust = 0.02" in refused[0]["reason"]


def test_real_time_leg_command_applies_its_thrust(sending):
    """Paced (real time): the leg command sent at the apex applies angle and thrust."""
    gamma = fixed_point()
    h = sending(
        {"max_strides": 1, "real_time_factor": 1.0, "state_rate": 2000.0},
        lambda i: [leg(gamma, L0 * 1.02)] if i == 0 else [],
    )
    h.run(timeout=30)
    h.settle("/slip/apex", 2)
    h.drain()
    apex = h.rec.msgs["/slip/apex"]
    strides = stride_values(h)
    warn = [(s.message, h.rec.values(s)) for s in h.rec.statuses("sim: command", WARN)]
    assert len(strides) == 1 and strides[0]["angle_source"] == "command", warn
    assert float(strides[0]["thrust"]) == pytest.approx(0.02, abs=1e-12)
    measured = energy(apex[1]) - energy(apex[0])
    l_min = min(j.position[1] for j in stance_legs(h, 0))
    assert measured == pytest.approx(closed_form(0.02, l_min), abs=5e-3)  # l_min sampled at 2 kHz
    assert float(strides[0]["energy_change"]) == pytest.approx(measured, abs=1e-6)
