"""`analyze` on a bag with thrust, recorded for real: the sim node (lock-step) and the
recorder as separate processes, and a commander in this process (rclpy) that answers
each /slip/apex with a /slip/leg_command of known thrust (or a /slip/touchdown_angle)
at the apex's fixed-point angle and publishes /slip/behavior labels as the planner does;
both processes ended with SIGINT to their process groups.

Checked against what was sent and against computations independent of the analysis:
the thrust column equals the thrust sent; energy_change_J equals the closed form
k/2 [max(0, l0(1+u) - l_min)^2 - (l0 - l_min)^2] with l_min the sim's reported
min_leg_length, and the same with l_min and the next apex from an independent polar
integration (support.polar.reference_stride), to 1e-6 relative; the residuals against the
stride map re-run at the stride's thrust are as small as on a conservative run; a thrust
stride gets no Fig. 7 area or line; the text and JSON output name the energy change per
behaviour and the speed/height behaviours' steady states; energy.png is written.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time

import numpy as np
import pytest
from support.domains import quiet_domain_id
from support.markers import needs_rclpy
from support.polar import reference_stride
from support.processes import ros_args
from support.recording import Recording, analyze_json
from support.robot import ROBOT

from slip_ros.analysis.events import read_events
from slip_ros.bag import BagReader
from slip_ros.cli import analyze
from slip_ros.model.hopper import fixed_point_angle
from slip_ros.model.stride import stride

pytestmark = [pytest.mark.ros, needs_rclpy("the recording")]

os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
M, K, L0, G = ROBOT.mass, ROBOT.stiffness, ROBOT.leg_length, ROBOT.gravity
VS = ROBOT.velocity_scale
STRIDES = 13  # max_strides: strides 0..12 complete, 13 incomplete

# stride -> (behaviour label, thrust u; None = /slip/touchdown_angle)
PLAN = {
    0: ("speed", 0.03),
    1: ("speed", 0.03),
    2: ("speed", 0.03),
    3: ("run", None),
    4: ("run", None),
    5: ("run", None),
    6: ("run", 0.0),
    7: ("height", -0.03),
    8: ("height", -0.03),
}
AFTER = ("hold_energy", None)
#: stride 6: first a leg command beyond max_thrust (refused by the sim), then the valid
#: one (on one topic, so that they arrive in this order)
REFUSED_AT, REFUSED_U = 6, 0.2


def planned(i: int):
    return PLAN.get(i, AFTER)


class Commander:
    """An rclpy node in this process: at the i-th /slip/apex it publishes the behaviour
    label when it changes (latched, as the planner does), its prediction of the next apex
    (/slip/prediction, stamped with the apex; the scalar stride map at the thrust), then
    the stride's command at the apex's fixed-point angle: a JointState (leg_angle,
    leg_length = l0 (1 + u)) stamped with the apex, or a Float64 angle."""

    def __init__(self, domain: int):
        import rclpy
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64, String

        from slip_ros.nodes.common import SpinThread

        self._rclpy, self._JointState, self._Float64, self._String = (
            rclpy,
            JointState,
            Float64,
            String,
        )
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("thrust_commander", context=self.context)
        keep_all = QoSProfile(
            history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE
        )
        latched = QoSProfile(
            depth=1,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        self.leg = self.node.create_publisher(JointState, "/slip/leg_command", keep_all)
        self.angle = self.node.create_publisher(Float64, "/slip/touchdown_angle", keep_all)
        self.behavior = self.node.create_publisher(String, "/slip/behavior", latched)
        self.prediction = self.node.create_publisher(Odometry, "/slip/prediction", keep_all)
        self._Odometry = Odometry
        self.node.create_subscription(Odometry, "/slip/apex", self._on_apex, keep_all)
        self.sent: list[dict] = []  # per apex: label, u, angle, apex
        self.errors: list[str] = []
        self._label = None
        executor = SingleThreadedExecutor(context=self.context)
        executor.add_node(self.node)
        self.spin = SpinThread(executor, "commander").start()

    def _on_apex(self, msg) -> None:
        i = len(self.sent)
        v, z = msg.twist.twist.linear.x, msg.pose.pose.position.z
        label, u = planned(i)
        try:
            gamma = fixed_point_angle(ROBOT, v, z)
        except ValueError as exc:  # reported by the test, not raised in a callback
            self.errors.append(f"apex {i}: {exc}")
            return
        nxt = stride(v / VS, z / L0, gamma, ROBOT.R, thrust=u or 0.0)
        self.sent.append(
            {
                "label": label,
                "u": u,
                "angle": gamma,
                "speed": v,
                "height": z,
                "predicted": (nxt.apex_speed * VS, nxt.apex_height * L0),
            }
        )
        if label != self._label:
            self.behavior.publish(self._String(data=label))
            self._label = label
        p = self._Odometry()
        p.header = msg.header
        p.twist.twist.linear.x, p.pose.pose.position.z = self.sent[-1]["predicted"]
        self.prediction.publish(p)
        if i == REFUSED_AT:
            self.leg.publish(self._leg(msg, gamma, REFUSED_U))
        if u is None:
            self.angle.publish(self._Float64(data=gamma))
        else:
            self.leg.publish(self._leg(msg, gamma, u))

    def _leg(self, apex, gamma, u):
        cmd = self._JointState()
        cmd.header.stamp = apex.header.stamp  # the apex it answers (as /slip/prediction)
        cmd.name = ["leg_angle", "leg_length"]
        cmd.position = [float(gamma), L0 * (1.0 + u)]
        return cmd

    def subscribers(self) -> int:
        return min(
            p.get_subscription_count()
            for p in (self.leg, self.angle, self.behavior, self.prediction)
        )

    def close(self) -> None:
        self.spin.stop()
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    domain = quiet_domain_id(210, 219)
    with Recording(tmp_path_factory.mktemp("thrust_bag"), domain) as recording:
        commander = recording.attach(Commander(domain))
        deadline = time.monotonic() + 30
        while commander.subscribers() < 1 and time.monotonic() < deadline:  # the recorder
            assert recording.recorder.popen.poll() is None, recording.recorder.output()
            time.sleep(0.05)
        assert commander.subscribers() >= 1, "the recorder did not subscribe"
        # start gate: the first apex waits for the recorder's and the commander's subscriptions
        sim = recording.start(
            "sim",
            *ros_args(
                real_time_factor=0.0,
                max_strides=STRIDES,
                wait_for_subscribers=2,
                command_timeout=10.0,
            ),
            "--log-level",
            "warn",
        )
        code = sim.popen.wait(timeout=120)
        assert code == 0, sim.output()[-3000:]
        time.sleep(0.5)  # the last messages reach the recorder
    assert not commander.errors, commander.errors
    assert len(commander.sent) == STRIDES + 1, len(commander.sent)
    return recording.bag, commander.sent


@pytest.fixture(scope="module")
def analysed(recorded):
    bag, _ = recorded
    done = analyze_json(bag, bag.parent / "analysis")
    return {**done, "rows": done["doc"]["table"]}


def _sim_strides(bag):
    """The sim's "sim: stride" OK values per start apex time, read with mcap_ros2."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = {}
    with open(next(bag.glob("*.mcap")), "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, _, _, msg in reader.iter_decoded_messages(topics=["/diagnostics"]):
            for s in msg.status:
                level = s.level
                level = (
                    int.from_bytes(level, "little")
                    if isinstance(level, (bytes, bytearray))
                    else int(level)
                )
                if s.name == "sim: stride" and level == 0:
                    values = {kv.key: kv.value for kv in s.values}
                    out[int(values["stride"])] = {
                        k: float(values[k])
                        for k in (
                            "thrust",
                            "energy_change",
                            "min_leg_length",
                            "start_speed",
                            "start_height",
                            "touchdown_angle",
                        )
                    }
    return out


def _closed_form(u, l_min):
    return 0.5 * K * (max(0.0, L0 * (1.0 + u) - l_min) ** 2 - (L0 - l_min) ** 2)


def test_every_stride_recorded_and_ok(analysed):
    s, rows = analysed["summary"], analysed["rows"]
    assert s["strides"] == STRIDES + 1 and s["outcomes"] == {"ok": STRIDES, "incomplete": 1}
    assert s["errors"] == [] and s["warnings"] == [], (s["errors"], s["warnings"])
    assert [r["behavior"] for r in rows] == [planned(i)[0] for i in range(len(rows))]


def test_thrust_column_is_what_was_sent(recorded, analysed):
    _, sent = recorded
    for r, c in zip(analysed["rows"], sent, strict=True):
        u = 0.0 if c["u"] is None else c["u"]
        assert r["thrust"] == pytest.approx(u, abs=1e-12), r["stride"]
        assert r["command_deg"] == pytest.approx(math.degrees(c["angle"]), abs=1e-12)
        assert r["command_topic"] == (
            "/slip/touchdown_angle" if c["u"] is None else "/slip/leg_command"
        )
        assert r["speed_mps"] == c["speed"] and r["height_m"] == c["height"]
    refused = analysed["rows"][REFUSED_AT]
    assert refused["thrust"] == 0.0 and refused["command_topic"] == "/slip/leg_command"
    assert (
        "command refused" in refused["notes"]
        and "thrust beyond the actuator limit" in refused["notes"]
    )


def test_energy_change_is_the_closed_form(recorded, analysed):
    bag, sent = recorded
    sim = _sim_strides(bag)
    rows = [r for r in analysed["rows"] if r["outcome"] == "ok"]
    assert len(sim) == len(rows) == STRIDES
    gains = []
    for r in rows:
        k = r["stride"]
        rep = sim[k]
        u = 0.0 if sent[k]["u"] is None else sent[k]["u"]
        assert rep["thrust"] == pytest.approx(u, abs=1e-12)
        assert rep["start_speed"] == r["speed_mps"] and rep["start_height"] == r["height_m"]
        # the apex energies, computed here from the recorded apexes
        e0 = M * (G * r["height_m"] + 0.5 * r["speed_mps"] ** 2)
        e1 = M * (G * r["next_height_m"] + 0.5 * r["next_speed_mps"] ** 2)
        assert r["energy_J"] == pytest.approx(e0, rel=1e-15)
        assert r["energy_change_J"] == pytest.approx(e1 - e0, rel=1e-12, abs=1e-12)
        closed = _closed_form(u, rep["min_leg_length"])
        assert r["energy_change_J"] == pytest.approx(closed, rel=1e-6, abs=1e-9), k
        assert r["energy_change_model_J"] == pytest.approx(closed, rel=1e-6, abs=1e-9), k
        assert rep["energy_change"] == pytest.approx(r["energy_change_J"], rel=1e-6, abs=1e-9)
        # an independent polar integration from the recorded apex and touchdown angle
        ref = reference_stride(
            r["speed_mps"] / VS, r["height_m"] / L0, math.radians(r["touchdown_deg"]), ROBOT.R, u
        )
        lmin = ref["switch_length"] * L0
        assert lmin == pytest.approx(rep["min_leg_length"], rel=1e-8)
        assert r["energy_change_J"] == pytest.approx(_closed_form(u, lmin), rel=1e-6, abs=1e-9)
        assert r["next_speed_mps"] == pytest.approx(ref["apex_speed"] * VS, abs=1e-8)
        assert r["next_height_m"] == pytest.approx(ref["apex_height"] * L0, abs=1e-8)
        if u:
            gains.append(r["energy_change_J"])
            assert np.sign(r["energy_change_J"]) == np.sign(u) and abs(r["energy_change_J"]) > 0.1
    assert len(gains) == 5


def test_residuals_at_the_thrust_as_small_as_conservative(analysed):
    rows = [r for r in analysed["rows"] if r["outcome"] == "ok"]
    for r in rows:
        assert abs(r["residual_speed_mps"]) <= 1e-9 and abs(r["residual_height_m"]) <= 1e-9, r[
            "stride"
        ]
        assert abs(r["residual_x_m"]) <= 1e-9
    res = analysed["summary"]["largest_residual"]
    assert res["residual_speed_mps"] <= 1e-9 and res["residual_height_m"] <= 1e-9
    assert analysed["summary"]["energy"]["largest_energy_residual_J"] <= 1e-8
    assert res["planner_residual_speed_mps"] <= 1e-8 and res["planner_residual_height_m"] <= 1e-8


def test_no_fig7_label_on_a_thrust_stride(analysed):
    for r in analysed["rows"]:
        if r["outcome"] != "ok":
            continue
        if r["thrust"] != 0:
            assert r["area"] == "" and r["line"] == "", r["stride"]
            assert r["period"] is None  # its energy changed: no return
        else:
            assert r["area"] == "2/3" and r["line"] == "first_order" and r["period"] == 1, r[
                "stride"
            ]


def test_summary_energy_and_targets(analysed):
    s, rows = analysed["summary"], analysed["rows"]
    e = s["energy"]
    ok = [r for r in rows if r["outcome"] == "ok"]
    assert e["start_J"] == rows[0]["energy_J"] and e["end_J"] == rows[-1]["energy_J"]
    assert e["change_J"] == pytest.approx(rows[-1]["energy_J"] - rows[0]["energy_J"], rel=1e-12)
    assert e["thrust_min"] == pytest.approx(-0.03, abs=1e-12) and e["thrust_max"] == pytest.approx(
        0.03, abs=1e-12
    )
    assert e["thrust_strides"] == 5
    per = e["per_behavior"]
    assert per["speed"]["energy_change_J"] == pytest.approx(
        sum(r["energy_change_J"] for r in ok[:3]), rel=1e-12
    )
    assert per["speed"]["energy_change_J"] > 0 > per["height"]["energy_change_J"]
    assert abs(per["run"]["energy_change_J"]) < 1e-9 and per["run"]["thrust_strides"] == 0
    assert abs(per["hold_energy"]["energy_change_J"]) < 1e-9
    segs = {(g["behavior"], g["first_stride"]): g for g in s["behavior_targets"]}
    speed, height, hold = segs["speed", 0], segs["height", 7], segs["hold_energy", 9]
    for g, n in ((speed, 3), (height, 2)):
        st = g["steady"]
        assert g["strides"] == n and g["thrust_strides"] == n
        assert st["period"] == 1 and st["strides_to_settle"] == n and st["in_next_behavior"]
        assert st["repeats"] >= 3 and g["reached"] is True
        # the settled apex is the next behaviour's start apex, and it repeats
        after = rows[g["last_stride"] + 1]
        assert st["apexes"][0]["speed_mps"] == after["speed_mps"]
        assert st["apexes"][0]["height_m"] == after["height_m"]
        assert g["final_apex"]["speed_mps"] == rows[g["last_stride"]]["next_speed_mps"]
        assert g["energy_change_J"] == pytest.approx(
            g["energy_end_J"] - g["energy_start_J"], rel=1e-9
        )
        # the planner's (here: the commander's) prediction of the final apex, recorded
        pred = g["prediction_of_final_apex"]
        assert abs(pred["residual_speed_mps"]) <= 1e-8 and abs(pred["residual_height_m"]) <= 1e-8
    assert speed["final_apex"]["energy_J"] > speed["start_apex"]["energy_J"] + 1.0
    run = segs["run", 3]
    assert run["steady"]["strides_to_settle"] == 0 and not run["steady"]["in_next_behavior"]
    # hold_energy: the energy it started with, held to the integration's rounding; the
    # recording ends inside its last stride, so its final apex is its last complete one
    assert hold["energy_drift_J"] < 1e-9 and hold["final_stride"] == STRIDES - 1
    assert hold["energy_start_J"] == rows[9]["energy_J"] and hold["steady"]["period"] == 1


def test_text_report_names_the_energy(recorded, tmp_path, capsys):
    bag, _ = recorded
    assert analyze.main([str(bag), "--no-plots", "--out", str(tmp_path / "text")]) == 0
    text = capsys.readouterr().out
    assert "energy change per behaviour: speed +" in text and "height -" in text
    assert "thrust +0.0300" in text and "thrust -0.0300" in text
    header = next(line for line in text.splitlines() if "stride" in line and "E0 J" in line)
    assert "thrust" in header and "dE J" in header
    assert "settled after 3 stride(s)" in text and "target reached" in text


def test_energy_plot_written(analysed):
    data = (analysed["out"] / "energy.png").read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    assert analysed["summary"]["outputs"]["energy_plot"].endswith("energy.png")


def test_leg_commands_decoded_alike_by_every_decoder(recorded):
    bag, sent = recorded
    events = {d: read_events(BagReader(bag), d) for d in ("numpy", "rclpy", "mcap_ros2")}
    ref = events["mcap_ros2"]
    # what the commander sent: 5 thrust strides, one leg command without thrust, one refused
    assert ref.leg_command_t.size == 7 and ref.leg_command_shape_ok.all()
    legs = [c for c in sent if c["u"] is not None]
    assert sorted(ref.leg_command_length.tolist()) == sorted(
        [L0 * (1 + c["u"]) for c in legs] + [L0 * (1 + REFUSED_U)]
    )
    for name, ev in events.items():
        for f in (
            "leg_command_t",
            "leg_command_angle",
            "leg_command_length",
            "leg_command_shape_ok",
            "leg_command_key",
            "command_t",
            "command",
            "command_key",
        ):
            assert np.array_equal(getattr(ev, f), getattr(ref, f)), (name, f)
        assert ev.robots == ref.robots and len(ev.robots) == 1


def _rewrite(bag, out, keep=lambda m: True, change=lambda m: (m.data, m.log_time_ns)):
    """A copy of the bag with only the messages keep() takes, each as change() gives it."""
    from slip_ros.bag import BagWriter

    reader = BagReader(bag)
    msgs = [m for m in reader.messages() if keep(m)]
    with BagWriter(out, [reader.topics[t] for t in sorted({m.topic for m in msgs})]) as w:
        for m in msgs:
            data, log_time = change(m)
            w.write(m.topic, data, log_time, m.publish_time_ns, m.sequence)
    return out


def _thrusts(out, capsys, *extra):
    assert analyze.main([str(out), "--json", "--no-plots", *extra]) == 0
    s = json.loads(capsys.readouterr().out)
    rows = json.loads((out.parent / f"{out.name}_analysis" / "analysis.json").read_text())["table"]
    return s, rows


def test_without_the_sims_reports_the_first_valid_command(recorded, tmp_path, capsys):
    """No /diagnostics: each stride's command is the first valid message of its window
    (stride 6: the leg command beyond max_thrust is passed over for the next one)."""
    bag, sent = recorded
    out = _rewrite(bag, tmp_path / "no_diagnostics", keep=lambda m: m.topic != "/diagnostics")
    s, rows = _thrusts(out, capsys)
    for r, c in zip(rows, sent, strict=True):
        assert r["thrust"] == pytest.approx(0.0 if c["u"] is None else c["u"], abs=1e-12), r[
            "stride"
        ]
        assert r["angle_source"] == ""  # the sim's report is what tells
    assert rows[REFUSED_AT]["command_topic"] == "/slip/leg_command"
    assert s["largest_residual"]["residual_speed_mps"] <= 1e-9
    assert s["largest_residual"]["residual_height_m"] <= 1e-9


def test_unstamped_leg_commands_taken_from_the_sims_reports(recorded, tmp_path, capsys):
    """Leg commands with a zero header stamp (logged at 0 by the recorder) cannot be placed
    by their time; the sim's "command applied" reports give each stride's thrust, and the
    analysis says so once and on each such stride."""
    bag, sent = recorded

    def unstamped(m):
        if m.topic != "/slip/leg_command":
            return m.data, m.log_time_ns
        return m.data[:4] + bytes(8) + m.data[12:], 0

    out = _rewrite(bag, tmp_path / "unstamped", change=unstamped)
    s, rows = _thrusts(out, capsys)
    for r, c in zip(rows, sent, strict=True):
        assert r["thrust"] == pytest.approx(0.0 if c["u"] is None else c["u"], abs=1e-12), r[
            "stride"
        ]
        assert r["command_deg"] == pytest.approx(math.degrees(c["angle"]), abs=1e-12)
    # stride 0 (apex at t = 0) still finds its message; the other leg-command strides do not
    moved = [r["stride"] for r in rows if "matches the command the sim applied" in r["notes"]]
    assert moved == [1, 2, 6, 7, 8], moved
    assert any(
        w.startswith("5 stride(s): the command the sim reports applying") for w in s["warnings"]
    )
    assert s["largest_residual"]["residual_speed_mps"] <= 1e-9


def test_steady_state_search():
    """The smallest period and the earliest stride from which the apexes repeat."""
    from slip_ros.analysis.targets import steady_state

    a, b, c = (1.0, 0.35), (-1.0, 0.35), (1.2, 0.4)
    assert steady_state([c, (1.1, 0.38), a, a, a], 1e-4) == (2, 1, 2)
    # a shuttle: +v, -v, +v, ... is period 2 from the start
    assert steady_state([a, b, a, b, a], 1e-4) == (0, 2, 3)
    # a turn over two strides each way: period 4, seen once again
    turn = [a, c, b, (-1.2, 0.4)]
    assert steady_state(turn + turn + [a], 1e-4) == (0, 4, 5)
    assert steady_state(turn + turn[:2], 1e-4) is None  # not yet a whole period again
    assert steady_state([a, (1.0 + 5e-5, 0.35), a], 1e-4) == (0, 1, 2)  # within tol
    assert steady_state([c, a], 1e-4) is None
